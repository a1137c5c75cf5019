"""
Launch the singular_filter node alone, for a real arm driven through ros2_control.

    ros2 launch singular_filter filter.launch.py \
        params_file:=$(ros2 pkg prefix singular_filter)/share/singular_filter/config/ur5.yaml \
        controller:=forward_velocity_controller

    # positions for a JointGroupPositionController, or a JointTrajectory for a
    # joint_trajectory_controller (the UR driver's is scaled_joint_trajectory_controller)
    ros2 launch singular_filter filter.launch.py params_file:=.../ur5.yaml \
        command_interface:=trajectory controller:=scaled_joint_trajectory_controller

The robot: ``robot_description:=<URDF text>`` (passed on in a params file, so any XML is
safe), else ``robot_model:=<name or URDF path>``, else ``robot_model`` of ``params_file``,
else the URDF on the ``robot_description`` topic (transient local, as robot_state_publisher
publishes it), which the filter waits for.

The filter subscribes ``cmd_vel`` (teleop) and ``joint_states`` (the joint_state_broadcaster)
and publishes, by ``command_interface`` (it sets the node parameter of that name, over the
params file's), its joint speeds on ``/<controller>/commands`` (``velocity``, the default: a
JointGroupVelocityController), joint positions there (``position``: a
JointGroupPositionController), or a JointTrajectory on ``/<controller>/joint_trajectory``
(``trajectory``: a joint_trajectory_controller); the controller's ``joints`` are the
filter's ``joint_names``. ``controller`` empty: the interface's usual name
(forward_velocity_controller, forward_position_controller, joint_trajectory_controller). On
Ctrl-C it sends the command that leaves the arm at rest before it exits (a velocity
controller holds its last command forever).
``dds`` (default ``auto``) keeps the node off Fast DDS's shared memory, whose stalls README
"DDS transport" measures; a driver that is not started here needs the same setting there.
``ros2 launch singular_filter filter.launch.py --show-args`` lists the arguments.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from singular_filter.ros import dds_profile
from singular_filter.ros.output_params import CONTROLLERS, TOPICS

PACKAGE = 'singular_filter'


def command_remapping(interface: str, controller: str) -> tuple[str, str]:
    """Return the remapping of the interface's topic to the controller's (empty: its usual)."""
    topic = TOPICS[interface]
    return topic, f'/{controller.strip("/") or CONTROLLERS[interface]}/{topic}'


def launch_filter(context):
    """Resolve the arguments and return the filter node."""
    description = LaunchConfiguration('robot_description').perform(context)
    model = LaunchConfiguration('robot_model').perform(context)
    params_file = LaunchConfiguration('params_file').perform(context)
    interface = LaunchConfiguration('command_interface').perform(context)
    controller = LaunchConfiguration('controller').perform(context)
    parameters = [params_file] if params_file else []
    # only what is given: an empty argument leaves the params file's value in force;
    # strings wrapped in ParameterValue, which launch would otherwise parse as YAML
    overrides = {
        name: ParameterValue(value, value_type=str)
        for name, value in (
            ('robot_description', description),
            ('robot_model', model),
            ('command_interface', interface),
        )
        if value
    }
    parameters.append(overrides)
    # the environment the node inherits: the user's settings in it win
    dds = LaunchConfiguration('dds').perform(context)
    dds_env, transport = dds_profile.changes(dds, dict(context.environment))
    return [
        LogInfo(msg=f'DDS transport: {transport}'),
        Node(
            package=PACKAGE,
            executable='filter_node',
            name='singular_filter',
            output='screen',
            parameters=parameters,
            remappings=[command_remapping(interface, controller)],
            ros_arguments=['--log-level', LaunchConfiguration('log_level').perform(context)],
            additional_env=dds_env,
        )
    ]


def generate_launch_description():
    """Return the launch description: the arguments, then the filter node."""
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'robot_description',
                default_value='',
                description='URDF XML of the robot (as given to robot_state_publisher). '
                'Empty: robot_model is used.',
            ),
            DeclareLaunchArgument(
                'robot_model',
                default_value='',
                description='Built-in model name or URDF file path, used when '
                'robot_description is empty. Empty: the value in params_file, else the URDF '
                'on the robot_description topic (waited for).',
            ),
            DeclareLaunchArgument(
                'params_file',
                default_value='',
                description='Parameter file of the filter node, e.g. config/ur5.yaml of the '
                'package. Empty: the node defaults.',
            ),
            DeclareLaunchArgument(
                'command_interface',
                default_value='velocity',
                choices=list(CONTROLLERS),
                description='What the filter publishes (its command_interface parameter): '
                'velocity = joint speeds on /<controller>/commands, position = joint '
                'positions there, trajectory = a JointTrajectory on '
                '/<controller>/joint_trajectory.',
            ),
            DeclareLaunchArgument(
                'controller',
                default_value='',
                description='Name of the ros2_control controller the commands go to. Empty: '
                'forward_velocity_controller, forward_position_controller or '
                'joint_trajectory_controller, by command_interface.',
            ),
            DeclareLaunchArgument(
                'log_level',
                default_value='info',
                description='Log level of the node (debug, info, warn, error, fatal).',
            ),
            DeclareLaunchArgument(
                'dds',
                default_value=dds_profile.AUTO,
                choices=list(dds_profile.MODES),
                description=dds_profile.DESCRIPTION,
            ),
            OpaqueFunction(function=launch_filter),
        ]
    )
