"""rnnctl.robot.pairs: SRDF pairs against the files, generated pairs, cache, TOML, CLI, point links."""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET

import pinocchio as pin
import pytest

from rnnctl.cli import main
from rnnctl.exceptions import InvalidInput, PairsFileError, UnknownLink
from rnnctl.robot import pairs as P
from rnnctl.robot.catalog import ARMS
from rnnctl.robot.distance import SelfClearance
from rnnctl.robot.loading import load_robot
from rnnctl.robot.pairs import cache


@functools.cache
def robot(name: str, points: bool = False):
    """A robot by name; an example-robot-data arm with one critical point (on its task frame)
    unless ``points``: pairs do not depend on them, and generating them takes seconds per arm."""
    if points or name not in ARMS:  # shipped specifications have quick points
        return load_robot(name)
    return load_robot(name, critical_points=[{"name": "p", "frame": ARMS[name]["task_frame"]}])


@functools.cache
def iiwa_generated(samples: int = 2000, seed: int = 0) -> P.CollisionPairs:
    return P.generate(robot("iiwa14"), samples, seed)


def srdf_entries(path) -> set[frozenset[str]]:
    """The ``<disable_collisions>`` of an SRDF, read with the standard library (not Pinocchio)."""
    return {
        frozenset((e.get("link1"), e.get("link2")))
        for e in ET.parse(path).getroot().iter("disable_collisions")
    }


@pytest.mark.parametrize("name, count", [("panda", 35), ("ur5", 10), ("xarm7", 18)])
def test_srdf_pairs_match_the_file(name, count):
    r = robot(name)
    pairs = P.default_pairs(r, cache=False)
    assert pairs.source == "srdf" and pairs.srdf == str(r.srdf)
    listed = srdf_entries(r.srdf)
    assert len(listed) == count  # the file as shipped by example-robot-data
    for a, b in map(sorted, listed):
        assert not pairs.allowed(a, b), (a, b)
    adjacent = {frozenset(p) for p in P.link_tree(r.model, r.collision_model).adjacent}
    # Every pair the file lists is disabled as "srdf" unless the link tree already makes it adjacent.
    assert pairs.counts()["srdf"] == len(listed - adjacent)
    for a, b in pairs.checked:
        assert frozenset((a, b)) not in listed and frozenset((a, b)) not in adjacent
    # Nothing else is disabled: the checked pairs are all the others among the links with geometry.
    bodies = sorted(pairs.bodies)
    others = {(x, y) for i, x in enumerate(bodies) for y in bodies[i + 1 :]}
    others -= {tuple(sorted(p)) for p in listed | adjacent}
    assert set(pairs.checked) == others


def test_adjacent_links():
    r = robot("panda")
    adjacent = P.link_tree(r.model, r.collision_model).adjacent
    assert ("panda_link1", "panda_link2") in adjacent  # parent and child
    assert ("panda_hand", "panda_link7") in adjacent  # same joint (panda_link8 between, fixed joints)
    assert ("panda_leftfinger", "panda_rightfinger") in adjacent  # locked fingers: same joint
    assert ("panda_link1", "panda_link3") not in adjacent
    z1 = robot("z1")  # link01 and link05 have no collision geometry: their neighbours touch
    adjacent = P.link_tree(z1.model, z1.collision_model).adjacent
    assert ("link00", "link02") in adjacent and ("link04", "link06") in adjacent
    assert ("link02", "link04") not in adjacent


