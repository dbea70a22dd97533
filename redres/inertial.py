"""Inertial parameters and actuator torque limits of the paper's arms (Baxter's), for their dynamics.

The paper's DH table (Table 1, :data:`redres.robots.PAPER_DH`) is Rethink
Robotics' Baxter arm, so its links get Baxter's published inertial
parameters: the mass [kg], the centre of mass [m] and the inertia tensor
about it [kg·m²] of each arm link (upper shoulder … wrist) as Rethink's
URDF of the robot (``baxter_description``) gives them, and its joints the
effort limits of that URDF (50 N·m for the shoulder and elbow joints, 15 N·m
for the wrist joints).

Each link's values are expressed in the frame of the joint that moves it;
in Baxter's URDF a link's frame also sits on that joint with z along its
axis, and the values are used as they are. The two conventions can differ
by a rotation about the axis (and the DH joint frames do not sit exactly
where Baxter's URDF puts its joints), so these are a documented, realistic
mass distribution of the right size for this arm, not an identification of
it. The hand and gripper are not included.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["BAXTER_LINKS", "BAXTER_EFFORT", "baxter_inertias"]

#: Per link (joint 1 … 7): (mass [kg], centre of mass (3,) [m], (ixx, ixy, ixz, iyy, iyz, izz) [kg·m²]
#: about it), from Baxter's URDF (links upper_shoulder … wrist).
BAXTER_LINKS: tuple[tuple[float, tuple[float, float, float], tuple[float, ...]], ...] = (
    (5.70044, (0.01783, 0.00086, 0.19127),
     (0.04709102262, 0.00012787556, 0.00614870039, 0.03766976455, 0.00078086899, 0.03595988478)),
    (3.22698, (0.06845, 0.00269, -0.00529),
     (0.01175209419, -0.00030096398, 0.00207675762, 0.0278859752, -0.00018821993, 0.02078749298)),
    (4.31272, (-0.00276, 0.00132, 0.18086),
     (0.02661733557, 0.00029270634, 0.00392189887, 0.02844355207, 0.0010838933, 0.01248008322)),
    (2.07206, (0.02611, 0.00159, -0.01117),
     (0.00711582686, 0.00036036173, 0.0007459496, 0.01318227876, -0.00019663418, 0.00926852064)),
    (2.24665, (-0.00168, 0.0046, 0.13952),
     (0.01667742825, 0.00018403705, 0.00018657629, 0.01675457264, -0.00064732352, 0.0037463115)),
    (1.60979, (0.06041, 0.00697, 0.006),
     (0.00387607152, -0.00044384784, -0.00021115038, 0.00700537914, 0.00015348067, 0.0055275524)),
    (0.35093, (0.00198, 0.00125, 0.01855),
     (0.00025289155, 0.00000575311, -0.00000159345, 0.0002688601, -0.00000519818, 0.0003074118)),
)

#: Baxter's joint effort limits [N·m] (its URDF): shoulder and elbow joints 50, wrist joints 15.
BAXTER_EFFORT: tuple[float, ...] = (50.0, 50.0, 50.0, 50.0, 15.0, 15.0, 15.0)


def baxter_inertias() -> list[pin.Inertia]:
    """The seven links' :data:`BAXTER_LINKS` as Pinocchio inertias (each in its joint's frame)."""
    out = []
    for mass, com, (ixx, ixy, ixz, iyy, iyz, izz) in BAXTER_LINKS:
        tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        out.append(pin.Inertia(mass, np.array(com), tensor))
    return out
