"""Provenance of a run: versions.json, the package versions and git commit that made it."""

from __future__ import annotations

import json
import platform
from pathlib import Path


def versions() -> dict[str, str]:
    """Python and package versions, and the git commit of this code when it is a checkout."""
    import gymnasium
    import mujoco
    import numpy
    import torch

    out = {"python": platform.python_version(), "torch": torch.__version__,
           "numpy": numpy.__version__, "gymnasium": gymnasium.__version__,
           "mujoco": mujoco.__version__}
    try:
        from importlib.metadata import version

        out["gymnasium-robotics"] = version("gymnasium-robotics")
        out["mrher"] = version("mrher")
    except Exception:
        pass
    commit = git_commit()
    if commit:
        out["mrher_commit"] = commit
    return out


def git_commit() -> str | None:
    """The source checkout's commit (+ "-dirty" with uncommitted changes), if it is one."""
    import subprocess

    src = Path(__file__).resolve().parent
    try:
        def git(*a: str) -> str:
            return subprocess.run(["git", *a], cwd=src, capture_output=True, text=True,
                                  check=True, timeout=10).stdout.strip()

        # dirty = the package's own sources changed (results files do not count)
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", ".")
        return git("rev-parse", "HEAD") + ("-dirty" if dirty else "")
    except Exception:
        return None


def note_resume(run_dir: Path) -> None:
    """Record in versions.json the commit a resumed run continues with, when it changed."""
    path, commit = run_dir / "versions.json", git_commit()
    try:
        record = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return
    seen = [record.get("mrher_commit"), *record.get("resumed_with", [])]
    if commit and commit not in seen:
        record["resumed_with"] = [*record.get("resumed_with", []), commit]
        path.write_text(json.dumps(record, indent=2) + "\n")


def write(run_dir: Path) -> None:
    """versions.json of a new run."""
    (run_dir / "versions.json").write_text(json.dumps(versions(), indent=2) + "\n")
