"""``replay.html``: a run played in the browser, built on Pinocchio's ``MeshcatVisualizer``.

The scene (:mod:`rnnctl.viz.replay_scene`) holds the robot's geometry, the critical-point
spheres, the obstacles at their true size with their keep-out surfaces, the target path
and the end-effector trace. One meshcat animation drives it: the robot's geometry
placements (Pinocchio forward kinematics of the logged q), the obstacles' reference points
(``obstacle_points``), the end-effector marker, and the nearest (critical point, obstacle)
pair of each frame (a highlighted sphere and a segment to the obstacle's nearest point).
Frames are taken at :data:`REPLAY_FPS` per simulated second; three.js interpolates between
them. meshcat's animation panel (top right) plays, pauses and scrubs.
"""

from __future__ import annotations

from pathlib import Path

import meshcat
import meshcat.geometry as mg
import meshcat.transformations as tf
import numpy as np
import pinocchio as pin
import umsgpack
from meshcat.commands import SetAnimation
from pinocchio.visualize import MeshcatVisualizer

from rnnctl.atomic import atomic_write
from rnnctl.viz import replay_scene as rs
from rnnctl.viz.geometry import view_around
from rnnctl.viz.scene import SceneRecorder
from rnnctl.viz.snapshots import nearest_pair, obstacle_columns

#: Animation key frames per simulated second (decimation of the 1 kHz log).
REPLAY_FPS = 20
#: Samples per simulated second of the drawn paths.
PATH_RATE = 100
#: Camera: vertical field of view [deg], and distance from the scene's centre in scene radii.
CAMERA_FOV = 40.0
CAMERA_DISTANCE = 4.2


def sample_ticks(t: np.ndarray, rate: float) -> np.ndarray:
    """Indices of the ticks nearest to times 0, 1/rate, 2/rate, …, always with the last tick."""
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    step = max(1, int(round(1.0 / (rate * dt))))
    idx = np.arange(0, len(t), step)
    return idx if idx[-1] == len(t) - 1 else np.append(idx, len(t) - 1)


class _Tracks:
    """A meshcat animation built from whole arrays (float32 key times and values)."""

    def __init__(self, times: np.ndarray):
        self.times = self._pack(times)
        self.clips: dict[str, list[dict]] = {}

    @staticmethod
    def _pack(values) -> umsgpack.Ext:
        return umsgpack.Ext(0x17, np.ascontiguousarray(values, dtype=np.float32).tobytes())  # Float32Array

    def add(self, path: str, name: str, kind: str, values) -> None:
        """Animate property ``name`` of node ``path``; ``values`` has one row per key frame."""
        values = [bool(v) for v in values] if kind == "bool" else self._pack(np.asarray(values).reshape(-1))
        self.clips.setdefault(path, []).append(
            {"name": "." + name, "type": kind, "times": self.times, "values": values}
        )

    def lower(self) -> list[dict]:
        return [
            {"path": p, "clip": {"fps": 1.0, "name": "default", "tracks": t}} for p, t in self.clips.items()
        ]


def _quaternions(rotations) -> np.ndarray:
    """(x, y, z, w) of rotation matrices (k, 3, 3), as three.js orders them."""
    return np.array([pin.Quaternion(np.asarray(r)).coeffs() for r in rotations])


