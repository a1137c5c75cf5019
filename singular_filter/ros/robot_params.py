"""
The robot model parameters both nodes share, and loading the model they name.

Where the robot comes from, first match wins:

1. the ``robot_description`` parameter: the URDF *text*, as robot_state_publisher takes it;
2. the ``robot_model`` parameter: a built-in model name or a URDF file path;
3. the filter only: the ``robot_description`` topic (std_msgs/String, transient local),
   where robot_state_publisher publishes the URDF and the controller manager reads it
   (:mod:`.description_topic`); the filter waits for it and sends nothing meanwhile.

``robot_model`` defaults to empty in the filter, so it never runs on kinematics it guessed:
the built-in arm only when named. The simulator stands in for a robot and defaults to
``puma560``. Empty frames mean the URDF's root and deepest link (refused when that is a
gripper finger: give ``tip_frame``); ``joint_names`` not given means the chain's joints. All
of them are read-only: the model, frames and joint order need a restart.
"""

from __future__ import annotations

from typing import Any, Mapping

from singular_filter.core.errors import ModelError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.ros.param_schema import defaults, ParamSpec, STRING, STRING_ARRAY

ROBOT_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(
        'robot_description',
        STRING,
        '',
        'URDF XML of the robot (the same text as robot_state_publisher takes; a params '
        'file or a launch file, not -p on the command line, which rcl parses as YAML). '
        'Empty: robot_model, else the robot_description topic.',
        read_only=True,
    ),
    ParamSpec(
        'robot_model',
        STRING,
        '',
        'Built-in model name (puma560, planar_2link) or a URDF file path; used only when '
        'robot_description is empty. Default empty: the URDF on the robot_description topic '
        '(transient local, as robot_state_publisher publishes it), waited for; a node for a '
        'real arm never runs on a model it guessed.',
        read_only=True,
    ),
    ParamSpec(
        'base_frame',
        STRING,
        '',
        'Link the twist is expressed in when frame_id is empty or names it. Empty: the '
        'URDF root link (base_link for the built-in models).',
        read_only=True,
    ),
    ParamSpec(
        'tip_frame',
        STRING,
        '',
        'Link whose origin follows the twist. Empty: the deepest link (tool for the '
        'built-in models), refused when that is a gripper part or its chain holds a finger '
        'joint (give the flange or tool link then).',
        read_only=True,
    ),
    ParamSpec(
        'joint_names',
        STRING_ARRAY,
        [],
        'Joints to control, in the order of the commands output (must match the velocity '
        "controller's joints parameter). Not given: every joint of the chain "
        'base_frame->tip_frame in chain order, and the parameter then holds that list. '
        'Chain joints not listed are held at 0.',
        read_only=True,
        derived=True,
    ),
)


def robot_reasons(v: Mapping[str, Any]) -> list[str]:
    """Cross-field rules of the robot parameters; ``v`` has passed the per-field checks."""
    reasons = []
    if v['base_frame'] and v['base_frame'] == v['tip_frame']:
        reasons.append(
            f'tip_frame={v["tip_frame"]!r} equals base_frame: choose a tip link '
            'further along the chain'
        )
    names = list(v['joint_names'])
    dups = sorted({nm for nm in names if names.count(nm) > 1})
    if dups:
        reasons.append(f'joint_names={names} repeat {dups}: list each joint once')
    if any(not nm.strip() for nm in names):
        reasons.append(f'joint_names={names} contains an empty name')
    return reasons


def model_source(values: Mapping[str, Any]) -> str:
    """
    Return what ``ArmKinematics.load`` reads: the URDF text if given, else robot_model.

    Empty when neither is given (the filter then waits for the topic).
    """
    v = {**defaults(ROBOT_SPECS), **values}
    return v['robot_description'] if v['robot_description'].strip() else v['robot_model']


def load_kinematics(values: Mapping[str, Any]) -> ArmKinematics:
    """
    Load the arm model named by a parameter set (empty frames / joint_names: the URDF's).

    Raises ModelError (bad or missing URDF, unknown frame or joint) with a message that
    names the parameter to fix.
    """
    v = {**defaults(ROBOT_SPECS), **values}
    source = model_source(v)
    if not source.strip():
        raise ModelError(
            'robot_description and robot_model are both empty: give the URDF text in '
            'robot_description or a model name / URDF path in robot_model'
        )
    origin = 'robot_description' if v['robot_description'].strip() else 'robot_model'
    try:
        return ArmKinematics.load(
            source,
            base_frame=v['base_frame'] or None,
            tip_frame=v['tip_frame'] or None,
            joint_names=list(v['joint_names']) or None,
        )
    except ModelError as exc:
        raise ModelError(f'{origin} / base_frame / tip_frame / joint_names: {exc}') from None
