"""
The demo scenario: home poses of the built-in arms and the scripted teleop motions.

ROS-free, so the scripts can be checked against the solver without any node running.

A script is a list of segments, each a constant twist held for a duration: what a person
would do with a joystick, pushing one way, letting go, pushing back. Twists are expressed in
the arm's base frame: ``linear`` [m/s] is the velocity of the tool-frame origin, ``angular``
[rad/s] the tool's angular velocity. The filter node turns them into joint speeds.

Each script starts from a pose of its own (``start_pose``, given to the simulator), not from
the model's home pose: the home pose is central, with room for teleop in every direction,
while a script starts where its motion shows the singularity it is about.

``wrist_singularity`` (the default, for ``puma560``): from (0, -45, 135, 0, 30, 0) deg, 30
deg from the wrist singularity, the tool is translated diagonally
down and towards the base at a fixed orientation. As the elbow folds, the forearm axis z3
swings towards the fixed approach axis of the tool, and theta_5 (the angle between them)
runs down to 0, the PUMA's wrist singularity, where joints 4 and 6 are aligned.

The command carries a small sideways drift (2 mm/s out of 71 mm/s): a hand on a joystick
never pushes exactly in the arm's vertical plane. With the drift, the exact inverse
(pseudoinverse) solution does not pass through theta_5 = 0: it flips the wrist instead,
theta_4 and theta_6 turning through about 180 deg in a fraction of a second, at joint
speeds far above the PUMA's limits (the blow-up that motivates the paper). The filtered
solution damps only the near-singular direction, lets the orientation lag a little in that
one direction, and carries theta_5 through zero at bounded joint speed. After a pause the
script pushes back the same way, crossing the singularity a second time.

``panda_loops`` and ``panda_loops_no_posture`` (the Panda of example-robot-data, 7 joints for
a 6-axis twist, ``pip install example-robot-data``): the tool goes round a 10 cm square in
the base x-y plane at 5 cm/s, at a fixed orientation, four times. The tip comes back each
time; without the posture objective (``posture:=off``) the elbow does not, and the joints
drift some 0.05 rad a loop (README, "The spare joints"); with it (the node's default) they
come back too. The demo prints the joint drift over the loops (:func:`joint_drift`).
"""

from __future__ import annotations

import math
from pathlib import Path
import sysconfig
from typing import NamedTuple

import numpy as np
from singular_filter.core.errors import ConfigError
from singular_filter.core.kinematics import ArmKinematics

_DEG = math.pi / 180.0


class TwistSegment(NamedTuple):
    """
    A constant twist held for ``duration`` [s].

    ``linear`` [m/s] and ``angular`` [rad/s] are in the base axes.
    """

    duration: float
    linear: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angular: tuple[float, float, float] = (0.0, 0.0, 0.0)


class TeleopScript(NamedTuple):
    """
    A named sequence of twist segments, meant for ``robot_model`` from ``start_pose``.

    ``singular_joint``: the joint whose crossing of 0 marks passing the singularity the
    script aims at ("" if none); the demo reports whether it changed sign. ``start_pose``
    [rad]: the simulator's initial positions (empty: the model's home pose). ``urdf``: for an
    arm that is not built in, its URDF below example-robot-data's robots folder (then
    ``robot_model`` is only its name), with ``base_frame`` and ``tip_frame``.
    ``filter_params``: (name, string value) pairs the demo gives the filter node
    (:func:`filter_arguments` quotes them for ``-p``). ``loops``: how
    many times a loop script goes round (the demo then reports the joint drift; 0: none).
    """

    name: str
    robot_model: str
    description: str
    segments: tuple[TwistSegment, ...]
    singular_joint: str = ''
    start_pose: tuple[float, ...] = ()
    urdf: str = ''
    base_frame: str = ''
    tip_frame: str = ''
    filter_params: tuple[tuple[str, str], ...] = ()
    loops: int = 0

    @property
    def duration(self) -> float:
        """Total length [s] of the script."""
        return sum(s.duration for s in self.segments)

    def twist_at(self, t: float) -> TwistSegment | None:
        """Return the segment in force ``t`` [s] after the start; None once the script is over."""
        if t < 0.0:
            return TwistSegment(0.0)
        elapsed = 0.0
        for seg in self.segments:
            elapsed += seg.duration
            if t < elapsed:
                return seg
        return None


_DOWN_IN = (-0.05, -0.002, -0.05)  # m/s: towards the base and down, with a sideways drift
_UP_OUT = tuple(-c for c in _DOWN_IN)

#: the Panda loops: sides of a 10 cm square at 5 cm/s, four times round
_LOOP_SPEED, _LOOP_SIDE, _LOOPS = 0.05, 0.10, 4
_SQUARE = tuple(
    TwistSegment(_LOOP_SIDE / _LOOP_SPEED, (_LOOP_SPEED * a, _LOOP_SPEED * b, 0.0))
    for a, b in ((1, 0), (0, 1), (-1, 0), (0, -1))
)


def _panda_loops(name: str, posture: str) -> TeleopScript:
    return TeleopScript(
        name=name,
        robot_model='panda',
        description=f'Panda tool round a 10 cm square {_LOOPS} times at a fixed orientation, '
        f'posture objective {posture}',
        segments=(TwistSegment(0.5),) + _SQUARE * _LOOPS + (TwistSegment(0.5),),
        start_pose=(0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4),
        urdf='panda_description/urdf/panda.urdf',
        base_frame='panda_link0',
        tip_frame='panda_link8',  # MoveIt Servo's ee_frame_name for the Panda
        filter_params=(('posture', posture),),
        loops=_LOOPS,
    )


