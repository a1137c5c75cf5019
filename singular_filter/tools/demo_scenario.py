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
"""

from __future__ import annotations

import math
from typing import NamedTuple

from singular_filter.core.errors import ConfigError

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
    [rad]: the simulator's initial positions (empty: the model's home pose).
    """

    name: str
    robot_model: str
    description: str
    segments: tuple[TwistSegment, ...]
    singular_joint: str = ''
    start_pose: tuple[float, ...] = ()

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