def test_generated_pairs_are_deterministic_and_follow_the_rules():
    pairs = iiwa_generated()
    assert P.generate(robot("iiwa14"), 2000, 0).reasons == pairs.reasons
    assert pairs.generation.samples == 2000 and pairs.source == "generated"
    tree = P.link_tree(robot("iiwa14").model, robot("iiwa14").collision_model)
    assert {(a, b) for a, b, r in pairs.reasons if r == "adjacent"} == set(tree.adjacent)
    assert pairs.reason("link1", "link2") == "adjacent"
    # link7 folds back onto link5 over joint 6 (the 81 mm link6 between): it can collide, so it is checked.
    assert pairs.allowed("link5", "link7")
    folded = robot("iiwa14").configuration([0, 0, 0, 0, 0, 2.09, 0])
    assert (
        SelfClearance(robot("iiwa14"), P.structural_pairs(robot("iiwa14"))).link_distances(folded)[
            ("link5", "link7")
        ]
        < 0
    )
    # Links 1 and 3 sit on either side of link 2 (0.2 m): no joint motion brings them together.
    assert pairs.reason("link1", "link3") == "never"


def test_generated_pairs_equal_moveits_on_the_xarm():
    """xArm 7's SRDF was written by MoveIt's setup assistant (reasons Adjacent / Never): the
    generator, on the same meshes, disables exactly its pairs."""
    r = robot("xarm7")
    generated = P.generate(r)
    srdf = P.from_srdf(r)
    assert generated.disabled == srdf.disabled
    assert generated.counts()["never"] == srdf.counts()["srdf"] == 10


def test_a_pair_in_collision_at_home_is_disabled():
    home = [0, 0, 0, 0, 0, 2.09, 0]  # link7 folded into link5
    r = load_robot("iiwa14", home=home)
    pairs = P.generate(r, 200, 0)
    assert pairs.reason("link5", "link7") == "default"
    assert pairs.key != iiwa_generated().key  # the home posture is part of the key


def test_unknown_link_lists_the_valid_ones():
    pairs = P.default_pairs(robot("panda"), cache=False)
    with pytest.raises(UnknownLink, match="'panda_link9'.*valid links: .*panda_link0") as e:
        pairs.allowed("panda_link1", "panda_link9")
    assert isinstance(e.value, InvalidInput) and "panda_hand" in e.value.valid


def test_add_and_remove_return_new_sets():
    pairs = iiwa_generated()
    fewer = pairs.remove("link5", "link7")
    assert pairs.allowed("link5", "link7") and not fewer.allowed("link5", "link7")
    assert fewer.reason("link5", "link7") == "user" and fewer.counts()["user"] == 1
    assert fewer.add("link5", "link7") == pairs
    more = pairs.add("link1", "link3")  # a "never" pair, checked on request
    assert more.allowed("link1", "link3") and len(more.checked) == len(pairs.checked) + 1
    with pytest.raises(InvalidInput, match="adjacent"):
        pairs.add("link1", "link2")
    with pytest.raises(InvalidInput, match="two links"):
        pairs.remove("link1", "link1")
    assert not pairs.allowed("link1", "link1") and pairs.remove("link1", "link2") is pairs


def test_toml_round_trip(tmp_path):
    pairs = iiwa_generated().remove("link5", "link7")
    text = pairs.to_toml()
    assert '["link5", "link7", "user"]' in text
    assert P.CollisionPairs.from_toml(text) == pairs
    assert P.CollisionPairs.load(pairs.save(tmp_path / "x.toml")) == pairs
    srdf = P.default_pairs(robot("panda"), cache=False)
    assert P.CollisionPairs.from_toml(srdf.to_toml()) == srdf
    bad = text.replace('"user"', '"sometimes"')
    with pytest.raises(PairsFileError, match="reason 'sometimes'.*adjacent"):
        P.CollisionPairs.from_toml(bad, "x.toml")
    with pytest.raises(PairsFileError, match="x.toml: .*link 'link9' does not exist"):
        P.CollisionPairs.from_toml(text.replace('["link5", "link7"', '["link5", "link9"'), "x.toml")
    with pytest.raises(PairsFileError, match=r"x.toml: \[links\]"):
        P.CollisionPairs.from_toml(text.replace("links = [", "links = 3 #"), "x.toml")
    with pytest.raises(PairsFileError, match="not valid TOML"):
        P.CollisionPairs.from_toml("disabled = [", "x.toml")


