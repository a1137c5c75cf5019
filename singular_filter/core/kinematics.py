"""
Forward kinematics and Jacobians of a serial chain, from a URDF, through Pinocchio.

``ArmKinematics`` reduces a URDF model to the chain base -> tip: the joints that move the tip
relative to the base are controlled, every other joint is locked at 0 (its neutral value).

Conventions (all in SI units: metres, radians, seconds):

- ``q`` is an n-vector of joint coordinates in the order of ``joint_names``. A continuous
  joint is one angle [rad] here; Pinocchio's (cos, sin) pair is built internally.
- ``forward(q) -> (R, p)``: rotation (3, 3) and origin (3,) [m] of the tip frame in the base
  frame, i.e. x_base = R x_tip + p.
- ``jacobian(q, expressed_in) -> J`` (6, n) with rows [vx vy vz wx wy wz]: the twist of the tip
  frame's origin, J qdot = [v; w] with v [m/s] the velocity of the tip origin and w [rad/s] the
  angular velocity. ``expressed_in="base"`` gives both in base axes (Pinocchio
  LOCAL_WORLD_ALIGNED rotated into the base); ``"tip"`` gives them in tip axes (LOCAL).

An instance holds one Pinocchio ``Data`` work buffer: use one instance per thread.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
from singular_filter.core.errors import ConfigError, InputError, ModelError, ShapeError
from singular_filter.core.models import BUILTIN_MODELS, builtin_urdf_path

_EXPRESSIONS = ('base', 'tip')


def pose_error(R_d: np.ndarray, p_d: np.ndarray, R_a: np.ndarray, p_a: np.ndarray) -> np.ndarray:
    """
    Pose error (6,) = [p_d - p_a; log3(R_d R_a^T)] in base axes (the x_d - x_a of eq. 36).

    The rotational part is the rotation vector [rad] that turns the actual orientation R_a
    into the desired R_d, expressed in the base frame; for small errors it is the angular
    velocity [rad/s] that closes the gap in one second.
    """
    e = np.empty(6)
    e[:3] = np.asarray(p_d, dtype=float) - np.asarray(p_a, dtype=float)
    e[3:] = pin.log3(np.asarray(R_d, dtype=float) @ np.asarray(R_a, dtype=float).T)
    return e


def solve_pose(
    kin: 'ArmKinematics',
    R_d: np.ndarray,
    p_d: np.ndarray,
    seed,
    iterations: int = 300,
    tolerance: float = 1e-9,
) -> np.ndarray:
    """
    Joint configuration reaching the pose (R_d, p_d): damped Newton from `seed`.

    For placing start configurations of simulated paths (off-line, not in the control
    loop). Works for redundant arms (m < n form). Raises ModelError when it does not reach
    `tolerance` on the 6-D pose error, e.g. for an unreachable pose or a poor seed.
    """
    q = np.array(seed, dtype=float)
    for _ in range(iterations):
        R, p, J = kin.forward_and_jacobian(q)
        e = pose_error(R_d, p_d, R, p)
        if math.sqrt(float(e @ e)) < 1e-3 * tolerance:
            break
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), e)
    R, p = kin.forward(q)
    residual = float(np.linalg.norm(pose_error(R_d, p_d, R, p)))
    if residual > tolerance:
        raise ModelError(
            f'solve_pose: pose error {residual:.3g} after {iterations} iterations '
            f'from seed {np.round(seed, 3).tolist()}; try another seed'
        )
    return q


def _parse_urdf(xml: str) -> tuple[pin.Model, ET.Element]:
    """Pinocchio model (fixed base) and XML tree of a URDF string; ModelError if malformed."""
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise ModelError(f'URDF is not well-formed XML: {exc}; fix the file') from None
    if root.tag != 'robot':
        raise ModelError(f'URDF root element is <{root.tag}>, expected <robot>; fix the file')
    _check_structure(root)
    try:
        model = pin.buildModelFromXML(xml)
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f'Pinocchio could not parse the URDF: {exc}') from None
    return model, root


_JOINT_TYPES = ('revolute', 'continuous', 'prismatic', 'fixed', 'floating', 'planar')


def _check_structure(root: ET.Element) -> None:
    """Name the first structural URDF error (urdfdom only prints its reason to stderr)."""
    links = [lk.get('name') for lk in root.findall('link')]
    if not links or None in links:
        raise ModelError('URDF: every <link> needs a name attribute, and there must be one')
    dup = sorted({nm for nm in links if links.count(nm) > 1})
    if dup:
        raise ModelError(f'URDF: link names {dup} are used twice; rename them')
    for j in root.findall('joint'):
        name, jtype = j.get('name'), j.get('type')
        if jtype not in _JOINT_TYPES:
            raise ModelError(
                f'URDF: joint {name!r} has unknown type {jtype!r}; use one of {_JOINT_TYPES}'
            )
        for tag in ('parent', 'child'):
            el = j.find(tag)
            if el is None or el.get('link') not in links:
                got = None if el is None else el.get('link')
                raise ModelError(
                    f'URDF: joint {name!r} has {tag} link {got!r}, which is not a <link> '
                    f'of the file; links: {", ".join(links)}'
                )
        if jtype in ('revolute', 'prismatic') and j.find('limit') is None:
            raise ModelError(f'URDF: {jtype} joint {name!r} needs a <limit> element')


def _link_names(model: pin.Model) -> list[str]:
    return [f.name for f in model.frames if f.type == pin.FrameType.BODY]


def _body_frame(model: pin.Model, name: str, role: str) -> int:
    if not model.existFrame(name, pin.FrameType.BODY):
        raise ModelError(
            f'{role} frame {name!r} is not a link of the URDF; available links: '
            f'{", ".join(_link_names(model))}'
        )
    return model.getFrameId(name, pin.FrameType.BODY)


def _default_tip(model: pin.Model) -> str:
    """Return the link with the most joints behind it (last in file order): the chain's end."""
    best, depth = None, -1
    for f in model.frames:
        if f.type == pin.FrameType.BODY:
            k = len(model.supports[f.parentJoint])
            if k >= depth:
                best, depth = f.name, k
    return best


