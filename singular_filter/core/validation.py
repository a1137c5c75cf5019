"""
Checks on run-time inputs: twist commands, joint states, stamps and frames.

Pure functions on plain Python / numpy values, so that the ROS node only translates message
fields into arguments and an :class:`~singular_filter.core.errors.InputError` into a rejected
command. Every error message names the field, the offending value and what would be accepted.

Units: linear speeds in m/s, angular speeds in rad/s, times in seconds.
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import NamedTuple

import numpy as np
from singular_filter.core.errors import ConfigError, InputError, ShapeError

_AXES = ('x', 'y', 'z')


class JointStateSample(NamedTuple):
    """Joint positions (and speeds, if every required one was finite) in the required order."""

    q: np.ndarray
    qdot: np.ndarray | None


class StampCheck(NamedTuple):
    """
    Outcome of :func:`check_stamp`.

    ``stamped`` is False for a zero stamp; ``age`` is ``now - stamp`` in seconds (0 when
    unstamped; negative when the stamp lies slightly in the future, within tolerance).
    """

    stamped: bool
    age: float


def _positive(name: str, value: float) -> float:
    """Return ``value`` as float after checking it is > 0 (inf allowed), else ConfigError."""
    v = float(value)
    if not v > 0.0:
        raise ConfigError(f'{name} must be > 0, got {value!r}')
    return v


def float_vector(field: str, value, length: int | None = None) -> np.ndarray:
    """
    Convert ``value`` to a 1-D float array.

    Raises InputError (not numeric) or ShapeError (not 1-D, or not ``length`` long); used for
    message fields and for the limits' inputs.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f'{field} must be numeric, got {value!r}') from exc
    if arr.ndim != 1 or (length is not None and arr.shape[0] != length):
        want = '(n,)' if length is None else f'({length},)'
        raise ShapeError(f'{field} must have shape {want}, got shape {arr.shape}')
    return arr


#: what the absurd-magnitude thresholds of :func:`check_twist` are called by default: the fields
#: of :class:`~singular_filter.core.controller.ControllerConfig`
THRESHOLD_NAMES = ('max_linear_speed', 'max_angular_speed')


def check_twist(
    linear3,
    angular3,
    max_linear: float,
    max_angular: float,
    threshold_names: tuple[str, str] = THRESHOLD_NAMES,
) -> np.ndarray:
    """
    Return the twist ``[v; w]`` as a (6,) array after rejecting unusable commands.

    ``linear3`` (m/s) and ``angular3`` (rad/s) are 3-sequences. ``max_linear`` and
    ``max_angular`` are the *absurd-magnitude* thresholds on the Euclidean norms: anything
    above them is not a teleop command but a bug (a unit mix-up, an uninitialised field) and
    is rejected rather than scaled down, because scaling would move the arm in the direction
    of garbage. Ordinary speed limiting happens later, on joint speeds.

    Raises InputError naming the field (``linear.y``, ``angular`` ...) and its value for a
    non-finite entry or an absurd norm; ShapeError for a wrong length; ConfigError for a
    non-positive threshold. ``threshold_names`` (linear, angular) are what the messages tell
    the user to raise: the caller's names of the two thresholds (the ROS node passes its
    parameters' names), so that the advice names something that exists.
    """
    lin_name, ang_name = threshold_names
    lin_max = _positive(lin_name, max_linear)
    ang_max = _positive(ang_name, max_angular)
    parts = []
    for field, value, limit, unit, name in (
        ('linear', linear3, lin_max, 'm/s', lin_name),
        ('angular', angular3, ang_max, 'rad/s', ang_name),
    ):
        arr = float_vector(field, value, 3)
        for axis, entry in zip(_AXES, arr):
            if not np.isfinite(entry):
                raise InputError(
                    f'twist {field}.{axis} is {entry}: every component must be finite'
                )
        norm = math.hypot(*arr)  # overflow-safe, unlike sqrt(x.x)
        if norm > limit:
            raise InputError(
                f'twist {field} norm {norm:.6g} {unit} exceeds the absurd-magnitude threshold '
                f'{limit:.6g} {unit} (value {arr.tolist()}); check the units of the teleop source '
                f'or raise {name}'
            )
        parts.append(arr)
    return np.concatenate(parts)


def map_joint_state(
    names: Sequence[str], positions, velocities, required_names: Sequence[str]
) -> JointStateSample:
    """
    Pick the required joints out of a JointState-like message, by name.

    Joint state broadcasters list joints in any order and may add joints of other devices, so
    the mapping is by name and extra joints are ignored. ``velocities`` may be empty (many
    drivers publish positions only); it then maps to ``qdot=None``. ``qdot`` is also None when
    a required joint's velocity is not finite: ros2_control's joint_state_broadcaster fills
    missing interfaces with NaN, and the filter does not need measured speeds, so an unknown
    speed is reported as unknown instead of rejecting a usable position.

    Raises InputError for: array lengths that differ from ``len(names)`` (lengths printed);
    a duplicated name (ambiguous message); a missing required joint (named, with the names
    present); a non-finite position of a required joint. ConfigError when ``required_names``
    itself has duplicates.
    """
    required = list(required_names)
    if len(set(required)) != len(required):
        raise ConfigError(f'required joint names contain duplicates: {required}')
    names = [str(name) for name in names]
    pos = float_vector('joint_state.position', positions)
    vel = float_vector('joint_state.velocity', velocities)
    if pos.shape[0] != len(names):
        raise InputError(
            f'joint_state has {len(names)} names but {pos.shape[0]} positions; '
            'position must list one value per name'
        )
    if vel.shape[0] not in (0, len(names)):
        raise InputError(
            f'joint_state has {len(names)} names but {vel.shape[0]} velocities; '
            'velocity must be empty or list one value per name'
        )
    index = {}
    for i, name in enumerate(names):
        if name in index:
            raise InputError(
                f'joint_state lists joint {name!r} twice (entries {index[name]} and {i})'
            )
        index[name] = i
    missing = [name for name in required if name not in index]
    if missing:
        raise InputError(f'joint_state lacks required joint(s) {missing}; it has {names}')
    order = np.array([index[name] for name in required], dtype=int)
    q = pos[order]
    bad = [(required[k], q[k]) for k in range(len(required)) if not np.isfinite(q[k])]
    if bad:
        raise InputError(f'joint_state position is not finite for {bad}')
    qdot = None
    if vel.shape[0]:
        qdot = vel[order]
        if not np.isfinite(qdot).all():
            qdot = None
    return JointStateSample(q=q, qdot=qdot)


