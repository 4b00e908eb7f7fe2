"""The README's own-loop snippet (examples/own_loop.py) runs and does its job."""

import runpy
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "own_loop.py"


def test_own_loop_example_tracks_and_stays_clear(capsys):
    namespace = runpy.run_path(str(EXAMPLE), run_name="__main__")
    tick = namespace["controller"].last_qp
    error = float(((tick.xd - tick.kinematics.x) ** 2).sum() ** 0.5)
    assert error < 1e-4
    assert tick.clearance.min() >= 0.1 - 1e-3
    assert "tracking error" in capsys.readouterr().out
