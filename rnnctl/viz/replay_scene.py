"""What the browser replay shows, as meshcat objects: robot geometry, obstacles, markers.

The robot is drawn with its visual meshes (``robot.visual_model``); a URDF without visual
geometry falls back to its collision geometry (the iiwa 14), and a model with neither (the
planar arm) to cylinders between consecutive joints (:func:`link_geometry`). Obstacles are
drawn at their true size in their own frame (:mod:`rnnctl.viz.geometry`), their keep-out
surfaces at distance d translucent around them.
"""

from __future__ import annotations

import meshcat.geometry as mg
import numpy as np
import pinocchio as pin

from rnnctl.viz.geometry import Ball, align_z

#: Colours (RGB in [0, 1]) of the replay; the browser test looks for ROBOT.
ROBOT = (0.95, 0.5, 0.05)
CRITICAL = (0.15, 0.55, 0.95)
NEAREST = (0.85, 0.0, 0.85)
OBSTACLE = (0.8, 0.08, 0.08)
TARGET = (0.1, 0.1, 0.1)
TRACE = (0.12, 0.47, 0.71)

#: Opacity of the robot drawn from collision geometry or as links (the critical points inside show).
ROBOT_OPACITY = 0.6
#: Radius [m] of the links drawn for a model without geometry, and of the markers of points.
LINK_RADIUS = 0.012
MARKER_RADIUS = 0.016
KEEP_OUT_OPACITY = 0.18


