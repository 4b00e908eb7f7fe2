"""Robot models shipped with rnnctl (installed as ``rnnctl.models``).

Each robot is a URDF plus a TOML specification of its critical points (paper §2.1) and
task frame. ``planar.py`` generates the planar arms' URDF; the iiwa URDF is written by
hand from KUKA's published kinematics (see its header).
"""
