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
    sc = load_scenario(name).with_overrides(self_collision=False)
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


@functools.cache
def with_rows(name: str, solver: str):
    """The scene as shipped (self-collision rows on): (scenario, result, coal self clearance
    every 10th tick and at the last)."""
    sc = load_scenario(name)
    res = simulate(sc, solver, geometry=False)
    grader = SelfClearance(res.robot, default_pairs(res.robot))
    q = res.trajectory.q
    return sc, res, np.array([grader.distance(x).distance for x in [*q[::10], q[-1]]])


@pytest.mark.parametrize("solver", ["rnn", "proxqp", "daqp"])
@pytest.mark.parametrize("name", sorted(SCENES))
def test_rows_keep_the_arm_clear_of_itself(name, solver):
    """With the rows, the run that went 9–21 mm into itself stays out: the critical spheres'
    closest checked pair keeps the margin (− 0.1 mm) at every tick, coal finds the collision
    geometry ≥ 2 mm clear of itself (issue 14's bar), and the tool still reaches its target
    (a way round exists). OSQP is left out: ADMM does not reach its 1e-4 tolerance in 4,000
    iterations on these rows (tens of nearly parallel rows between the same two links), so it
    softens most ticks and lags the target by up to 0.4 m (tools/self_rows_table.py)."""
    sc, res, geometry = with_rows(name, solver)
    m, margin = res.metrics, sc.self_collision.margin
    assert sc.self_collision.enabled and m.self_collision
    # ProxQP's offline iteration cap (rnnctl.budget) stopped 1 of self-ur5's 3,001 ticks: safe, counted.
    assert m.stopped_ticks <= (3 if solver == "proxqp" else 0)
    assert res.controller.problem.self_rows
    spheres = res.trajectory.self_clearance
    assert np.all(np.isfinite(spheres)) and spheres.min() >= margin - 1e-4, spheres.min()
    assert m.min_self_clearance_m == pytest.approx(spheres.min())
    assert geometry.min() >= 0.002, geometry.min()
    assert m.tracking_error_final_m < 1e-3