def test_shipped_pairs_match_the_robots():
    """The robots/pairs files are the generator's output for the robots as loaded now (else they
    are regenerated at first use). Three here; every file: ``python tools/ship_pairs.py --check``."""
    files = {f.stem: f for f in P.shipped_pairs_dir().glob("*.toml")}
    assert set(files) >= {"iiwa14", "kinova", "z1", "ur10", "so101"}
    for f in (files["iiwa14"], files["kinova"], files["z1"]):
        shipped = P.CollisionPairs.load(f)
        r = robot(f.stem)
        assert shipped.key == P.robot_key(r), f"{f.name} is stale: python tools/ship_pairs.py {f.stem}"
        assert P.default_pairs(r, cache=False) == shipped
    assert (
        P.generate(robot("iiwa14")).reasons
        == P.CollisionPairs.load(P.shipped_pairs_dir() / "iiwa14.toml").reasons
    )


def test_user_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RNNCTL_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(cache, "DEFAULT_SAMPLES", 300)
    r = load_robot("iiwa14", home=[0, 0.6, 0, -1.4, 0, 1.0, 0])  # not the shipped home: generated
    first = P.default_pairs(r)
    files = list((tmp_path / "cache" / "pairs").glob("*.toml"))
    assert [f.stem for f in files] == [first.key] and first.generation.samples == 300

    def refuse(*args):
        raise AssertionError("generated again despite the cache")

    monkeypatch.setattr(cache, "generate", refuse)
    assert P.default_pairs(r) == first
    monkeypatch.undo()
    monkeypatch.setattr(cache, "DEFAULT_SAMPLES", 300)
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("RNNCTL_CACHE_DIR", str(tmp_path / "file"))  # not a folder: nothing stored
    assert P.default_pairs(r).reasons == first.reasons


def test_no_collision_geometry_gives_adjacent_pairs_only():
    pairs = P.default_pairs(robot("planar4"))
    assert pairs.source == "structure" and set(pairs.counts().items()) >= {("adjacent", 5)}
    assert pairs.allowed("link1", "link3") and not pairs.allowed("link1", "link2")


def test_point_links():
    r = robot("panda", points=True)
    expected = []
    for cp in r.critical_points:  # generated points sit on the body frames themselves
        assert r.model.frames[r.model.getFrameId(cp.frame)].type == pin.FrameType.BODY
        expected.append(cp.frame)
    assert r.point_links == tuple(expected)
    extra = [
        {"name": "on_joint", "frame": "panda_joint4"},  # a JOINT frame: the link the joint moves
        {"name": "on_fixed", "frame": "panda_hand_tcp_joint"},  # a fixed joint's frame: its parent link
        {"name": "on_tcp", "frame": "panda_hand_tcp", "offset": [0, 0, 0.01]},
    ]
    links = load_robot("panda", extra_points=extra).point_links[-3:]
    assert links == ("panda_link4", "panda_hand", "panda_hand_tcp")


def test_robot_knows_its_srdf():
    assert robot("panda").srdf.name == "panda.srdf" and robot("iiwa14").srdf is None


def test_cli_lists_pairs(capsys):
    assert main(["robot", "panda", "--pairs"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("panda: self-collision pairs from the SRDF")
    checked, disabled = lines.index("checked:"), lines.index("disabled:")
    assert "  panda_link0 panda_link1 adjacent" in lines[disabled:]
    assert "  panda_link0 panda_link2 srdf" in lines[disabled:]
    assert "  panda_leftfinger panda_link2" in lines[checked:disabled]
    assert all(len(line.split()) == 3 for line in lines[disabled + 1 :])
    assert "20 checked, 35 disabled (adjacent 13, srdf 22)" in lines[1]


def test_cli_unknown_robot_is_one_line(capsys):
    assert main(["robot", "nope", "--pairs"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_samples_must_be_positive():
    with pytest.raises(InvalidInput, match="samples"):
        P.generate(robot("iiwa14"), 0)
