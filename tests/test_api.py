"""The README's Python example, run as it stands."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).parent.parent / "README.md"


def readme_block(marker: str) -> str:
    text = README.read_text()
    after = text[text.index(marker):]
    return re.search(r"```python\n(.*?)```", after, re.S).group(1)


def test_readme_python_api_example_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exec(compile(readme_block("<!-- python-api"), "README.md", "exec"), {})
    run = tmp_path / "runs" / "demo"
    assert len((run / "progress.csv").read_text().splitlines()) == 3  # header + 2 epochs
    assert (run / "config.json").exists() and (run / "checkpoint.pt").exists()
    assert capsys.readouterr().out.strip()
    assert (tmp_path / "runs" / "mypush" / "progress.csv").exists()  # the registered task
