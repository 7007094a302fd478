"""Style gate: ruff (ament_flake8 / ament_pep257-like rules, see pyproject.toml) finds nothing."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PATHS = ["tasched_ros", "test", "bench", "scripts", "tools", "setup.py"]


def _ruff() -> list[str]:
    beside = Path(sys.executable).parent / "ruff"
    if beside.exists():
        return [str(beside)]
    found = shutil.which("ruff")
    return [found] if found else [sys.executable, "-m", "ruff"]


def test_ruff_check_clean():
    paths = [p for p in PATHS if (ROOT / p).exists()]
    proc = subprocess.run(
        [*_ruff(), "check", "--no-cache", "--output-format", "concise", *paths],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, f"ruff findings (fix them, or `ruff check --fix`):\n{proc.stdout}"
