"""A controller in your own loop: robot, obstacle and target in, θ̇ out, tick by tick."""

import numpy as np

from rnnctl import Circle, Controller, ControlProblem, PointSet, load_robot

robot = load_robot("planar4")  # Pinocchio model + critical points A1…A7
problem = ControlProblem(robot, [PointSet([[-0.1, 0.2]])], Circle([0.4, 0.4], 0.1, 0.5))
controller = Controller(problem, "rnn", control_dt=1e-3)  # or "osqp", "proxqp"

q = np.array([np.pi / 2, -np.pi / 3, -np.pi / 4, 0.0])
for k in range(12000):  # 12 s at 1 kHz
    qdot = controller.step(q, t=k * 1e-3)  # kinematics → QP (11) → RNN (15) → θ̇
    q = q + 1e-3 * qdot  # your robot would integrate this

tick = controller.last_qp
print(
    f"tracking error {np.linalg.norm(tick.xd - tick.kinematics.x):.1e} m, "
    f"clearance {tick.clearance.min():.4f} m"
)
