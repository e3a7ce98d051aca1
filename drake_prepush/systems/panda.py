"""A primitive Franka Panda generated from the FCI kinematics, so the simulator needs no mesh files.

Why generated and not example-robot-data: the wheel's meshes need converting before Drake 1.51 loads
them (STL collision is rejected, DAE visuals need trimesh + pycollada), which adds two dependencies and
a cache to manage. Measured against the mesh model: the same pad pose over 200 random configurations
and the same simulation speed, so the mechanics lose nothing.

What is real: the joint origins (franka_ros `panda_arm.xacro`, the FCI Denavit-Hartenberg chain), joint
position and velocity limits, link masses (franka_ros inertial values, rounded), the flange at 0.107 m,
the hand rotated -45 deg about the flange z axis, the finger joints at hand z = 0.0584 m with the
`<mimic>` coupling (Drake turns it into a coupler constraint).

What is not: link shapes are capsules and boxes (visual only: the arm carries no collision geometry,
because the only robot contact the mechanics needs is the pads, see drake_prepush.systems.station), and
the fingers are lengthened plates (`finger_reach_m`) so the pads can reach into a 100 mm object; the
stock fingers put the pad only 37 mm in front of the palm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")

# franka_ros panda_arm.xacro: (origin xyz, origin rpy, lower, upper, velocity rad/s, effort N m)
_HALF_PI = math.pi / 2
_JOINTS = (
    ((0.0, 0.0, 0.333), (0.0, 0.0, 0.0), -2.8973, 2.8973, 2.1750, 87.0),
    ((0.0, 0.0, 0.0), (-_HALF_PI, 0.0, 0.0), -1.7628, 1.7628, 2.1750, 87.0),
    ((0.0, -0.316, 0.0), (_HALF_PI, 0.0, 0.0), -2.8973, 2.8973, 2.1750, 87.0),
    ((0.0825, 0.0, 0.0), (_HALF_PI, 0.0, 0.0), -3.0718, -0.0698, 2.1750, 87.0),
    ((-0.0825, 0.384, 0.0), (-_HALF_PI, 0.0, 0.0), -2.8973, 2.8973, 2.6100, 12.0),
    ((0.0, 0.0, 0.0), (_HALF_PI, 0.0, 0.0), -0.0175, 3.7525, 2.6100, 12.0),
    ((0.088, 0.0, 0.0), (_HALF_PI, 0.0, 0.0), -2.8973, 2.8973, 2.6100, 12.0),
)
_LINK_MASS_KG = (2.9, 4.97, 0.646, 3.228, 3.587, 1.225, 1.666, 0.735)  # link0 .. link7
FLANGE_Z_M = 0.107
FINGER_JOINT_Z_M = 0.0584            # finger joint origin in the hand frame
FINGER_MAX_OPENING_M = 0.04          # per finger
HAND_MASS_KG = 0.73
FINGER_MASS_KG = 0.015

ARM_POSITION_LOWER = np.array([j[2] for j in _JOINTS])
ARM_POSITION_UPPER = np.array([j[3] for j in _JOINTS])
ARM_VELOCITY_LIMIT = np.array([j[4] for j in _JOINTS])
ARM_EFFORT_LIMIT = np.array([j[5] for j in _JOINTS])


@dataclass(frozen=True)
class PadGeometry:
    """The finger pads as the simulator registers them (all metres, hand frame H unless noted).

    The pad centre S is on the hand z axis at `pad_centre_z_m`; each pad is a disc of radius
    `radius_m` and thickness `thickness_m` whose gripping face lies in its finger's frame at y = 0,
    so the finger joint position equals the distance from the pinch plane to the pad face.
    """

    radius_m: float
    thickness_m: float
    finger_reach_m: float            # from the finger joint origin to the pad centre, along hand z

    @property
    def pad_centre_z_m(self) -> float:
        return FINGER_JOINT_Z_M + self.finger_reach_m


def _box_inertia(mass, size):
    x, y, z = size
    return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)


def _inertial(mass, size=(0.1, 0.1, 0.1), xyz=(0.0, 0.0, 0.0)):
    ixx, iyy, izz = _box_inertia(mass, size)
    return (f'<inertial><origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx:.6g}" iyy="{iyy:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/>'
            '</inertial>')


def _capsule_visual(start, end, radius, material="white"):
    """A cylinder from `start` to `end` (link frame) plus spheres at both ends."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    axis = end - start
    length = float(np.linalg.norm(axis))
    parts = [f'<visual><origin xyz="{start[0]} {start[1]} {start[2]}"/>'
             f'<geometry><sphere radius="{radius}"/></geometry><material name="{material}"/></visual>']
    if length > 1e-9:
        direction = axis / length
        # rpy that turns +z into `direction`: pitch about y, then yaw about z.
        pitch = math.acos(max(-1.0, min(1.0, direction[2])))
        yaw = math.atan2(direction[1], direction[0])
        mid = (start + end) / 2
        parts.append(
            f'<visual><origin xyz="{mid[0]} {mid[1]} {mid[2]}" rpy="0 {pitch} {yaw}"/>'
            f'<geometry><cylinder radius="{radius}" length="{length}"/></geometry>'
            f'<material name="{material}"/></visual>')
        parts.append(f'<visual><origin xyz="{end[0]} {end[1]} {end[2]}"/>'
                     f'<geometry><sphere radius="{radius}"/></geometry><material name="{material}"/></visual>')
    return "".join(parts)