#: words that mark a link or joint as part of a gripper rather than of the arm
_GRIPPER_WORDS = ('finger', 'gripper', 'knuckle')


def _check_default_tip(root: ET.Element, tip: str, chain: Sequence[str]) -> None:
    """
    Refuse a guessed tip that is a gripper part or whose chain holds gripper joints.

    The deepest link of an arm with a hand is often a finger (the Panda's chain to it adds
    panda_finger_joint2, a mimic joint): controlling that chain would drive a finger as an
    arm joint. So the tip must then be given; the message names the link carrying the
    gripper, the usual choice.
    """
    mimic = {j.get('name') for j in root.iter('joint') if j.find('mimic') is not None}
    suspects = [
        nm for nm in chain if nm in mimic or any(w in nm.lower() for w in _GRIPPER_WORDS)
    ]
    if not suspects and not any(w in tip.lower() for w in _GRIPPER_WORDS):
        return
    parents = {j.get('name'): j.find('parent') for j in root.iter('joint')}
    first = parents.get(suspects[0]) if suspects else None
    carrier = first.get('link') if first is not None else ''
    hint = f' (e.g. {carrier!r}, the link carrying the gripper)' if carrier else ''
    raise ModelError(
        f'tip_frame not given and the deepest link {tip!r} is a gripper part: its chain '
        f'{list(chain)} includes {suspects or [tip]}; set tip_frame to the arm flange or '
        f'tool link{hint}'
    )


def _xml_velocity_limit(root: ET.Element, name: str) -> float:
    """Velocity limit of joint ``name`` as written in the URDF [rad/s]; inf if absent or 0."""
    for j in root.iter('joint'):
        if j.get('name') == name:
            lim = j.find('limit')
            if lim is None or lim.get('velocity') is None:
                return math.inf
            try:
                v = float(lim.get('velocity'))
            except ValueError:
                raise ModelError(
                    f'URDF: joint {name!r} has velocity limit {lim.get("velocity")!r}, '
                    'not a number'
                ) from None
            return v if v > 0.0 and math.isfinite(v) else math.inf
    return math.inf


