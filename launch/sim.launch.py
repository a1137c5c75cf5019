"""
Launch the singular_filter node driving the joint simulator: an arm to teleoperate, no hardware.

    ros2 launch singular_filter sim.launch.py                  # the built-in PUMA 560
    ros2 launch singular_filter sim.launch.py robot_model:=planar_2link
    ros2 launch singular_filter sim.launch.py robot_model:=/path/to/arm.urdf \
        params_file:=/path/to/arm.yaml

then, in another terminal, ``ros2 run teleop_twist_keyboard teleop_twist_keyboard``.
Both nodes run without Fast DDS's shared memory, which stalls their publishing whenever a
process joins the graph (README "DDS transport"): ``dds:=auto`` (the default) is UDP, on
this machine only under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``; your own RMW or Fast DDS
settings win (``singular_filter/ros/dds_profile.py``).
``ros2 launch singular_filter sim.launch.py --show-args`` lists the arguments.

The filter reads ``params_file`` (by default the shipped ``config/<robot_model>.yaml`` of a
built-in model) and then ``robot_model`` / ``robot_description`` from the command line, which
take precedence. The simulator gets the same robot, frames and joint order as the filter:
``base_frame``, ``tip_frame`` and ``joint_names`` are read from the filter's section of the
params file, so that ``commands`` and ``joint_states`` mean the same joints to both nodes.
The simulator also reads ``params_file`` itself, so its own section applies, e.g.

    joint_simulator:
      ros__parameters:
        initial_positions: [0.0, -1.2, 1.5, -1.8, -1.5, 0.4]

(rcl's rules: sections named ``joint_simulator``, ``/**/joint_simulator`` or ``/**``; the
robot, frames and joints above still come from the filter's section). Without
``initial_positions`` the simulator starts at the built-in model's home pose, or for a URDF
at a non-singular pose searched from the middle of the joint ranges (simulator_node.py).
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare
from singular_filter.ros import dds_profile
import yaml

PACKAGE = 'singular_filter'
FILTER_NODE = 'singular_filter'
DEFAULT_MODEL = 'puma560'
#: filter parameters the simulator must share, so both nodes mean the same joints
SHARED = ('robot_model', 'robot_description', 'base_frame', 'tip_frame', 'joint_names')


def filter_section(params_file):
    """
    Return the parameters a params file gives the filter node (empty dict for no file).

    Sections keyed by the node's name, with or without a namespace or wildcard
    (``/**/singular_filter``, ``/singular_filter``, ``singular_filter``), and ``/**`` count.
    """
    if not params_file:
        return {}
    if not os.path.isfile(params_file):
        raise FileNotFoundError(f'params_file {params_file!r}: no such file')
    with open(params_file) as stream:
        data = yaml.safe_load(stream) or {}
    merged = {}
    for key, section in data.items():
        if str(key).rstrip('/').split('/')[-1] in (FILTER_NODE, '**'):
            merged.update((section or {}).get('ros__parameters', {}))
    return merged


def default_params_file(context, model):
    """Return the shipped config of a built-in model, or '' when there is none."""
    if os.sep in model or model.endswith('.urdf'):
        return ''  # a URDF file, not a built-in model
    path = os.path.join(FindPackageShare(PACKAGE).perform(context), 'config', f'{model}.yaml')
    return path if os.path.isfile(path) else ''


def launch_nodes(context):
    """Resolve the arguments and return the two nodes."""
    model = LaunchConfiguration('robot_model').perform(context)
    description = LaunchConfiguration('robot_description').perform(context)
    params_file = LaunchConfiguration('params_file').perform(context)
    log_level = LaunchConfiguration('log_level').perform(context)
    dds = LaunchConfiguration('dds').perform(context)  # launch checks it against the choices
    if not params_file and not description:
        params_file = default_params_file(context, model or DEFAULT_MODEL)
    from_file = filter_section(params_file)
    model = model or from_file.get('robot_model') or DEFAULT_MODEL
    description = description or from_file.get('robot_description', '')

    # strings wrapped in ParameterValue: launch would otherwise parse them as YAML
    robot = {
        'robot_model': ParameterValue(model, value_type=str),
        'robot_description': ParameterValue(description, value_type=str),
    }
    shared = {k: from_file[k] for k in SHARED[2:] if from_file.get(k) not in (None, '', [])}
    for frame in ('base_frame', 'tip_frame'):
        if frame in shared:
            shared[frame] = ParameterValue(str(shared[frame]), value_type=str)
    ros_args = ['--log-level', log_level]
    # the environment the nodes inherit: the user's settings in it win
    env, transport = dds_profile.changes(dds, dict(context.environment))
    return [
        LogInfo(msg=f'DDS transport: {transport}'),
        Node(
            package=PACKAGE,
            executable='filter_node',
            name=FILTER_NODE,
            output='screen',
            parameters=[*([params_file] if params_file else []), robot],
            ros_arguments=ros_args,
            additional_env=env,
        ),
        Node(
            package=PACKAGE,
            executable='simulator_node',
            name='joint_simulator',
            output='screen',
            # its own section of params_file, then the filter's robot and joints
            parameters=[*([params_file] if params_file else []), {**robot, **shared}],
            ros_arguments=ros_args,
            additional_env=env,
        ),
    ]


def generate_launch_description():
    """Return the launch description: the arguments, then the two nodes."""
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'robot_model',
                default_value='',
                description='Built-in model name (puma560, planar_2link) or URDF file path. '
                'Empty: the robot_model of params_file, else puma560.',
            ),
            DeclareLaunchArgument(
                'robot_description',
                default_value='',
                description='URDF XML of the robot; when given it is used instead of robot_model.',
            ),
            DeclareLaunchArgument(
                'params_file',
                default_value='',
                description='Parameter file of the filter node (see config/). Empty: '
                'config/<robot_model>.yaml of the package for a built-in model, else none.',
            ),
            DeclareLaunchArgument(
                'log_level',
                default_value='info',
                description='Log level of both nodes (debug, info, warn, error, fatal).',
            ),
            DeclareLaunchArgument(
                'dds',
                default_value=dds_profile.AUTO,
                choices=list(dds_profile.MODES),
                description=dds_profile.DESCRIPTION,
            ),
            OpaqueFunction(function=launch_nodes),
        ]
    )
