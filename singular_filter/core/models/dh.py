"""
Standard Denavit-Hartenberg tables, their forward kinematics, and their URDF.

Convention (standard DH, the paper's Table I): the transform from frame i-1 to frame i is

    T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)

so joint i rotates about z_{i-1}. In the generated URDF, link ``link{i}`` is frame i-1
rotated by theta_i (the joint frame), and the constant part Tz(d_i) Tx(a_i) Rx(alpha_i)
becomes the ``<origin>`` of the next joint (or of the fixed ``tool`` joint after the last
row). ``base_link`` is DH frame 0 and ``tool`` is DH frame n. Lengths in metres, angles in
radians (``alpha_deg`` in the table is in degrees, as printed in the paper).

``dh_forward`` multiplies the DH matrices directly: it is an independent reference for the
Pinocchio model built from the URDF.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np


class DHRow(NamedTuple):
    """One standard DH row: link length a [m], offset d [m], twist alpha [deg]; theta varies."""

    a: float
    d: float
    alpha_deg: float


class JointLimit(NamedTuple):
    """Position range [rad] and maximum speed [rad/s] of one revolute joint."""

    lower: float
    upper: float
    velocity: float
    effort: float = 100.0


# Maciejewski & Klein 1988, Table I (PUMA robot).
PUMA_DH: tuple[DHRow, ...] = (
    DHRow(a=0.000, d=0.000, alpha_deg=-90.0),
    DHRow(a=0.432, d=0.149, alpha_deg=0.0),
    DHRow(a=-0.020, d=0.000, alpha_deg=90.0),
    DHRow(a=0.000, d=0.433, alpha_deg=-90.0),
    DHRow(a=0.000, d=0.000, alpha_deg=90.0),
    DHRow(a=0.000, d=0.056, alpha_deg=0.0),
)

_DEG = math.pi / 180.0

# Position ranges: the PUMA 560 ranges of P. Corke's Robotics Toolbox (mdl_puma560:
# qlim = [-160 160; -45 225; -225 45; -110 170; -100 100; -266 266] deg), adapted to Table I.
# Table I has alpha_1 = -90 deg and alpha_3 = +90 deg where Corke has +90 and -90, which
# flips the sense of theta_2 and theta_3 (here theta_2 = -90 deg points the upper arm up and
# the elbow is fully extended at theta_3 = 90 deg + atan(0.020/0.433) = 92.6 deg), so those
# two ranges are mirrored: theta_2 in [-225, 45], theta_3 in [-45, 225]. theta_4 uses a
# symmetric +-170 deg instead of [-110, 170]. theta_5 in [-100, 100] contains the wrist
# singularity theta_5 = 0 with both signs on either side.
# Velocity limits: nominal values of the order of the PUMA 560's maximum joint rates
# (about 1.5-3 rad/s for the three arm joints and 4-5 rad/s for the wrist, the figures
# commonly quoted for the Unimate 500-series; no manufacturer sheet was available to cite
# exactly, so treat them as representative, not authoritative).
PUMA_LIMITS: tuple[JointLimit, ...] = (
    JointLimit(-160.0 * _DEG, 160.0 * _DEG, 2.0),
    JointLimit(-225.0 * _DEG, 45.0 * _DEG, 2.0),
    JointLimit(-45.0 * _DEG, 225.0 * _DEG, 2.0),
    JointLimit(-170.0 * _DEG, 170.0 * _DEG, 4.0),
    JointLimit(-100.0 * _DEG, 100.0 * _DEG, 4.0),
    JointLimit(-266.0 * _DEG, 266.0 * _DEG, 4.0),
)


def dh_matrix(row: DHRow, theta: float) -> np.ndarray:
    """Homogeneous 4x4 T = Rz(theta) Tz(d) Tx(a) Rx(alpha) of one standard DH row."""
    ct, st = math.cos(theta), math.sin(theta)
    alpha = row.alpha_deg * _DEG
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, row.a * ct],
            [st, ct * ca, -ct * sa, row.a * st],
            [0.0, sa, ca, row.d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_forward(rows: Sequence[DHRow], q: Sequence[float]) -> np.ndarray:
    """Pose 0_T_n (4x4) of DH frame n in frame 0: the product T_1(q_1) ... T_n(q_n)."""
    if len(q) != len(rows):
        raise ValueError(f'dh_forward: q has {len(q)} entries but the table has {len(rows)} rows')
    T = np.eye(4)
    for row, theta in zip(rows, q):
        T = T @ dh_matrix(row, float(theta))
    return T


def _fmt(x: float) -> str:
    """Shortest float text that round-trips, with -0 written as 0 (stable file contents)."""
    return repr(float(x) + 0.0)


def _inertial(indent: str) -> str:
    # A small nominal mass: kinematics ignores it, but parsers and tools expect one per link.
    return (
        f'{indent}<inertial>\n'
        f'{indent}  <origin xyz="0 0 0" rpy="0 0 0"/>\n'
        f'{indent}  <mass value="1.0"/>\n'
        f'{indent}  <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>\n'
        f'{indent}</inertial>\n'
    )


def dh_to_urdf(
    rows: Sequence[DHRow],
    name: str,
    limits: Sequence[JointLimit],
    base_link: str = 'base_link',
    tip_link: str = 'tool',
) -> str:
    """
    URDF text of a revolute chain described by standard DH rows (see module docstring).

    Joints are named ``joint1..n``, links ``link1..n``; the fixed joint ``tool_joint``
    carries the last row's constant transform to ``tip_link`` (DH frame n).
    """
    if len(limits) != len(rows):
        raise ValueError(f'dh_to_urdf: {len(limits)} limits for {len(rows)} DH rows')
    out = [
        '<?xml version="1.0"?>\n',
        f'<!-- Generated by singular_filter.core.models.dh.dh_to_urdf from a standard DH table:\n'
        f'     T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i); {base_link} = DH frame 0,\n'
        f'     {tip_link} = DH frame {len(rows)}. Do not edit by hand: regenerate. -->\n',
        f'<robot name="{name}">\n',
        f'  <link name="{base_link}">\n',
        _inertial('    '),
        '  </link>\n',
    ]
    parent = base_link
    origin = (0.0, 0.0, 0.0)  # xyz; rpy roll = alpha of the previous row
    roll = 0.0
    for i, (row, lim) in enumerate(zip(rows, limits), start=1):
        child = f'link{i}'
        out += [
            f'  <link name="{child}">\n',
            _inertial('    '),
            '  </link>\n',
            f'  <joint name="joint{i}" type="revolute">\n',
            f'    <parent link="{parent}"/>\n',
            f'    <child link="{child}"/>\n',
            f'    <origin xyz="{_fmt(origin[0])} {_fmt(origin[1])} {_fmt(origin[2])}" '
            f'rpy="{_fmt(roll)} 0 0"/>\n',
            '    <axis xyz="0 0 1"/>\n',
            f'    <limit lower="{_fmt(lim.lower)}" upper="{_fmt(lim.upper)}" '
            f'velocity="{_fmt(lim.velocity)}" effort="{_fmt(lim.effort)}"/>\n',
            '  </joint>\n',
        ]
        parent = child
        # Tz(d) Tx(a) Rx(alpha) = translation (a, 0, d) followed by roll alpha.
        origin = (row.a, 0.0, row.d)
        roll = row.alpha_deg * _DEG
    out += [
        f'  <link name="{tip_link}">\n',
        _inertial('    '),
        '  </link>\n',
        '  <joint name="tool_joint" type="fixed">\n',
        f'    <parent link="{parent}"/>\n',
        f'    <child link="{tip_link}"/>\n',
        f'    <origin xyz="{_fmt(origin[0])} {_fmt(origin[1])} {_fmt(origin[2])}" '
        f'rpy="{_fmt(roll)} 0 0"/>\n',
        '  </joint>\n',
        '</robot>\n',
    ]
    return ''.join(out)


def puma560_urdf() -> str:
    """Return the text of the shipped ``puma560.urdf``: Table I with the limits above."""
    return dh_to_urdf(PUMA_DH, 'puma560', PUMA_LIMITS)
