"""Running ``rnnctl`` as a user would, in a subprocess: exit codes, one-line errors, outputs.

Shared by the tests of the command line (``test_cli.py``), of scenario reading
(``test_scenario.py``), of the simulator's up-front checks (``test_simulator.py``) and of
run folders (``test_run_folder.py``). Every failure case checks the exit code, that stderr
is exactly one line without a traceback, and that no partial output is left (no staging
or trash folder, a previous run intact).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from rnnctl.scenario import shipped_scenarios

PLANAR = shipped_scenarios()["single-obstacle"].read_text()
IIWA = shipped_scenarios()["iiwa-cylinder"].read_text()
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def edit(text: str, old: str, new: str) -> str:
    """``text`` with the first line matching the regex ``old`` replaced by ``new``."""
    assert re.search(old, text, flags=re.M), old
    return re.sub(old, new, text, count=1, flags=re.M)


def rnnctl(*args, cwd: Path, env: dict | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rnnctl", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env or ENV,
    )


def one_line(proc: subprocess.CompletedProcess, code: int, *needles: str) -> str:
    """Assert the exit code and a single stderr line holding every needle; return the line."""
    err = proc.stderr
    assert proc.returncode == code, (proc.returncode, err)
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    for needle in needles:
        assert needle in lines[0], f"{needle!r} not in {lines[0]!r}"
    return lines[0]


def side_entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".rnnctl-" in p.name)


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path
