"""The self-penetration scenes (rnnctl/scenarios/self-*.toml, issue 14 "Done means").

Tracked by today's controller (rnn, no obstacles, no self-collision rows), each arm goes
through itself: graded by SelfClearance (coal, real collision geometry) over every pair
default_pairs checks, at every tick. The depths and pairs are those written in the files
(found by tools/find_self_scenes.py).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from rnnctl.robot.distance import SelfClearance
from rnnctl.robot.pairs import default_pairs
from rnnctl.scenario import load_scenario
from rnnctl.sim import simulate

#: scene -> (the pair at the deepest tick, its depth [m] as written in the file's description).
SCENES = {
    "self-panda": (("panda_link2", "panda_leftfinger"), -0.0092),
    "self-ur5": (("upper_arm_link", "wrist_3_link"), -0.0207),
    "self-xarm7": (("link1", "link6"), -0.0192),
    "self-iiwa14": (("link5", "link7"), -0.0199),
}


@functools.cache
def without_rows(name: str):
    """The scene run without self-collision rows; (scenario, trajectory, self clearance per tick)."""
    sc = load_scenario(name)
    res = simulate(sc, "rnn", geometry=False)
    grader = SelfClearance(res.robot, default_pairs(res.robot))
    return sc, res, np.array([grader.distance(q).distance for q in res.trajectory.q]), grader


@pytest.mark.parametrize("name", sorted(SCENES))
def test_scene_penetrates_without_rows(name):
    sc, res, clearance, grader = without_rows(name)
    pair, depth = SCENES[name]
    assert not sc.obstacles and sc.duration <= 5.0
    assert clearance[0] > 0.015  # q0 is clear of itself (by the self margin and more)
    k = int(np.argmin(clearance))
    assert clearance[k] == pytest.approx(depth, abs=1e-4)
    assert grader.distance(res.trajectory.q[k]).links == pair
    assert f"{abs(depth) * 1000:.1f} mm" in sc.description
    assert res.metrics.tracking_error_final_m < 1e-3  # it tracks its target while inside itself
