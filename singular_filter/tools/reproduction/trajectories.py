"""
The desired paths of the paper's section VI, with every choice the text leaves open.

All paths are sampled once per computation interval, as in the paper: ``positions[k]`` is the
desired tip position at interval k, so ``positions[k+1] - positions[k]`` is the desired
velocity ẋ_d of that interval (per interval, not per second).

Choices (the text does not fix them; see docs/reproduction.md for the reasoning):

2-link square (Figure 2), centimetres. The base is at the origin; the side DA lies on the line
y = 10 cm ("offset by 10 cm from the base"), so its midpoint (0, 10) is at the folded-elbow
distance l1 − l2 = 10 cm: the internal singularity. A = (100, 10), B = (100, 210),
C = (−100, 210), D = (−100, 10): then B and C are 232.6 cm from the base, 22.6 cm beyond the
reach of 210 cm (the paper's "approximately 23 cm"), and the midpoint of BC is exactly at reach.
The arm starts at A, elbow at θ2 > 0, and runs A→B→C→D→A at 1 cm per interval (800 intervals).

PUMA (metres, radians), orientation held at the midpoint configuration's throughout:
A: a vertical circle of radius 5 cm in the arm's plane, 200 intervals (2π·5 cm / 200 =
1.571 mm per interval, the paper's 1.57), from the bottom; its top is the wrist singularity
θ5 = 0 with the upper arm 45° up and the forearm horizontal.
B: a straight 20 cm line along the base x axis with a cosine position profile,
p = p_m + 0.1 m · (−cos(πk/N)) e_x, N = 200 (peak speed π·0.1/200 = 1.571 mm per interval);
its midpoint puts the wrist centre in the plane of axes 1 and 2 (the shoulder singularity);
the hand orientation is that of the wrist singularity 3 cm before the end, tilted by 3°, so
the path ends near the wrist singularity, as the paper describes.
C: two straight segments of 100 intervals, (+1, 0, +1) mm then (+1, 0, −1) mm per interval
(√2 mm per interval), whose vertex is the triple singularity: elbow fully extended
(θ3 = atan2(d4, a3)), wrist centre in the plane of axes 1 and 2, θ5 = 0 (the arm upright).
C modified: the first half of C, then the position held at the vertex and the orientation
turned about the axis of joint 5 at 5 mrad per interval for 100 intervals.
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np
import pinocchio as pin
from singular_filter.core.kinematics import ArmKinematics, solve_pose
from singular_filter.core.models.dh import PUMA_DH
from singular_filter.core.task_space import TaskSpace


@dataclass(frozen=True)
class Trajectory:
    """
    A desired tip path sampled per interval, the arm's start and where its singularity is.

    positions: (N+1, 3) desired tip positions in task units (cm for the 2-link, m for PUMA).
    rotations: (N+1, 3, 3) desired orientations, or None for a position-only task.
    q0: the initial joint configuration. unit_scale: task units per metre (100 for cm).
    singular_window: (first, last) interval indices of the singular neighbourhood in which
    the paper reports its figures. midpoint: interval of the commanded singular configuration.
    """

    name: str
    model: str
    task: TaskSpace
    q0: np.ndarray
    positions: np.ndarray
    rotations: Optional[np.ndarray]
    unit_scale: float = 1.0
    singular_window: tuple = (0, 0)
    midpoint: int = 0
    description: str = ''

    @property
    def intervals(self) -> int:
        return len(self.positions) - 1


# -- 2-link ---------------------------------------------------------------------------------

L1_CM, L2_CM = 110.0, 100.0


def planar_square(elbow_sign: float = 1.0, phase: float = 0.0) -> Trajectory:
    """
    Return the 200 cm square ABCD of Figure 2 at 1 cm per interval, starting at A.

    elbow_sign picks the elbow branch of the start (+1: θ2 > 0, the reproduction's choice);
    phase shifts every sample along the path by that fraction of an interval (0 ≤ phase < 1),
    so that no sample need fall on a corner or on DA's midpoint: the robustness runs.
    """
    corners = [np.array(p, float) for p in ((100, 10), (100, 210), (-100, 210), (-100, 10))]
    corners.append(corners[0])

    def at(arc: float) -> np.ndarray:
        side = min(int(arc // 200.0), 3)
        start, end = corners[side], corners[side + 1]
        return start + (end - start) * (arc - 200.0 * side) / 200.0

    pts = [at((k + phase) % 800.0) for k in range(801)]
    positions = np.column_stack([np.array(pts), np.zeros(len(pts))])
    q0 = _planar_ik(pts[0][0], pts[0][1], elbow_sign=elbow_sign)
    mid = 700  # midpoint of DA: interval 600 is D, 800 is A
    return Trajectory(
        name='2link_square',
        model='planar_2link',
        task=TaskSpace.parse('vx,vy'),
        q0=q0,
        positions=positions,
        rotations=None,
        unit_scale=100.0,
        singular_window=(mid - 50, mid + 50),
        midpoint=mid,
        description='200 cm square ABCD, 1 cm/interval; window: ±50 cm around the DA midpoint',
    )


def _planar_ik(x: float, y: float, elbow_sign: float) -> np.ndarray:
    """Closed-form inverse kinematics of the two-link arm (cm), elbow branch by sign."""
    c2 = (x * x + y * y - L1_CM**2 - L2_CM**2) / (2 * L1_CM * L2_CM)
    t2 = elbow_sign * math.acos(max(-1.0, min(1.0, c2)))
    t1 = math.atan2(y, x) - math.atan2(L2_CM * math.sin(t2), L1_CM + L2_CM * math.cos(t2))
    return np.array([t1, t2])


# -- PUMA -----------------------------------------------------------------------------------

_A2, _D2 = PUMA_DH[1].a, PUMA_DH[1].d
_A3, _D4 = PUMA_DH[2].a, PUMA_DH[3].d
THETA3_EXTENDED = math.atan2(_D4, _A3)  # wrist centre on the line of link 2


def shoulder_theta2(theta3: float) -> float:
    """θ2 that puts the wrist centre in the plane of axes 1 and 2 (shoulder singularity)."""
    A = _A2 + _A3 * math.cos(theta3) + _D4 * math.sin(theta3)
    B = _D4 * math.cos(theta3) - _A3 * math.sin(theta3)
    return math.atan2(-A, B)


def _puma_case(name, kin, positions, R_fixed, seed, window, description) -> Trajectory:
    """Build a PUMA trajectory at fixed orientation, its start solved from `seed`."""
    n = len(positions)
    rot = np.repeat(R_fixed[None], n, axis=0)
    q0 = solve_pose(kin, rot[0], positions[0], seed)
    return Trajectory(
        name=name,
        model='puma560',
        task=TaskSpace.parse('vx,vy,vz,wx,wy,wz'),
        q0=q0,
        positions=positions,
        rotations=rot,
        unit_scale=1.0,
        singular_window=window,
        midpoint=(n - 1) // 2,
        description=description,
    )


def puma_a(kin: ArmKinematics) -> Trajectory:
    """Trajectory A: vertical circle, radius 5 cm, 200 intervals, wrist singularity at the top."""
    q_top = np.array([0.0, -math.pi / 4, 3 * math.pi / 4, 0.0, 0.0, 0.0])
    R_top, p_top = kin.forward(q_top)
    r, N = 0.05, 200
    centre = p_top - np.array([0.0, 0.0, r])
    phi = 2 * math.pi * np.arange(N + 1) / N  # phi = 0 at the bottom, pi at the top
    positions = centre + r * np.column_stack([np.sin(phi), np.zeros(N + 1), -np.cos(phi)])
    seed = q_top + np.array([0.0, 0.1, -0.1, 0.0, 0.3, 0.0])
    return _puma_case(
        'puma_A',
        kin,
        positions,
        R_top,
        seed,
        (75, 125),
        'circle r = 5 cm in the arm plane, 1.571 mm/interval; wrist singularity '
        'at the top (interval 100); window: intervals 75-125',
    )


def puma_b(kin: ArmKinematics) -> Trajectory:
    """Trajectory B: cosine-profiled 20 cm line through the shoulder, ending near the wrist."""
    theta3 = 3 * math.pi / 4 - 0.2
    q_mid = np.array([0.0, shoulder_theta2(theta3), theta3, 0.0, 0.0, 0.0])
    N, D = 200, 0.1
    k = np.arange(N + 1)
    offsets = -D * np.cos(math.pi * k / N)
    wc_mid = kin.frame_positions(q_mid)[4]
    # Orientation: the hand aligned with the forearm 3 cm before the end, then tilted 3°.
    R_probe = _wrist_aligned_rotation(kin, q_mid, wc_mid + np.array([D - 0.03, 0, 0]))
    R_fixed = R_probe @ pin.exp3(np.array([math.radians(3.0), 0.0, 0.0]))
    wc_offset = R_fixed[:, 2] * PUMA_DH[5].d  # tip = wrist centre + d6 · approach
    positions = wc_mid + wc_offset + np.outer(offsets, [1.0, 0.0, 0.0])
    seed = q_mid + np.array([0.0, -0.2, 0.0, 0.0, 0.4, 0.0])
    return _puma_case(
        'puma_B',
        kin,
        positions,
        R_fixed,
        seed,
        (80, 120),
        '20 cm line along x, cosine profile, peak 1.571 mm/interval; shoulder '
        'singularity at interval 100, near-wrist-singularity at the end; '
        'window: intervals 80-120',
    )


def _wrist_aligned_rotation(kin, q_guess, wc_target) -> np.ndarray:
    """
    Orientation whose approach axis is the forearm axis when the wrist centre is at target.

    Solves the position of the wrist centre with joints 1-3 (θ4..θ6 = 0), then returns the
    tip rotation there: at θ5 = 0 the approach axis equals the forearm axis (z3).
    """
    q = np.array(q_guess, float)
    q[3:] = 0.0
    for _ in range(100):
        pts = kin.frame_positions(q)
        e = wc_target - pts[4]
        if np.linalg.norm(e) < 1e-12:
            break
        h = 1e-7
        Jw = np.empty((3, 3))
        for i in range(3):
            dq = q.copy()
            dq[i] += h
            Jw[:, i] = (kin.frame_positions(dq)[4] - pts[4]) / h
        q[:3] += np.linalg.lstsq(Jw, e, rcond=None)[0]
    return kin.forward(q)[0]


def puma_c_vertex(kin: ArmKinematics):
    """Return the triple singularity: elbow extended, wrist centre over the shoulder, θ5 = 0."""
    q = np.array([0.0, shoulder_theta2(THETA3_EXTENDED), THETA3_EXTENDED, 0.0, 0.0, 0.0])
    R, p = kin.forward(q)
    return q, R, p


def puma_c(kin: ArmKinematics) -> Trajectory:
    """Trajectory C: two √2 mm/interval segments meeting at the triple singularity."""
    q_v, R_v, p_v = puma_c_vertex(kin)
    k = np.arange(201)
    up = np.minimum(k, 100) - 100  # -100..0 then 0
    down = np.maximum(k - 100, 0)  # 0 then 0..100
    positions = p_v + 1e-3 * np.column_stack([up + down, np.zeros(201), up - down])
    seed = q_v + np.array([0.0, 0.3, -0.5, 0.0, 0.3, 0.0])
    return _puma_case(
        'puma_C',
        kin,
        positions,
        R_v,
        seed,
        (80, 120),
        'two segments (+1,0,+1) then (+1,0,-1) mm/interval; triple singularity '
        'at the vertex (interval 100); window: intervals 80-120',
    )


def puma_c_modified(kin: ArmKinematics, rate: float = 5e-3) -> Trajectory:
    """Figure 10's case: first half of C, then a rotation about joint 5's axis at the vertex."""
    q_v, R_v, p_v = puma_c_vertex(kin)
    base = puma_c(kin)
    axis5 = _joint_axis(kin, q_v, 4)
    positions = base.positions.copy()
    positions[101:] = p_v
    rotations = base.rotations.copy()
    for k in range(101, 201):
        rotations[k] = pin.exp3(axis5 * rate * (k - 100)) @ R_v
    return Trajectory(
        name='puma_C_modified',
        model='puma560',
        task=base.task,
        q0=base.q0,
        positions=positions,
        rotations=rotations,
        unit_scale=1.0,
        singular_window=(90, 140),
        midpoint=100,
        description=f"C to the vertex, then rotation about joint 5's axis at "
        f'{rate * 1e3:g} mrad/interval; window: intervals 90-140',
    )


def _joint_axis(kin: ArmKinematics, q, index) -> np.ndarray:
    """Return the unit axis (base frame) of joint `index`: its Jacobian column's angular part."""
    w = kin.jacobian(q)[3:, index]
    return w / np.linalg.norm(w)


def paper_cases(kin_puma: ArmKinematics):
    """All section VI trajectories, in the paper's order."""
    return [
        planar_square(),
        puma_a(kin_puma),
        puma_b(kin_puma),
        puma_c(kin_puma),
        puma_c_modified(kin_puma),
    ]