def _segment_poses(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, quaternion and scale (k, ·) of a unit cylinder along y stretched from a to b."""
    delta = b - a
    length = np.linalg.norm(delta, axis=1)
    y = np.array([0.0, 1.0, 0.0])
    quats = [
        (pin.Quaternion.FromTwoVectors(y, v / n) if n > 1e-9 else pin.Quaternion(1, 0, 0, 0)).coeffs()
        for v, n in zip(delta, length, strict=True)
    ]
    scale = np.column_stack([np.ones_like(length), np.maximum(length, 1e-6), np.ones_like(length)])
    return (a + b) / 2, np.array(quats), scale


def _frame_scene(vis, points: np.ndarray, planar_normal: int | None, floor: np.ndarray) -> None:
    """Centre the scene on the bounding box of ``points`` (k, 3) and back the camera off to see it.

    meshcat's orbit controls turn about the world origin, so the scene (``/meshcat``), the
    floor grid and the axes are shifted to put the box's centre there.
    """
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 0.2)
    vis["/meshcat"].set_transform(tf.translation_matrix(-centre))
    vis["/Grid"].set_transform(tf.translation_matrix(floor - centre))
    vis["/Axes"].set_transform(tf.translation_matrix(-centre))  # at the world origin (the robot's base)
    if planar_normal is None:
        direction = np.array([1.4, -0.4, 0.5])
    else:
        direction = np.zeros(3)
        direction[planar_normal] = 1.0
        direction[(planar_normal + 2) % 3] = -0.35
    # A narrower field of view than meshcat's 75°, from further away: less perspective distortion.
    offset = CAMERA_DISTANCE * radius * direction / np.linalg.norm(direction)
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("fov", CAMERA_FOV)
    camera.set_property("position", [offset[0], offset[2], -offset[1]])


class _Lift:
    """Task coordinates → world: the off-plane axes of a planar task at the task point's at q0."""

    def __init__(self, robot, q0: np.ndarray):
        self.origin = robot.positions_3d(q0)[1]
        self.axes = list(robot.task_axes)
        self.normal = int(np.setdiff1d([0, 1, 2], self.axes)[0]) if robot.m == 2 else None

    def __call__(self, points: np.ndarray) -> np.ndarray:
        out = np.broadcast_to(self.origin, points.shape[:-1] + (3,)).copy()
        out[..., self.axes] = points
        return out


def _robot(vis, tracks: _Tracks, robot, q: np.ndarray) -> tuple[np.ndarray, str]:
    """Load the robot's geometry and animate its placements; return critical points (K, a, 3), source."""
    geom, source = rs.robot_geometry(robot)
    viz = MeshcatVisualizer(robot.model, None, geom)
    viz.initViewer(viewer=vis)
    colour = None if source == "visual" else [*rs.ROBOT, rs.ROBOT_OPACITY]
    viz.loadViewerModel(rootNodeName="robot", visual_color=colour)
    viz.display(q[0])  # initial placements, with the meshes' scale (the tracks keep it)
    placements, points = [], []
    for qk in q:
        pin.forwardKinematics(viz.model, viz.data, qk)
        pin.updateFramePlacements(viz.model, viz.data)
        pin.updateGeometryPlacements(viz.model, viz.data, geom, viz.visual_data)
        placements.append([(m.translation.copy(), m.rotation.copy()) for m in viz.visual_data.oMg])
        points.append([viz.data.oMf[f].translation.copy() for f in robot.point_frame_ids])
    for g, obj in enumerate(geom.geometryObjects):
        node = "/meshcat/" + viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)
        tracks.add(node, "position", "vector3", [p[g][0] for p in placements])
        tracks.add(node, "quaternion", "quaternion", _quaternions([p[g][1] for p in placements]))
    return np.array(points), source


def _critical_points(vis, tracks: _Tracks, robot, points: np.ndarray, nearest_point) -> None:
    """Spheres of radius r_i (markers if 0) and their highlight, shown while the point is nearest."""
    for i, (cp, r) in enumerate(zip(robot.critical_points, robot.radii, strict=True)):
        node = f"/meshcat/critical/{cp.name}"
        radius = r if r > 0 else rs.MARKER_RADIUS
        vis[node].set_object(mg.Sphere(radius), rs.material(rs.CRITICAL, 0.45 if r > 0 else 1.0))
        vis[node + "/nearest"].set_object(mg.Sphere(1.03 * radius), rs.material(rs.NEAREST, 0.85))
        tracks.add(node, "position", "vector3", points[:, i])
        if nearest_point is None:
            vis[node + "/nearest"].set_property("visible", False)
        else:
            tracks.add(node + "/nearest", "visible", "bool", nearest_point == i)


def _obstacles(
    vis, tracks: _Tracks, scenario, refs: np.ndarray, d: float, normal: int | None, around: np.ndarray
) -> None:
    """Every obstacle (point or shape) at its reference points ``refs`` (K, b, 3), per key frame;
    a large obstacle is drawn where it is near ``around`` (k, 3) [m], the robot's reach."""
    lo, hi = around.min(axis=0) - 0.3, around.max(axis=0) + 0.3
    for ob, cols in obstacle_columns(scenario):
        for c in cols:
            node = f"/meshcat/obstacles/O{c + 1}"
            pose = np.eye(4)
            pose[:3, :3] = rs.add_obstacle(vis, node, ob, d, normal, view_around(lo, hi, refs[0, c]))
            pose[:3, 3] = refs[0, c]
            vis[node].set_transform(pose)
            tracks.add(node, "position", "vector3", refs[:, c])