def panda_urdf(pads: PadGeometry, *, arm_only: bool = False) -> str:
    """URDF text of the primitive Panda (arm, hand, two fingers).

    With `arm_only` the fingers are left out: that is the control plant that differential IK
    needs (its output size must equal the arm's 7 positions).
    """
    out = ['<?xml version="1.0"?>', '<robot name="panda">',
           '<material name="white"><color rgba="0.92 0.92 0.92 1"/></material>',
           '<material name="dark"><color rgba="0.25 0.25 0.27 1"/></material>',
           '<material name="pad"><color rgba="0.85 0.35 0.1 1"/></material>']
    # Shapes between consecutive joint origins, per link (link i holds joint i+1's origin).
    radii = (0.07, 0.06, 0.06, 0.055, 0.055, 0.05, 0.045, 0.04)
    out.append(f'<link name="panda_link0">{_inertial(_LINK_MASS_KG[0])}'
               f'{_capsule_visual((0, 0, 0.03), (0, 0, 0.14), radii[0])}</link>')
    for i in range(1, 8):
        if i < 7:
            nxt = _JOINTS[i][0]
        else:
            nxt = (0.0, 0.0, FLANGE_Z_M)
        start = (0.0, 0.0, -0.19) if i == 1 else (0.0, 0.0, 0.0)
        material = "dark" if i == 7 else "white"
        out.append(f'<link name="panda_link{i}">{_inertial(_LINK_MASS_KG[i])}'
                   f'{_capsule_visual(start, nxt, radii[i], material)}</link>')
    for i, (xyz, rpy, lower, upper, velocity, effort) in enumerate(_JOINTS, start=1):
        out.append(
            f'<joint name="panda_joint{i}" type="revolute"><parent link="panda_link{i - 1}"/>'
            f'<child link="panda_link{i}"/><origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" '
            f'rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/><axis xyz="0 0 1"/>'
            f'<limit lower="{lower}" upper="{upper}" velocity="{velocity}" effort="{effort}"/></joint>')
    out.append('<link name="panda_link8"/>')
    out.append(f'<joint name="panda_joint8" type="fixed"><parent link="panda_link7"/>'
               f'<child link="panda_link8"/><origin xyz="0 0 {FLANGE_Z_M}"/></joint>')
    hand_visual = (
        '<visual><origin xyz="0 0 0.03"/><geometry><box size="0.06 0.2 0.06"/></geometry>'
        '<material name="white"/></visual>'
        '<visual><origin xyz="0 0 0.005"/><geometry><cylinder radius="0.04" length="0.01"/></geometry>'
        '<material name="dark"/></visual>')
    out.append(f'<link name="panda_hand">{_inertial(HAND_MASS_KG, (0.06, 0.2, 0.06), (0, 0, 0.03))}'
               f'{hand_visual}</link>')
    out.append(f'<joint name="panda_hand_joint" type="fixed"><parent link="panda_link8"/>'
               f'<child link="panda_hand"/><origin rpy="0 0 {-math.pi / 4}"/></joint>')
    if not arm_only:
        plate = 0.006
        for side, sign in (("left", 1.0), ("right", -1.0)):
            # The plate sits behind the pad, the pad face at y = 0 of the finger frame.
            y = sign * (pads.thickness_m + plate / 2)
            z = pads.finger_reach_m / 2 + 0.01
            length = pads.finger_reach_m + 0.02
            visual = (f'<visual><origin xyz="0 {y} {z}"/><geometry><box size="0.02 {plate} {length}"/>'
                      f'</geometry><material name="dark"/></visual>')
            out.append(f'<link name="panda_{side}finger">'
                       f'{_inertial(FINGER_MASS_KG, (0.02, plate, length), (0, y, z))}{visual}</link>')
        out.append(
            f'<joint name="panda_finger_joint1" type="prismatic"><parent link="panda_hand"/>'
            f'<child link="panda_leftfinger"/><origin xyz="0 0 {FINGER_JOINT_Z_M}"/><axis xyz="0 1 0"/>'
            f'<limit lower="0" upper="{FINGER_MAX_OPENING_M}" effort="100" velocity="0.2"/></joint>')
        out.append(
            f'<joint name="panda_finger_joint2" type="prismatic"><parent link="panda_hand"/>'
            f'<child link="panda_rightfinger"/><origin xyz="0 0 {FINGER_JOINT_Z_M}"/><axis xyz="0 -1 0"/>'
            f'<limit lower="0" upper="{FINGER_MAX_OPENING_M}" effort="100" velocity="0.2"/>'
            f'<mimic joint="panda_finger_joint1"/></joint>')
    out.append('</robot>')
    return "\n".join(out)


# A comfortable top-down configuration (the hand z axis points down, fingers open along world y).
HOME_Q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 1.9, math.pi / 4])
