"""Which link pairs of a robot are checked for self-collision (issue 14, item 2).

A *link* is a URDF link: a BODY frame of the Pinocchio model (critical points know theirs,
:attr:`~rnnctl.robot.robot.Robot.point_links`). :class:`CollisionPairs` is the set of link
pairs that are *not* checked, each with its reason; every other pair of distinct links is.

- ``adjacent``: links joined by a joint (parent and child in the link tree), links on the
  same Pinocchio joint (rigidly fixed to each other: no motion can change their distance),
  and, on a robot with collision geometry, the neighbours of a link that has none (MoveIt's
  rule: a link without geometry is transparent). Never checked, whatever the source.
- ``srdf``: the SRDF's ``<disable_collisions>``, read by Pinocchio's SRDF parser
  (``pinocchio.removeCollisionPairs``; links the model lacks are skipped, as it does).
- ``default``, ``always``, ``never``: generated as MoveIt's setup assistant does, on the
  robot's real collision geometry (Pinocchio + coal): pairs in collision at the home
  posture, pairs in collision in at least 95 % of random configurations, and pairs never in
  collision over ``samples`` seeded random configurations (uniform within the joint limits,
  not filtered: a pair can only be seen colliding where something collides).
- ``user``: removed by :meth:`CollisionPairs.remove`.

:func:`default_pairs` picks the source: the SRDF where the robot has one with
``disable_collisions``; else a shipped file ``robots/pairs/<name>.toml`` whose ``key`` (a
hash of the kinematic tree, the collision geometry, the home posture and the generation
settings, :func:`robot_key`) matches the robot; else the user cache
(``$RNNCTL_CACHE_DIR``, or ``$XDG_CACHE_HOME/rnnctl``, or ``~/.cache/rnnctl``, then
``pairs/<key>.toml``); else it generates them and stores them there (nothing is stored when
the folder is not writable). A robot without collision geometry gets the adjacent pairs
only.
"""

from __future__ import annotations

from rnnctl.robot.pairs.cache import cache_dir, default_pairs, describe, shipped_pairs_dir
from rnnctl.robot.pairs.collision_pairs import REASONS, CollisionPairs, Generation
from rnnctl.robot.pairs.generation import ALWAYS_FRACTION, ALWAYS_SAMPLES, generate
from rnnctl.robot.pairs.key import DEFAULT_SAMPLES, robot_key
from rnnctl.robot.pairs.links import LinkTree, from_srdf, link_tree, srdf_disabled, structural_pairs

__all__ = [
    "ALWAYS_FRACTION",
    "ALWAYS_SAMPLES",
    "DEFAULT_SAMPLES",
    "REASONS",
    "CollisionPairs",
    "Generation",
    "LinkTree",
    "cache_dir",
    "default_pairs",
    "describe",
    "from_srdf",
    "generate",
    "link_tree",
    "robot_key",
    "shipped_pairs_dir",
    "srdf_disabled",
    "structural_pairs",
]