SCRIPTS: dict[str, TeleopScript] = {
    s.name: s
    for s in (
        TeleopScript(
            name='wrist_singularity',
            robot_model='puma560',
            description='PUMA tool translated at fixed orientation through theta_5 = 0, '
            'pause, and back through it again',
            # 6 s each way: at the acceleration limits the tip slows near theta_5 = 0 (the
            # speed governor), so 4 s of 7 cm/s no longer carry it through (docs/command_stream)
            segments=(
                TwistSegment(0.5),
                TwistSegment(6.0, _DOWN_IN),
                TwistSegment(1.0),
                TwistSegment(6.0, _UP_OUT),
                TwistSegment(0.5),
            ),
            singular_joint='joint5',
            start_pose=tuple(a * _DEG for a in (0.0, -45.0, 135.0, 0.0, 30.0, 0.0)),
        ),
        TeleopScript(
            name='reach_out',
            robot_model='planar_2link',
            description='2-link tip pushed outward along x beyond full extension '
            '(elbow singularity theta_2 = 0), then pulled back',
            segments=(
                TwistSegment(0.5),
                TwistSegment(3.0, (0.5, 0.0, 0.0)),
                TwistSegment(0.5),
                TwistSegment(3.0, (-0.5, 0.0, 0.0)),
                TwistSegment(0.5),
            ),
            singular_joint='joint2',
            start_pose=tuple(a * _DEG for a in (30.0, 90.0)),
        ),
        _panda_loops('panda_loops', 'auto'),
        _panda_loops('panda_loops_no_posture', 'off'),
        TeleopScript(
            name='idle',
            robot_model='',
            description='zero twists only (for checking that nothing moves)',
            segments=(TwistSegment(2.0),),
        ),
    )
}

DEFAULT_SCRIPT = 'wrist_singularity'


def get_script(name: str) -> TeleopScript:
    """Return the script called ``name``; ConfigError lists the available ones."""
    try:
        return SCRIPTS[name]
    except KeyError:
        raise ConfigError(
            f'unknown teleop script {name!r}: choose one of {sorted(SCRIPTS)}'
        ) from None


def example_robot_data_root() -> Path:
    """Return example-robot-data's robots folder in this interpreter's site-packages."""
    return Path(sysconfig.get_paths()['purelib']) / 'cmeel.prefix' / 'share' / (
        'example-robot-data') / 'robots'


def model_params(script: TeleopScript) -> dict:
    """
    Return the robot parameters both demo nodes get for ``script``'s arm.

    A built-in model by name; an example-robot-data arm by its URDF path and frames
    (ConfigError naming the package when it is not installed).
    """
    if not script.urdf:
        return {'robot_model': script.robot_model}
    path = example_robot_data_root() / script.urdf
    if not path.is_file():
        raise ConfigError(
            f'script {script.name!r} needs the {script.robot_model} URDF of example-robot-data '
            f'({path} not found): pip install example-robot-data'
        )
    return {'robot_model': str(path), 'base_frame': script.base_frame,
            'tip_frame': script.tip_frame}


def script_kinematics(script: TeleopScript) -> ArmKinematics:
    """Return the kinematics of ``script``'s arm, as the demo's nodes load it."""
    params = model_params(script)
    if not script.urdf:
        return ArmKinematics.from_builtin(script.robot_model)
    return ArmKinematics.load(params['robot_model'], base_frame=params['base_frame'],
                              tip_frame=params['tip_frame'])


def filter_values(script: TeleopScript) -> dict:
    """Return the script's filter parameters, name -> value."""
    return dict(script.filter_params)


def filter_arguments(script: TeleopScript) -> dict:
    """
    Return the script's filter parameters as ``-p name:=value`` needs them.

    The value is read as YAML: quoted, so that a string stays one (``off`` unquoted is the
    boolean false, which the string parameter ``posture`` refuses).
    """
    return {k: "'" + v.replace("'", "''") + "'" for k, v in script.filter_params}


def joint_drift(
    script: TeleopScript, times, positions, start: float | None, time_scale: float = 1.0
) -> str | None:
    """
    Return the demo's line on a loop script's joint drift, or None for other scripts.

    ``times`` [s] and ``positions`` (samples, n) [rad]: the recorded joint states; ``start``
    [s]: when the script's first twist was recorded (None: at 0); ``time_scale``: the demo's
    speed-up (the script played that many times faster). ‖q_end − q_start‖ between the last
    sample before the first loop starts and the last one recorded.
    """
    if not script.loops or not len(positions):
        return None
    q = np.asarray(positions, dtype=float)
    t = np.asarray(times, dtype=float) - (start or 0.0)
    before = np.flatnonzero(t <= script.segments[0].duration / time_scale)
    start = q[before[-1]] if len(before) else q[0]
    drift = float(np.linalg.norm(q[-1] - start))
    largest = float(np.max(np.abs(q[-1] - start)))
    return (f'joint drift over the loops: {drift:.4f} rad (largest joint {largest:.4f} rad), '
            f'posture objective {filter_values(script).get("posture", "auto")}')