def _resolve_chain(
    full: pin.Model, base: str, tip: str, joint_names: Sequence[str] | None
) -> list[str]:
    """
    Names of the controlled joints, in public order: the joints that move tip relative to base.

    A joint supports a frame when it lies on the path from the root to that frame. The chain
    is supports(tip) minus supports(base); the base must be an ancestor of the tip, i.e. every
    joint that moves the base also moves the tip (those are then locked, fixing the base).
    """
    base_id = full.getFrameId(base, pin.FrameType.BODY)
    tip_id = full.getFrameId(tip, pin.FrameType.BODY)
    base_support = list(full.supports[full.frames[base_id].parentJoint])
    tip_support = list(full.supports[full.frames[tip_id].parentJoint])
    moving_base = [j for j in base_support if j != 0 and j not in tip_support]
    if moving_base:
        raise ModelError(
            f'base frame {base!r} is moved by joints '
            f'{[full.names[j] for j in moving_base]} that do not carry tip {tip!r}: '
            'choose a base_frame that is an ancestor of the tip_frame'
        )
    chain = [j for j in tip_support if j != 0 and j not in base_support]
    chain_names = [full.names[j] for j in chain]
    if not chain:
        raise ModelError(
            f'tip frame {tip!r} depends on no joint between base {base!r} and it: '
            'choose a tip_frame further along the chain'
        )

    if joint_names is None:
        public = list(chain_names)
    else:
        public = list(joint_names)
        outside = [nm for nm in public if nm not in chain_names]
        if outside or len(set(public)) != len(public) or not public:
            raise ModelError(
                f'joint_names {public} must be distinct joints of the chain '
                f'{base!r} -> {tip!r}, which has {chain_names}; not in chain: {outside}'
            )
    return public