def hex_colour(rgb) -> int:
    """0xRRGGBB of an RGB triple in [0, 1]."""
    r, g, b = (int(round(255 * c)) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


def css_colour(rgb) -> str:
    """#rrggbb of an RGB triple in [0, 1]."""
    return f"#{hex_colour(rgb):06x}"


def material(rgb, opacity: float = 1.0) -> mg.MeshPhongMaterial:
    """A Phong material; translucent below opacity 1."""
    return mg.MeshPhongMaterial(color=hex_colour(rgb), opacity=opacity, transparent=opacity < 1)


class MeshGeometry(mg.TriangularMeshGeometry):
    """A :class:`~rnnctl.obstacles.surfaces.Mesh`, with its normals where it has them (shading)."""

    def __init__(self, mesh):
        super().__init__(mesh.vertices, mesh.triangles())
        self.normals = None if mesh.normals is None else np.asarray(mesh.normals, dtype=np.float32)

    def lower(self, object_data):
        data = super().lower(object_data)
        if self.normals is not None:
            data["data"]["attributes"]["normal"] = mg.pack_numpy_array(self.normals.T)
        return data


def geometry(surface) -> mg.Geometry:
    """meshcat's geometry of a drawing primitive: a sphere for a :class:`Ball`, else the mesh."""
    return mg.Sphere(surface.radius) if isinstance(surface, Ball) else MeshGeometry(surface)


def link_geometry(robot) -> pin.GeometryModel:
    """Cylinders from each joint to its children (the last to the task point), spheres at the joints."""
    model = robot.model
    geom = pin.GeometryModel()
    children = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[model.parents[j]].append(j)
    task = model.frames[robot.task_frame_id]
    for j in range(1, model.njoints):
        ends = [np.array(model.jointPlacements[c].translation) for c in children[j]]
        if not ends and task.parentJoint == j:
            ends = [np.array(task.placement.translation)]
        color = np.array([*ROBOT, ROBOT_OPACITY])
        joint_ball = pin.GeometryObject(f"joint{j}", j, pin.SE3.Identity(), _coal().Sphere(1.5 * LINK_RADIUS))
        joint_ball.meshColor = color
        geom.addGeometryObject(joint_ball)
        for k, end in enumerate(ends):
            length = float(np.linalg.norm(end))
            if length < 1e-9:
                continue
            placement = pin.SE3(align_z(end / length), end / 2)
            link = pin.GeometryObject(f"link{j}_{k}", j, placement, _coal().Cylinder(LINK_RADIUS, length))
            link.meshColor = color
            geom.addGeometryObject(link)
    return geom


def _coal():
    import coal

    return coal


def robot_geometry(robot) -> tuple[pin.GeometryModel, str]:
    """The geometry to draw and where it came from: ``visual``, ``collision`` or ``links``."""
    if robot.visual_model is not None:
        return robot.visual_model, "visual"
    if robot.collision_model is not None:
        return robot.collision_model, "collision"
    return link_geometry(robot), "links"


def keep_out_disk(radius: float, normal_axis: int) -> tuple[mg.Geometry, np.ndarray]:
    """A flat disk (a 2-D keep-out circle in a planar task) and its rotation (4, 4) from meshcat's y axis."""
    rot = np.eye(4)
    if normal_axis == 2:  # meshcat cylinders run along y; turn y onto z
        rot[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    elif normal_axis == 0:
        rot[:3, :3] = [[0, 1, 0], [-1, 0, 0], [0, 0, 1]]
    return mg.Cylinder(0.002, radius), rot


def add_obstacle(vis, path: str, obstacle, d: float, planar_normal: int | None, view=None) -> np.ndarray:
    """Add one obstacle (or one of its points) under ``path``; return its fixed rotation (3, 3).

    The body and the keep-out surface at distance d are the kind's
    (:meth:`~rnnctl.obstacles.Obstacle.surface`); a body of no size (a point) is a marker,
    and its keep-out a flat disk in a planar task.

    Args:
        vis: A meshcat visualizer (or recorder-backed one).
        path: Node of this obstacle; its transform is then the obstacle's pose.
        obstacle: Any obstacle (a point set or a cloud: one node per point, pass each).
        d: Safety distance [m] (the keep-out surface's offset).
        planar_normal: World axis normal to the task plane for a planar task (keep-out
            drawn as a disk), or None in 3-D.
        view: What is worth drawing of an unbounded obstacle (relative to its reference point);
            a bounded one is drawn whole (the replay can be turned and zoomed).
    """
    node = vis[path]
    view = None if obstacle.bounded else view
    body, keep = obstacle.surface(0.0, view), obstacle.surface(d, view)
    if body is not None:
        node["body"].set_object(geometry(body), material(OBSTACLE, 0.85))
        if d > 0:
            node["keepout"].set_object(geometry(keep), material(OBSTACLE, KEEP_OUT_OPACITY))
        return obstacle.frame_rotation
    node["body"].set_object(mg.Sphere(MARKER_RADIUS), material(OBSTACLE))
    if keep is None:  # d = 0: no keep-out surface
        pass
    elif planar_normal is None:
        node["keepout"].set_object(geometry(keep), material(OBSTACLE, KEEP_OUT_OPACITY))
    else:
        disk, rot = keep_out_disk(d, planar_normal)
        node["keepout"].set_object(disk, material(OBSTACLE, 2 * KEEP_OUT_OPACITY))
        node["keepout"].set_transform(rot)
    return np.eye(3)


def add_line(vis, path: str, points: np.ndarray, rgb) -> None:
    """A polyline through ``points`` (k, 3)."""
    geometry = mg.PointsGeometry(np.asarray(points, dtype=np.float32).T)
    vis[path].set_object(mg.Line(geometry, mg.LineBasicMaterial(color=hex_colour(rgb), linewidth=2)))


def legend_html(radii_zero: bool, d: float, source: str) -> str:
    """The colour legend of the info box."""
    robot = {"visual": "robot (visual meshes, their own colours)", "collision": "robot (collision geometry)"}
    entries = [
        (None if source == "visual" else ROBOT, robot.get(source, "robot (links between joints)")),
        (CRITICAL, "critical points" + (" (r_i = 0: markers)" if radii_zero else " (radius r_i)")),
        (NEAREST, "nearest pair"),
        (OBSTACLE, f"obstacle (true size); translucent: keep-out at d = {d:g} m"),
        (TARGET, "target path x_d"),
        (TRACE, "end-effector trace x"),
    ]
    swatch = '<span class="swatch" style="background:{}"></span>'
    return "<br>".join((swatch.format(css_colour(c)) if c else swatch.format("none")) + t for c, t in entries)
