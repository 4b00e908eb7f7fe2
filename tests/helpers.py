"""Small factories shared by the test modules (planar scenarios, random states)."""

from __future__ import annotations

import tomllib

import numpy as np

from rnnctl.scenario import load_scenario, parse_scenario, shipped_scenarios

#: The shipped planar (planar4) scenarios.
PLANAR_SCENARIOS = (
    "single-obstacle",
    "class-k-linear",
    "class-k-quadratic",
    "class-k-tanh10",
    "class-k-tanh5",
    "multi-obstacle",
    "envelope",
    "moving-obstacle",
)


def scenario_dict(name: str) -> dict:
    """The parsed TOML document of a shipped scenario (a fresh, modifiable dict)."""
    return tomllib.loads(shipped_scenarios()[name].read_text())


def scenario_from_dict(data: dict, source: str = "test.toml"):
    return parse_scenario(data, source)


def planar_problems():
    """(name, scenario, robot, ControlProblem) of every planar scenario."""
    out = []
    for name in PLANAR_SCENARIOS:
        sc = load_scenario(name)
        robot = sc.load_robot()
        out.append((name, sc, robot, sc.control_problem(robot)))
    return out


def random_q(rng: np.random.Generator, robot, margin: float = 0.0) -> np.ndarray:
    """A random configuration inside the joint limits (shrunk by ``margin`` rad)."""
    return rng.uniform(robot.q_min + margin, robot.q_max - margin)