class ArmKinematics:
    """
    Kinematics of the chain base_frame -> tip_frame of a URDF (see module docstring).

    Build it with ``from_urdf_string``, ``from_urdf_file``, ``from_builtin`` or ``load``.
    Properties: ``joint_names``, ``n``, ``lower``/``upper`` [rad] (-inf/+inf for continuous
    joints), ``velocity_limits`` [rad/s] (inf where the URDF gives none or 0), ``continuous``,
    ``base_frame``, ``tip_frame``, ``urdf``.
    """

    # ------------------------------------------------------------------ construction
    def __init__(
        self,
        xml: str,
        base_frame: str | None = None,
        tip_frame: str | None = None,
        joint_names: Sequence[str] | None = None,
    ) -> None:
        full, root = _parse_urdf(xml)
        links = _link_names(full)
        if len(links) < 2:
            raise ModelError(f'URDF has links {links}: need at least a base and a tip link')
        base = links[0] if base_frame is None else base_frame
        tip = _default_tip(full) if tip_frame is None else tip_frame
        _body_frame(full, base, 'base')
        _body_frame(full, tip, 'tip')
        public = _resolve_chain(full, base, tip, joint_names)
        if tip_frame is None:  # a guessed tip must not be a finger
            _check_default_tip(root, tip, _resolve_chain(full, base, tip, None))

        keep = {full.getJointId(nm) for nm in public}
        lock = [j for j in range(1, full.njoints) if j not in keep]
        model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
        for j in range(1, model.njoints):
            if model.nvs[j] != 1:
                raise ModelError(
                    f'joint {model.names[j]!r} has {model.nvs[j]} degrees of freedom; only '
                    '1-DoF joints (revolute, continuous, prismatic) can be controlled'
                )

        self._xml = xml
        self._model = model
        self._data = model.createData()
        self._oMf = self._data.oMf  # the frame-placement vector, looked up once
        self._base_name, self._tip_name = base, tip
        self._base_id = _body_frame(model, base, 'base')
        self._tip_id = _body_frame(model, tip, 'tip')
        self._names = tuple(public)
        n = len(public)

        # Public index i -> Pinocchio joint, its q index, v index, and whether it is (cos, sin).
        jids = [model.getJointId(nm) for nm in public]
        self._idx_q = np.array([model.idx_qs[j] for j in jids], dtype=np.intp)
        self._idx_v = np.array([model.idx_vs[j] for j in jids], dtype=np.intp)
        self._continuous = np.array([model.nqs[j] == 2 for j in jids], dtype=bool)
        # Stick-figure order: the kinematic order of the chain (not the public order).
        self._chain_joints = tuple(sorted(jids))

        lower = np.empty(n)
        upper = np.empty(n)
        vmax = np.empty(n)
        for i, (nm, j) in enumerate(zip(public, jids)):
            vmax[i] = _xml_velocity_limit(root, nm)
            if self._continuous[i]:
                lower[i], upper[i] = -math.inf, math.inf
            else:
                lower[i] = model.lowerPositionLimit[model.idx_qs[j]]
                upper[i] = model.upperPositionLimit[model.idx_qs[j]]
        for arr in (lower, upper, vmax, self._continuous):
            arr.setflags(write=False)
        self._lower, self._upper, self._vmax = lower, upper, vmax

        # Fast path: q maps 1:1 onto Pinocchio's q and v in order, no (cos, sin) pairs.
        ident = np.arange(n)
        self._plain = (
            model.nq == n
            and not self._continuous.any()
            and np.array_equal(self._idx_q, ident)
            and np.array_equal(self._idx_v, ident)
        )
        self._qbuf = pin.neutral(model).copy()
        self._cont_pub = np.flatnonzero(self._continuous)
        self._rev_pub = np.flatnonzero(~self._continuous)

        # The base frame is attached to the (fixed) universe once the rest is locked, so its
        # pose in Pinocchio's world is a constant; cache its inverse.
        pin.framesForwardKinematics(model, self._data, pin.neutral(model))
        oMb = self._data.oMf[self._base_id]
        self._R_bw = oMb.rotation.T.copy()
        self._p_wb = oMb.translation.copy()
        # Exactly the identity (the usual case: base = root link) skips the rotation.
        self._base_is_world = bool(
            np.array_equal(self._R_bw, np.eye(3)) and not np.any(self._p_wb)
        )

    @classmethod
    def from_urdf_string(
        cls,
        xml: str,
        base_frame: str | None = None,
        tip_frame: str | None = None,
        joint_names: Sequence[str] | None = None,
    ) -> 'ArmKinematics':
        """Chain base_frame -> tip_frame of URDF text ``xml`` (default: root -> deepest link)."""
        return cls(xml, base_frame, tip_frame, joint_names)

    @classmethod
    def from_urdf_file(
        cls,
        path: str | Path,
        base_frame: str | None = None,
        tip_frame: str | None = None,
        joint_names: Sequence[str] | None = None,
    ) -> 'ArmKinematics':
        """Chain of the URDF file at ``path``."""
        try:
            xml = Path(path).read_text(encoding='utf-8')
        except OSError as exc:
            raise ModelError(f'cannot read URDF file {str(path)!r}: {exc.strerror}') from None
        return cls(xml, base_frame, tip_frame, joint_names)

    @classmethod
    def from_builtin(
        cls,
        name: str,
        base_frame: str | None = 'base_link',
        tip_frame: str | None = 'tool',
        joint_names: Sequence[str] | None = None,
    ) -> 'ArmKinematics':
        """Built-in model ``name`` (see ``singular_filter.core.models.BUILTIN_MODELS``)."""
        return cls.from_urdf_file(builtin_urdf_path(name), base_frame, tip_frame, joint_names)

    @classmethod
    def load(
        cls,
        source: str | Path,
        base_frame: str | None = None,
        tip_frame: str | None = None,
        joint_names: Sequence[str] | None = None,
    ) -> 'ArmKinematics':
        """Resolve ``source`` as URDF XML (starts with "<"), a built-in name, or a file path."""
        text = str(source)
        if text.lstrip().startswith('<'):
            return cls.from_urdf_string(text, base_frame, tip_frame, joint_names)
        if text in BUILTIN_MODELS:
            return cls.from_builtin(
                text, base_frame or 'base_link', tip_frame or 'tool', joint_names
            )
        if Path(text).is_file():
            return cls.from_urdf_file(text, base_frame, tip_frame, joint_names)
        raise ModelError(
            f"robot model {text[:80]!r} is neither URDF XML (starting with '<'), nor a "
            f'built-in model {sorted(BUILTIN_MODELS)}, nor an existing file'
        )

    # ------------------------------------------------------------------ properties
    @property
    def joint_names(self) -> tuple[str, ...]:
        """Return the controlled joints, in the order of q."""
        return self._names

    @property
    def n(self) -> int:
        """Return the number of controlled joints."""
        return len(self._names)

    @property
    def lower(self) -> np.ndarray:
        """Lower position limits [rad or m]; -inf for continuous joints."""
        return self._lower

    @property
    def upper(self) -> np.ndarray:
        """Upper position limits [rad or m]; +inf for continuous joints."""
        return self._upper

    @property
    def velocity_limits(self) -> np.ndarray:
        """Speed limits [rad/s or m/s]; inf where the URDF gives none or 0."""
        return self._vmax

    @property
    def continuous(self) -> np.ndarray:
        """Return the mask of joints without position limits (URDF type continuous)."""
        return self._continuous

    @property
    def chain_order(self) -> np.ndarray:
        """Public joint indices in kinematic order, base first (Pinocchio's velocity order)."""
        return np.argsort(self._idx_v, kind='stable')

    @property
    def base_frame(self) -> str:
        return self._base_name

    @property
    def tip_frame(self) -> str:
        return self._tip_name

    @property
    def urdf(self) -> str:
        """Return the URDF text this chain was built from."""
        return self._xml

    def __repr__(self) -> str:
        return (
            f'ArmKinematics({self._base_name!r} -> {self._tip_name!r}, joints={list(self._names)})'
        )

    # ------------------------------------------------------------------ evaluation
    def _pin_q(self, q) -> np.ndarray:
        """Check the public q and convert it to Pinocchio's configuration vector."""
        q = np.asarray(q, dtype=float)
        if q.shape != (len(self._names),):
            raise ShapeError(
                f'q has shape {q.shape}, expected ({len(self._names)},): one angle per joint '
                f'of {list(self._names)}'
            )
        # A sum is NaN or inf iff some entry is (barring overflow past 1e308, which no joint
        # angle reaches); summing a list is ~5x cheaper than np.isfinite(q).all() at n = 6.
        if not math.isfinite(sum(q.tolist())) and not np.isfinite(q).all():
            raise InputError(f'q contains non-finite values {q.tolist()}: send finite angles')
        if self._plain:
            return q
        qp = self._qbuf
        qp[self._idx_q[self._rev_pub]] = q[self._rev_pub]
        if self._cont_pub.size:
            angles = q[self._cont_pub]
            iq = self._idx_q[self._cont_pub]
            qp[iq] = np.cos(angles)
            qp[iq + 1] = np.sin(angles)
        return qp

    def _pose_from_data(self) -> tuple[np.ndarray, np.ndarray]:
        oMt = self._oMf[self._tip_id]
        if self._base_is_world:
            # Pinocchio hands out views of its Data buffers: copy, or the next call would
            # overwrite the pose the caller holds.
            return oMt.rotation.copy(), oMt.translation.copy()
        return self._R_bw @ oMt.rotation, self._R_bw @ (oMt.translation - self._p_wb)

    def _express(self, J_pin: np.ndarray, expressed_in: str) -> np.ndarray:
        """Reorder columns into public order and, for "base", rotate world axes into base axes."""
        J = J_pin if self._plain else J_pin[:, self._idx_v]
        if expressed_in == 'base' and not self._base_is_world:
            J = np.vstack((self._R_bw @ J[:3], self._R_bw @ J[3:]))
        return J

    def _reference(self, expressed_in: str):
        if expressed_in == 'base':
            return pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        if expressed_in == 'tip':
            return pin.ReferenceFrame.LOCAL
        raise ConfigError(f'expressed_in={expressed_in!r}: choose one of {_EXPRESSIONS}')

    def forward(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Tip pose in the base frame: R (3, 3) and p (3,) [m]."""
        qp = self._pin_q(q)
        pin.forwardKinematics(self._model, self._data, qp)
        pin.updateFramePlacement(self._model, self._data, self._tip_id)
        return self._pose_from_data()

    def jacobian(self, q, expressed_in: str = 'base') -> np.ndarray:
        """
        Twist Jacobian (6, n), rows [vx vy vz wx wy wz], of the tip origin.

        The single forward pass of :meth:`forward_and_jacobian` without copying the tip pose
        out of Pinocchio's buffers (the controller's cycle for a base-frame twist needs none).
        """
        ref = self._reference(expressed_in)
        qp = self._pin_q(q)
        J = pin.computeFrameJacobian(self._model, self._data, qp, self._tip_id, ref)
        return self._express(J, expressed_in)

    def forward_and_jacobian(
        self, q, expressed_in: str = 'base'
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        (R, p, J) from a single forward pass: the tip pose and its Jacobian.

        One ``computeFrameJacobian`` call (it runs the forward pass and updates the tip
        placement), then at most one column reorder and one rotation into base axes.
        """
        J = self.jacobian(q, expressed_in)  # its forward pass leaves the tip pose in the data
        R, p = self._pose_from_data()
        return R, p, J

    def frame_positions(self, q) -> np.ndarray:
        """Origins (n+1, 3) [m, base axes] of the chain's joint frames in chain order, then tip."""
        qp = self._pin_q(q)
        pin.forwardKinematics(self._model, self._data, qp)
        pin.updateFramePlacement(self._model, self._data, self._tip_id)
        pts = np.array(
            [self._data.oMi[j].translation for j in self._chain_joints]
            + [self._data.oMf[self._tip_id].translation]
        )
        if self._base_is_world:
            return pts
        return (pts - self._p_wb) @ self._R_bw.T
