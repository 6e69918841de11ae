"""Kinematics: robot models (DH tables, explicit chains, URDF), FK and the geometric Jacobian.

Every model is reduced to one serial chain (:mod:`gdls_ik.kinematics.chain`) whose FK + Jacobian, one
configuration or a batch (its halves in two threads), run in the kernel (:mod:`gdls_ik.native`). Imports only
:mod:`gdls_ik.exceptions`, :mod:`gdls_ik.paths`, :mod:`gdls_ik.batching` and :mod:`gdls_ik.native`.
"""

from gdls_ik.kinematics.robot import Robot, builtin_robots, load_robot, robot_from_urdf

__all__ = ["Robot", "builtin_robots", "load_robot", "robot_from_urdf"]
