"""Generate the catalogue arms' spheres, ship them as data, and print README's points table.

    .venv/bin/python tools/sphere_data.py              # generate every arm afresh (no cache),
                                                        # write rnnctl/robot/data/spheres.json
                                                        # and print the table
    .venv/bin/python tools/sphere_data.py --measure    # only measure the spheres load_robot gives
    .venv/bin/python tools/sphere_data.py --robot pr2-right-arm.toml --measure   # any robot

Per robot: spheres on moving links + on links fixed to the base, the generation time of
all its links (afresh, one process, on this machine), coverage (the worst of five random
configurations: mesh vertices + 500 random true-surface points per geometry,
rnnctl.robot.coverage) and the overhang p95 / max (rnnctl.robot.overhang, samples every
3 mm on the union's outer surface). The shipped data is written only for the default
parameters; a robot's links found there are not generated again by load_robot.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from rnnctl.atomic import atomic_write
from rnnctl.robot import sphere_cache
from rnnctl.robot.catalog import ARMS, installed_arms
from rnnctl.robot.coverage import coverage
from rnnctl.robot.critical_points import CriticalPoint
from rnnctl.robot.loading import load_robot
from rnnctl.robot.overhang import overhang
from rnnctl.robot.spheres import link_covers

DATA = Path(__file__).resolve().parents[1] / "rnnctl" / "robot" / "data" / "spheres.json"
#: The robots whose spheres are shipped: every catalogue arm, and iiwa 14 with generated points.
SHIPPED = [*ARMS, "iiwa14"]


def _load(name: str, **overrides):
    overrides.setdefault("include_fixed", True)  # every link: the base's spheres are shipped too
    if name == "iiwa14":  # its spec places points by hand; the shipped set covers its cylinders
        overrides.setdefault("critical_points", "generated")
    return load_robot(name, **overrides)


def random_configurations(robot, count: int, seed: int = 0) -> list[np.ndarray]:
    """``count`` configurations uniform within the joint limits (±π for continuous joints)."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    return [robot.configuration(rng.uniform(lo, hi)) for _ in range(count)]


def generate(name: str) -> tuple[dict, float]:
    """Every link of ``name`` covered afresh: (entries by key, seconds)."""
    probe = _load(name, critical_points=[CriticalPoint("probe", _load(name).task_frame)])
    start = time.perf_counter()
    covers = link_covers(probe.model, probe.collision_model, include_fixed=True, cache=False)
    seconds = time.perf_counter() - start
    return {
        c.key: {"robot": name, **sphere_cache.encode(c.solid.link, c.centres, c.radii)} for c in covers
    }, seconds


def measure(robot) -> dict:
    """Sphere counts, coverage and overhang of a loaded robot."""
    worst = min(
        (coverage(robot, q, 500, seed=k) for k, q in enumerate(random_configurations(robot, 5))),
        key=lambda c: c.share,
    )
    o = overhang(robot)
    return {
        "moving": int((~robot.fixed_points).sum()),
        "fixed": int(robot.fixed_points.sum()),
        "coverage": worst.share,
        "p95": o.p95,
        "max": o.max,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--measure", action="store_true", help="measure only; do not generate or write data")
    p.add_argument("--robot", action="append", help="robot name or spec file (default: the shipped set)")
    args = p.parse_args(argv)
    names = args.robot or [n for n in SHIPPED if n == "iiwa14" or n in installed_arms()]
    entries, seconds = {}, {}
    if not args.measure:
        for name in names:
            found, seconds[name] = generate(name)
            entries.update(found)
            print(
                f"{name}: {sum(len(e['radii']) for e in found.values())} spheres in {seconds[name]:.1f} s",
                flush=True,
            )
        data = {"version": sphere_cache.VERSION, "links": dict(sorted(entries.items()))}
        atomic_write(DATA, json.dumps(data, indent=0) + "\n")
        sphere_cache.shipped.cache_clear()
        print(f"wrote {DATA} ({len(entries)} links)", flush=True)
    print("\n| name | spheres (moving + base) | coverage | overhang p95 / max [mm] | generation [s] |")
    print("|---|---|---|---|---|")
    for name in names:
        m = measure(_load(name))
        gen = f"{seconds[name]:.1f}" if name in seconds else "—"
        print(
            f"| {name} | {m['moving']} + {m['fixed']} | {100 * m['coverage']:.1f}% | "
            f"{1000 * m['p95']:.1f} / {1000 * m['max']:.1f} | {gen} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