def _nearest_pair(vis, tracks: _Tracks, a_points: np.ndarray, witness: np.ndarray) -> None:
    """A segment from the nearest critical point to the obstacle's nearest point, and that point."""
    vis["/meshcat/nearest/segment"].set_object(mg.Cylinder(1.0, 0.004), rs.material(rs.NEAREST))
    vis["/meshcat/nearest/witness"].set_object(mg.Sphere(0.008), rs.material(rs.NEAREST))
    poses = _segment_poses(a_points, witness)
    for name, kind, values in zip(
        ("position", "quaternion", "scale"), ("vector3", "quaternion", "vector3"), poses, strict=True
    ):
        tracks.add("/meshcat/nearest/segment", name, kind, values)
    tracks.add("/meshcat/nearest/witness", "position", "vector3", witness)


def write_replay(result, path: str | Path, fps: float = REPLAY_FPS) -> Path:
    """Write the browser replay of a run: one self-contained HTML file that plays offline.

    Args:
        result: A :class:`rnnctl.sim.SimulationResult` or a :class:`rnnctl.viz.RunFolder`
            read with its scenario.
        path: The HTML file to write (its folder must exist); written atomically.
        fps: Animation key frames per simulated second.

    Returns:
        ``path``.
    """
    robot, traj = result.robot, result.trajectory
    d = float(result.metrics["safety_distance_m"])
    recorder = SceneRecorder()
    vis = meshcat.Visualizer(window=recorder)
    keys = sample_ticks(traj.t, fps)
    tracks = _Tracks(traj.t[keys])
    lift = _Lift(robot, traj.q[0])

    points, source = _robot(vis, tracks, robot, traj.q[keys])
    b = traj.obstacle_points.shape[1]
    pairs = [nearest_pair(traj, robot, int(k), result.scenario) for k in keys] if b else []
    reach = bool(pairs) and all(p is not None for p in pairs)
    nearest = np.array([p.point for p in pairs]) if reach else None
    _critical_points(vis, tracks, robot, points, nearest)
    around = np.vstack([points.reshape(-1, 3), lift(traj.x)])
    _obstacles(vis, tracks, result.scenario, lift(traj.obstacle_points[keys]), d, lift.normal, around)
    if reach:
        frames = np.arange(len(keys))
        _nearest_pair(vis, tracks, points[frames, nearest], lift(np.array([p.b for p in pairs])))
    path_ticks = sample_ticks(traj.t, PATH_RATE)
    rs.add_line(vis, "/meshcat/paths/target", lift(traj.xd[path_ticks]), rs.TARGET)
    rs.add_line(vis, "/meshcat/paths/trace", lift(traj.x[path_ticks]), rs.TRACE)
    vis["/meshcat/paths/end_effector"].set_object(mg.Sphere(0.01), rs.material(rs.TRACE))
    tracks.add("/meshcat/paths/end_effector", "position", "vector3", lift(traj.x[keys]))

    floor = np.zeros(3)
    if lift.normal is not None:  # meshcat's floor grid just below the task plane
        floor[lift.normal] = lift.origin[lift.normal] - 0.05
    _frame_scene(vis, np.vstack([points.reshape(-1, 3), lift(traj.xd), lift(traj.x)]), lift.normal, floor)
    vis.window.send(SetAnimation(tracks, play=False))

    info = {
        "t": np.round(traj.t[keys], 4).tolist(),
        "pair": [p.name for p in pairs] if reach else [],
        "clearance": [round(p.clearance, 5) for p in pairs] if reach else [],
        "d": d,
    }
    title = f"{result.scenario.name} — {result.metrics.get('solver', '')}"
    legend = rs.legend_html(bool(robot.radii.max() == 0), d, source)
    return atomic_write(path, recorder.html(title, info, legend))
