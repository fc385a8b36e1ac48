"""Provenance of a run: versions.json, the package versions and git commit that made it."""

from __future__ import annotations

import json
import platform
from pathlib import Path


def versions() -> dict[str, str]:
    """Python and package versions, the CPU, and the git commit of this code when it is a
    checkout."""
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
    out["cpu"] = cpu()
    commit = git_commit()
    if commit:
        out["mrher_commit"] = commit
    return out


def cpu() -> str:
    """The CPU's model name, its vector extension as torch sees it, and whether bf16 multiplies
    are native or emulated here (mrher/nets.py): a run resumed on another kind of CPU keeps
    its numerics but not its bit-for-bit trajectory."""
    import torch

    from mrher.nets import NATIVE_BF16, read_cpuinfo

    name = next((line.split(":", 1)[1].strip()
                 for line in (read_cpuinfo() or "").splitlines()
                 if line.startswith("model name")), platform.machine())
    bf16 = "native" if NATIVE_BF16 else "emulated"
    return f"{name} ({torch.backends.cpu.get_cpu_capability()}, bf16 {bf16})"


def emulates_bf16(cpu_name: str) -> bool:
    """Whether a CPU as `cpu()` names it (versions.json's `cpu`, `resumed_on`) has bf16
    emulated."""
    return cpu_name.endswith(", bf16 emulated)")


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
    """Record in versions.json the commit and the CPU a resumed run continues with, when they
    changed (records older than the "cpu" key name no CPU, so their first resume adds one)."""
    path = run_dir / "versions.json"
    try:
        record = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return
    before = dict(record)
    for key, first, value in (("resumed_with", "mrher_commit", git_commit()),
                              ("resumed_on", "cpu", cpu())):
        if value and value not in [record.get(first), *record.get(key, [])]:
            record[key] = [*record.get(key, []), value]
    if record != before:
        path.write_text(json.dumps(record, indent=2) + "\n")


def write(run_dir: Path) -> None:
    """versions.json of a new run."""
    (run_dir / "versions.json").write_text(json.dumps(versions(), indent=2) + "\n")
