"""Bring your own robot: a UR5 tracks a 6-D pose path while a measured sphere crosses its workspace.

The UR5 comes from example-robot-data as a ``pinocchio.RobotWrapper`` (its URDF and
collision meshes), and rnnctl generates its critical points from that collision geometry.
Each tick, a "sensor" reports the sphere's centre with 1 mm of Gaussian noise; the loop
feeds it to ``problem.update_obstacles`` (velocities estimated from successive positions)
and steps the controller. The sphere's ``margin = noise_margin(1 mm)`` (4σ) is added to d
for its rows, so that the true clearance keeps d despite the noise. A 6-joint arm on a 6-D
task has no redundancy: while the sphere passes, keeping d wins over the path (the QP's
tracking rows give way), and the tool returns to the path once the sphere has gone. The
script prints the clearance to the TRUE sphere (critical points and coal distance of the
collision meshes) and the steady pose error.

Run it: ``python examples/ur5_pose.py`` (about 10 s).
"""

import coal
import numpy as np
import pinocchio as pin

from rnnctl import Controller, ControlParameters, ControlProblem, SelfCollision, load_robot
from rnnctl.obstacles import Sphere, noise_margin
from rnnctl.qp import Path, PoseTask
from rnnctl.robot.distance import CollisionClearance
from rnnctl.robot.loading import installed_package_file, package_dirs

# -- your robot: a RobotWrapper from the URDF; critical points generated from its meshes --------
urdf = installed_package_file("example-robot-data", "robots/ur_description/urdf/ur5_robot.urdf")
wrapper = pin.RobotWrapper.BuildFromURDF(str(urdf), package_dirs(urdf))
robot = load_robot(wrapper, task_frame="tool0")
q0 = robot.configuration([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])  # elbow up, tool down

# -- the task: hold the tool's orientation, move it through three waypoints (cubic, 4 s) -------
start = robot.kinematics(q0)
p0, R0 = start.frame_position, start.frame_rotation
waypoints = [p0, p0 + [0.0, -0.15, 0.05], p0 + [-0.1, -0.25, 0.0], p0 + [-0.1, -0.3, -0.05]]
path = Path(waypoints, [0.0, 1.5, 3.0, 4.0], "cubic", orientation=R0)

# -- the obstacle: a 5 cm ball crossing over the forearm at 0.2 m/s, seen with 1 mm noise ------
d, radius, noise = 0.05, 0.05, 0.001  # [m]
dt, duration, steady_from = 1e-3, 7.0, 6.0  # [s]
sphere_start, sphere_velocity = np.array([0.25, 0.6, 0.58]), np.array([0.0, -0.2, 0.0])


def sphere_center(t: float) -> np.ndarray:
    return sphere_start + sphere_velocity * t


def run(avoidance: bool = True, solver: str = "rnn", seed: int = 0) -> dict:
    """One closed-loop run; the clearances to the true sphere and the steady pose error."""
    problem = ControlProblem(
        robot,
        [Sphere(sphere_center(0.0), radius, margin=noise_margin(noise))],  # d + 4 sigma for this sphere
        path,
        ControlParameters(safety_distance=d, avoidance=avoidance),
        task=PoseTask(),
        # The last waypoint folds wrist 2 to 13.5 mm of the forearm (coal, meshes): inside the
        # default self margin (1 cm between spheres that reach up to 1 cm beyond the meshes),
        # where the rows would hold the tool 7.6 cm short. A 5 mm margin lets it through.
        self_collision=SelfCollision(margin=0.005),
    )
    controller = Controller(problem, solver, control_dt=dt)  # "rnn", "osqp", "proxqp", ...
    rng = np.random.default_rng(seed)
    meter, ball = CollisionClearance(robot), coal.Sphere(radius)
    q = q0
    out = {"points_m": np.inf, "geometry_m": np.inf, "steady_m": 0.0, "steady_rad": 0.0, "max_m": 0.0}
    for k in range(int(round(duration / dt)) + 1):
        t = k * dt
        true_center = sphere_center(t)
        problem.update_obstacles(true_center + rng.normal(0.0, noise, 3), t=t)  # the sensor's reading
        qdot = controller.step(q, t)
        kin = controller.last_qp.kinematics
        points = np.linalg.norm(kin.points - true_center, axis=1) - robot.radii - radius
        out["points_m"] = min(out["points_m"], float(points.min()))
        geometry = meter.distance(q, [(ball, pin.SE3(np.eye(3), true_center))]).distance
        out["geometry_m"] = min(out["geometry_m"], geometry)
        error = float(np.linalg.norm(path.evaluate(t)[0] - kin.frame_position))
        out["max_m"] = max(out["max_m"], error)
        if t >= steady_from:
            out["steady_m"] = max(out["steady_m"], error)
            angle = float(np.linalg.norm(pin.log3(R0 @ kin.frame_rotation.T)))
            out["steady_rad"] = max(out["steady_rad"], angle)
        q = robot.integrate(q, qdot, dt)  # your robot would move here
    return out


if __name__ == "__main__":
    result = run()
    print(f"UR5 ({robot.a} generated critical points), pose path with a sphere crossing, d = {d} m")
    print(
        f"  clearance to the true sphere: critical points {result['points_m']:.4f} m, "
        f"geometry (coal) {result['geometry_m']:.4f} m"
    )
    print(
        f"  pose error: largest {result['max_m']:.1e} m (the tool gives way while the sphere passes), "
        f"steady (t >= {steady_from:g} s) {result['steady_m']:.1e} m, {result['steady_rad']:.1e} rad"
    )
