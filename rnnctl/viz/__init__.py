"""Seeing a run: figures, the browser replay, animations, solver comparison.

Imported lazily: ``import rnnctl.viz`` loads neither matplotlib nor meshcat; each name
below loads its module on first use.
"""

from __future__ import annotations

import importlib

_LAZY = {
    "RunFolder": "rnnctl.sim.run_folder",
    "load_run": "rnnctl.sim.run_folder",
    "write_scenario_copy": "rnnctl.sim.run_folder",
    "plot_run": "rnnctl.viz.figures",
    "write_figures": "rnnctl.viz.figures",
    "plot_3d": "rnnctl.viz.figures3d",
    "write_replay": "rnnctl.viz.replay",
    "write_animation": "rnnctl.viz.animation",
    "compare_runs": "rnnctl.viz.compare",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'rnnctl.viz' has no attribute {name!r}")
