"""Scenario files (rnnctl.scenario): the reader's checks (each error names the file and the
key), the model's fit to its robot, the shipped files, and read → write → read."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from cli_runs import IIWA, PLANAR, edit, one_line, rnnctl, side_entries, write
from hypothesis import given, settings
from hypothesis import strategies as st

from rnnctl.exceptions import ScenarioError
from rnnctl.obstacles import kinds
from rnnctl.robot.loading import models_dir
from rnnctl.scenario import (
    load_scenario,
    parse_scenario,
    scenario_document,
    scenario_to_toml,
    shipped_scenarios,
    write_scenario,
)

AXES = {
    "three-vectors": "axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
    "strings": 'axes = ["x", "y"]',
    "wrong-lengths": "axes = [[1.0, 0.0], [0.0, 1.0]]",
    "ragged": "axes = [[1.0, 0.0, 0.0], [0.0, 1.0]]",
    "not-orthonormal": "axes = [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]",
    "not-a-list": "axes = 3",
}


@pytest.mark.parametrize("case", sorted(AXES))
def test_malformed_target_axes(tmp_path, case):
    path = write(tmp_path, f"{case}.toml", edit(IIWA, r"^radius = 0.15$", "radius = 0.15\n" + AXES[case]))
    proc = rnnctl("simulate", path, "--duration", "0.01", "--out", "o", cwd=tmp_path)
    one_line(proc, 2, f"{case}.toml: [target.axes]")
    assert not (tmp_path / "o").exists() and side_entries(tmp_path) == []


def test_unknown_robot_names_the_file_and_key(tmp_path):
    path = write(tmp_path, "r.toml", edit(PLANAR, r"^robot = .*$", 'robot = "no-such-arm"'))
    one_line(rnnctl("simulate", path, "--out", "o", cwd=tmp_path), 2, "r.toml: [robot]", "no-such-arm")


def test_missing_urdf_names_the_file_and_key(tmp_path):
    spec = (models_dir() / "planar4.toml").read_text()
    write(tmp_path, "arm.toml", edit(spec, r"^urdf = .*$", 'urdf = "missing.urdf"'))
    path = write(tmp_path, "u.toml", edit(PLANAR, r"^robot = .*$", 'robot = "arm.toml"'))
    one_line(rnnctl("simulate", path, "--out", "o", cwd=tmp_path), 2, "u.toml: [robot]", "missing.urdf")


def test_duration_shorter_than_control_dt_is_refused(tmp_path):
    proc = rnnctl("simulate", "single-obstacle", "--duration", "0.0004", "--out", "o", cwd=tmp_path)
    one_line(proc, 2, "[duration]", "shorter than control_dt")
    assert not (tmp_path / "o").exists()


def test_numpy_scalars_are_numbers(tmp_path):
    import tomllib

    data = tomllib.loads(PLANAR)
    data["controller"]["safety_distance"] = np.float32(0.1)
    data["controller"]["substeps"] = np.int64(20)
    data["duration"] = np.float64(2.0)
    data["target"]["center"] = np.array([0.4, 0.4], dtype=np.float32)
    data["obstacles"][0]["points"] = np.array([[-0.1, 0.2]])
    sc = parse_scenario(data, "api").with_overrides(duration=np.float32(0.5))
    assert sc.duration == 0.5 and abs(sc.parameters.safety_distance - 0.1) < 1e-7
    assert sc.rnn.substeps == 20 and isinstance(sc.rnn.substeps, int)


SUBSTEPS = {
    "float-1e9": ("substeps = 1e9", "[controller.substeps]"),
    "int-1e9": ("substeps = 1000000000", "[controller.substeps]"),
    "zero-tolerance-cap": ("substeps = 10000\ntolerance = 0.0", "[duration]"),
    "huge-int": ("substeps = 100000000000000000000000000000", "[controller.substeps]"),
    "huge-int-float-key": (
        "safety_distance = 100000000000000000000000000000000000000000000000000" + "0" * 400,
        "[controller.safety_distance]",
    ),
}


@pytest.mark.parametrize("case", sorted(SUBSTEPS))
def test_solver_work_is_bounded(tmp_path, case):
    line, key = SUBSTEPS[case]
    text = (
        edit(PLANAR, r"^safety_distance = .*$", line)
        if "safety" in line
        else edit(PLANAR, r"^epsilon = .*$", line)
    )
    path = write(tmp_path, f"{case}.toml", text)
    one_line(rnnctl("simulate", path, "--out", "o", cwd=tmp_path), 2, f"{case}.toml: {key}")
    assert not (tmp_path / "o").exists()


def test_shipped_scenarios_still_load():
    for name in shipped_scenarios():
        sc = load_scenario(name)
        sc.control_problem()


# -- the period: one rule, checked by the reader with the file and the key ---------------------


@pytest.mark.parametrize(
    ("value", "expected"),
    [("2.0", r"\[1e-05, 1\], got 2"), ("2", r"\[1e-05, 1\], got 2"), ("0.0", r"\[1e-05, 1\]"),
     ("1e-6", r"\[1e-05, 1\]"), ("-0.001", r"\[1e-05, 1\]"), ("nan", "finite number"), ('"1 ms"', "number")],
)  # fmt: skip
def test_control_dt_outside_the_range_is_refused_by_the_reader(value, expected):
    data = tomllib.loads(edit(PLANAR, r"^control_dt = .*$", f"control_dt = {value}"))
    with pytest.raises(ScenarioError, match=r"^f\.toml: \[control_dt\] .*" + expected) as info:
        parse_scenario(data, "f.toml")
    assert info.value.key == "control_dt"


def test_control_dt_override_is_checked_by_the_same_rule():
    sc = load_scenario("single-obstacle")
    with pytest.raises(ScenarioError, match=r"\[control_dt\] .*\[1e-05, 1\]"):
        sc.with_overrides(control_dt=2.0)
    assert sc.with_overrides(control_dt=0.002).control_dt == 0.002


# -- read → write → read: the writer writes what the reader reads, every obstacle kind ---------

FINITE = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
POSITIVE = st.floats(0.01, 2.0, allow_nan=False, allow_infinity=False)


def vec(n: int, elements=FINITE):
    return st.lists(elements, min_size=n, max_size=n)


def nonzero(n: int):
    return vec(n).filter(lambda v: np.linalg.norm(v) > 0.1)


@st.composite
def rotations(draw):
    q = np.array(draw(nonzero(4)))
    w, x, y, z = q / np.linalg.norm(q)
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


def moving(draw, table: dict, dim: int = 3) -> dict:
    if draw(st.booleans()):
        table["velocity"] = draw(vec(dim))
    if draw(st.booleans()):
        table["margin"] = draw(st.floats(0.0, 0.05))
    return table


@st.composite
def obstacle_tables(draw) -> list[dict]:
    """One table of every registered kind (the kinds the reader knows), random values."""
    dim = draw(st.sampled_from([2, 3]))
    points = draw(st.lists(vec(dim), min_size=1, max_size=4))
    vertices = draw(st.lists(vec(3), min_size=4, max_size=10).filter(
        lambda v: np.linalg.svd(np.array(v) - np.mean(v, axis=0), compute_uv=False)[-1] > 1e-3
    ))  # fmt: skip
    tables = {
        "points": moving(draw, {"kind": "points", "points": points}, dim),
        "sphere": moving(draw, {"kind": "sphere", "center": draw(vec(3)), "radius": draw(POSITIVE)}),
        "cylinder": moving(draw, {"kind": "cylinder", "center": draw(vec(3)), "radius": draw(POSITIVE),
                                  "height": draw(POSITIVE), "axis": draw(nonzero(3))}),
        "box": moving(draw, {"kind": "box", "center": draw(vec(3)), "half_extents": draw(vec(3, POSITIVE)),
                             "rotation": draw(rotations())}),
        "capsule": moving(draw, {"kind": "capsule", "center": draw(vec(3)), "radius": draw(POSITIVE),
                                 "length": draw(st.floats(0.0, 2.0)), "axis": draw(nonzero(3))}),
        "mesh": moving(draw, {"kind": "mesh", "vertices": vertices, "center": draw(vec(3)),
                              "rotation": draw(rotations())}),
        "plane": moving(draw, {"kind": "plane", "point": draw(vec(3)), "normal": draw(nonzero(3))}),
        "cloud": moving(draw, {"kind": "cloud", "points": draw(st.lists(vec(3), min_size=1, max_size=6)),
                               "neighbours": draw(st.integers(1, 9)), "influence": draw(POSITIVE)}),
    }  # fmt: skip
    missing = set(kinds()) - set(tables)
    assert not missing, f"the round trip does not cover the kinds {sorted(missing)}: add them here"
    return [tables[k] for k in sorted(tables)]


@st.composite
def documents(draw) -> dict:
    duration = draw(st.floats(0.05, 50.0))
    pose = draw(st.booleans())
    kind = "point" if pose else draw(st.sampled_from(["circle", "point", "path"]))
    dim = 3 if pose else draw(st.sampled_from([2, 3]))
    if kind == "circle":
        target = {"kind": "circle", "center": draw(vec(dim)), "radius": draw(POSITIVE),
                  "angular_velocity": draw(FINITE), "phase": draw(FINITE)}  # fmt: skip
    elif kind == "point":
        target = {"kind": "point", "point": draw(vec(dim))}
    else:
        count = draw(st.integers(2, 5))
        steps = draw(st.lists(st.floats(0.1, 2.0), min_size=count, max_size=count))
        waypoints = draw(st.lists(vec(dim), min_size=count, max_size=count))
        interpolation = draw(st.sampled_from(["linear", "cubic"]))
        target = {"kind": "path", "waypoints": waypoints, "times": np.cumsum(steps).tolist(),
                  "interpolation": interpolation}  # fmt: skip
    if pose:
        target["rpy"] = draw(vec(3))
    n = draw(st.integers(2, 7))
    controller = {
        "gain": draw(POSITIVE),
        "joint_limit_gain": draw(POSITIVE),
        "safety_distance": draw(st.floats(0.0, 0.5)),
        "class_k": {
            "kind": draw(st.sampled_from(["linear", "quadratic", "tanh", "sigmoid"])),
            "gain": draw(st.floats(1.0, 300.0)),
            "slope": draw(POSITIVE),
        },  # fmt: skip
        "variant": draw(st.sampled_from(["newton", "paper"])),
    }
    if draw(st.booleans()):
        controller["substeps"] = draw(st.integers(1, 50))
    doc = {
        "name": draw(st.text("abcé-_ 09", min_size=1, max_size=12).filter(str.strip)),
        "description": draw(st.text(max_size=20).filter(lambda s: s.isprintable())),
        "robot": draw(st.sampled_from(["planar4", "iiwa14", "arm.toml"])),
        "duration": duration,
        "control_dt": draw(st.floats(1e-5, min(0.05, duration))),
        "q0": draw(vec(n)),
        "steady_after": draw(st.floats(0.0, 20.0)),
        "controller": controller,
        "task": {"kind": "pose" if pose else "position"},
        "target": target,
        "obstacles": draw(obstacle_tables()),
    }
    if draw(st.booleans()):
        doc["posture"] = {"weights": draw(st.one_of(POSITIVE, vec(n, POSITIVE))),
                          "configuration": draw(vec(n)), "gain": draw(POSITIVE)}  # fmt: skip
    return doc


def same(a, b, path="") -> None:
    """Documents equal: strings, ints and bools exactly, floats to 1e-12 (relative) + 1e-15."""
    assert type(a) is type(b) or {type(a), type(b)} <= {int, float}, (path, a, b)
    if isinstance(a, dict):
        assert list(a) == list(b), (path, list(a), list(b))
        for k in a:
            same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), (path, a, b)
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same(x, y, f"{path}[{i}]")
    elif isinstance(a, float):
        assert abs(a - b) <= 1e-12 * abs(a) + 1e-15, (path, a, b)
    else:
        assert a == b, (path, a, b)


@settings(max_examples=40, derandomize=True, database=None, deadline=None)
@given(documents())
def test_read_write_read_gives_the_same_scenario(doc):
    first = parse_scenario(doc, "a.toml")
    text = scenario_to_toml(first)
    second = parse_scenario(tomllib.loads(text), "a.toml")
    same(scenario_document(first), scenario_document(second))
    assert [type(o) for o in first.obstacles] == [type(o) for o in second.obstacles]
    for a, b in zip(first.obstacles, second.obstacles, strict=True):
        np.testing.assert_allclose(a.primitives(), b.primitives(), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(first.target.pack(), second.target.pack(), rtol=1e-12, atol=1e-15)
    assert first.rnn == second.rnn and first.parameters.class_k.kind == second.parameters.class_k.kind


def test_every_shipped_scenario_survives_the_round_trip(tmp_path):
    for name in shipped_scenarios():
        first = load_scenario(name)
        second = load_scenario(write_scenario(first, tmp_path / f"{name}.toml"))
        same(scenario_document(first), scenario_document(second))