class JointStateMapper:
    """
    :func:`map_joint_state` for a stream: the name order of the last message is kept.

    A broadcaster sends the same names in the same order in every message, so the index of
    the required joints is built once; a message with other names (another publisher on the
    topic) or anything unusual takes the full :func:`map_joint_state`, which raises its
    errors. Results are identical to :func:`map_joint_state` on every message.
    """

    def __init__(self, required_names: Sequence[str]) -> None:
        self._required = list(required_names)
        self._names: list[str] | None = None
        self._order: np.ndarray | None = None

    def sample(self, names: Sequence[str], positions, velocities) -> JointStateSample:
        """Return the sample of one message (see :func:`map_joint_state`)."""
        if self._names is not None and names == self._names:
            sample = self._fast(positions, velocities)
            if sample is not None:
                return sample
        sample = map_joint_state(names, positions, velocities, self._required)
        names = [str(name) for name in names]
        index = {name: i for i, name in enumerate(names)}
        self._names = names
        self._order = np.array([index[name] for name in self._required], dtype=int)
        return sample

    def _fast(self, positions, velocities) -> JointStateSample | None:
        """Map with the kept order; None for anything the full check must judge."""
        n = len(self._names)
        try:
            pos = np.asarray(positions, dtype=float)
            vel = np.asarray(velocities, dtype=float)
        except (TypeError, ValueError):
            return None
        if pos.shape != (n,) or vel.shape not in ((0,), (n,)):
            return None
        q = pos[self._order]
        if not np.isfinite(q).all():
            return None
        qdot = None
        if vel.shape[0]:
            qdot = vel[self._order]
            if not np.isfinite(qdot).all():
                qdot = None
        return JointStateSample(q=q, qdot=qdot)


def check_stamp(
    stamp_seconds: float, now_seconds: float, max_age: float, max_future: float
) -> StampCheck:
    """
    Reject a command whose header stamp is too old or lies too far in the future.

    A stamp of exactly 0 means *unstamped*: tools such as ``ros2 topic pub`` and some joystick
    drivers leave the header empty. Such a message is accepted with ``stamped=False`` and the
    caller measures staleness from the arrival time instead, because rejecting it would make
    the filter unusable with those tools while accepting it costs nothing in safety (the
    arrival-time timeout still stops the arm).

    ``max_age`` (> 0) and ``max_future`` (>= 0) are in seconds. A stamp far in the future
    usually means the publisher and this node use different clocks (``use_sim_time``
    mismatch); the message says so. Rejecting it matters: a future stamp would otherwise keep
    a command "fresh" long after the operator let go.

    Raises InputError for a stale / future / non-finite stamp, ConfigError for bad tolerances.
    """
    age_max = _positive('max command age', max_age)
    future_max = float(max_future)
    if not future_max >= 0.0:
        raise ConfigError(f'max command future offset must be >= 0 s, got {max_future!r}')
    stamp = float(stamp_seconds)
    now = float(now_seconds)
    if not (np.isfinite(stamp) and np.isfinite(now)):
        raise InputError(f'stamp {stamp} or clock {now} is not finite')
    if stamp == 0.0:
        return StampCheck(stamped=False, age=0.0)
    age = now - stamp
    if age > age_max:
        raise InputError(
            f'command stamp {stamp:.9f} s is {age:.3f} s old (limit {age_max:.3f} s); '
            "the publisher is late or its clock is behind this node's"
        )
    if -age > future_max:
        raise InputError(
            f'command stamp {stamp:.9f} s is {-age:.3f} s in the future '
            f'(limit {future_max:.3f} s); '
            'publisher and filter probably use different clocks (check use_sim_time)'
        )
    return StampCheck(stamped=True, age=age)


def resolve_frame(frame_id: str, base_frame: str, tip_frame: str) -> str:
    """
    Map a twist's ``header.frame_id`` to ``"base"`` or ``"tip"``.

    An empty frame_id means the base frame (the convention of unstamped ``cmd_vel``). One
    leading ``/`` is ignored, since ROS 1 habits still produce ``/base_link``. If base and tip
    have the same name, ``"base"`` wins. Any other frame raises InputError naming it and the
    accepted ones: transforming through tf is the node's business, not this function's.
    """
    frame = str(frame_id)
    if frame.startswith('/'):
        frame = frame[1:]
    if frame == '' or frame == base_frame:
        return 'base'
    if frame == tip_frame:
        return 'tip'
    raise InputError(
        f'twist frame_id {frame_id!r} is not supported; use {base_frame!r} (or empty) for the '
        f'base frame or {tip_frame!r} for the tool frame'
    )
