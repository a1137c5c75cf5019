"""
The package through the real ros2 command line, after a colcon build, as a ROS user meets it.

The nodes run as ``ros2 run singular_filter ...`` from a colcon workspace (the session
fixture ``colcon_overlay``); parameters go through ``ros2 param``, bad input through
``ros2 topic pub``, keys through teleop_twist_keyboard in a tmux pane. An in-process rclpy
participant records what the filter publishes. Skipped where ``ros2`` is not on PATH.
"""

import math
import subprocess
import time

from geometry_msgs.msg import Twist
import pytest
import ros2_cli
from ros2_cli import Background, call_service, REPO, run_all, wait_until
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.status import field_names, Status
from std_msgs.msg import Float64MultiArray
import yaml

pytestmark = [ros2_cli.requires('ros2', ros2_cli.MISSING_ROS2), pytest.mark.slow]

PKG = 'singular_filter'
FILTER = '/singular_filter'
#: a double parameter with a range, used for the accepted and refused ``ros2 param set``
GAIN = 'max_joint_speed_ratio'
#: the configuration the filter runs with here, as installed by colcon
CONFIG = 'puma560_paper.yaml'  # it sets the bound, so a refused set can be checked against it
#: discovery of a new participant takes 3-5 s on a loaded 2-core machine
DISCOVERY = 30.0
#: half a second of the filter's cycles at its default 250 Hz, each heard on filter_state
#: and on commands
HALF_A_SECOND = 125


def _cycles_after(observer, t):
    """Return the cycles heard after ``t``: the fewer of filter_state and commands messages."""
    states = sum(when > t for when, _ in list(observer.states))
    commands = sum(when > t for when, _ in list(observer.commands))
    return min(states, commands)


def _on_domain(env, domain_id):
    return {**env, 'ROS_DOMAIN_ID': str(domain_id)}


@pytest.fixture(scope='module')
def share(env):
    """Return the package's share folder as ``ros2 pkg prefix`` finds it."""
    return ros2_cli.package_share(env)


@pytest.fixture(scope='module')
def observer(domain):
    """Return an rclpy participant on the module's domain, recording the filter's outputs."""
    obs = ros2_cli.Observer(domain)
    obs.commands = obs.record(Float64MultiArray, '/commands')
    obs.states = obs.record(Float64MultiArray, f'{FILTER}/filter_state')
    obs.twist = obs.publish_periodically(Twist, '/cmd_vel', 0.05)
    yield obs
    obs.close()


@pytest.fixture(scope='module')
def arm(env, share, logs, observer):
    """
    Start the simulator and the filter (PUMA 560 configuration) with ``ros2 run``.

    Yields once both are in ``ros2 node list`` and the filter's loop runs on joint states.
    """
    sim = Background(['ros2', 'run', PKG, 'simulator_node'], env, logs / 'simulator.log')
    filt = Background(
        [
            'ros2',
            'run',
            PKG,
            'filter_node',
            '--ros-args',
            '--params-file',
            str(share / 'config' / CONFIG),
        ],
        env,
        logs / 'filter.log',
    )
    try:
        ros2_cli.wait_for_nodes(env, {FILTER, '/joint_simulator'}, DISCOVERY)
        running = wait_until(
            lambda: any(_status(m) != Status.WAITING_FOR_JOINT_STATE for _, m in observer.states),
            DISCOVERY,
        )
        assert running, f'no filter cycle on joint states:\n{filt.output()}\n{sim.output()}'
        yield filt, sim
    finally:
        for proc in (filt, sim):
            proc.interrupt(15.0)
            proc.kill()


def _field(msg, name):
    """Return field ``name`` of a ~/filter_state message, found by its layout label."""
    return msg.data[field_names(msg.layout.dim[0].label).index(name)]


def _status(msg):
    return Status(int(_field(msg, 'status_code')))


def _config():
    """Return the filter's parameters in the installed configuration file."""
    with open(REPO / 'config' / CONFIG) as stream:
        return yaml.safe_load(stream)['/**/singular_filter']['ros__parameters']


def _param(verb, *args):
    """Return a ros2 param command line that waits for the filter to be discovered."""
    return ['ros2', 'param', verb, '--no-daemon', '--timeout', '15', FILTER, *args]


def _puma_joints():
    return list(
        ArmKinematics.load('puma560', base_frame='base_link', tip_frame='tool').joint_names
    )


# ---------------------------------------------------------------------------- ros2 run


def test_ros2_run_starts_the_colcon_installed_nodes(arm, env, share, observer, colcon_overlay):
    """
    After colcon build, ros2 run finds both executables of the workspace's package.

    The filter drives the simulated arm: it publishes one command entry per PUMA joint.
    """
    install = colcon_overlay['AMENT_PREFIX_PATH'].split(':')[0]
    assert str(share).startswith(install), (share, install)
    assert (share / 'launch' / 'sim.launch.py').is_file()
    assert observer.commands and len(observer.commands[-1][1].data) == len(_puma_joints())


# ---------------------------------------------------------------------------- ros2 param


REFUSALS = {
    # the descriptor's FloatingPointRange, checked by rclpy
    'out_of_range': (GAIN, '-1.0', f'{GAIN} out of range'),
    # the node's own cross-parameter check (eq. 10)
    'inconsistent': ('lambda_max', '0.01', 'lambda_max=0.01 is below'),
    'unknown_choice': ('formulation', 'nonsense', "formulation='nonsense' is not one of"),
    'read_only': ('robot_model', 'planar_2link', 'read-only parameter: robot_model'),
}


@pytest.fixture(scope='module')
def refusals(arm, env):
    """Return, per case, the ros2 param set result and the ros2 param get after it."""
    sets = run_all([_param('set', n, v) for n, v, _ in REFUSALS.values()], env,
                   runner=call_service)
    after = run_all([_param('get', name) for name, _, _ in REFUSALS.values()], env,
                    runner=call_service)
    return dict(zip(REFUSALS, zip(sets, after)))


@pytest.mark.parametrize('case', list(REFUSALS))
def test_param_set_refused_says_why_and_keeps_the_value(refusals, case):
    """
    A refused ros2 param set prints the node's reason; the parameter keeps its value.

    ros2 param set exits 0 even then (an upstream trait), so the output is what tells.
    """
    name, _, reason = REFUSALS[case]
    result, after = refusals[case]
    assert result.returncode == 0, result
    failed = [line for line in result.output.splitlines() if 'Setting parameter failed' in line]
    assert len(failed) == 1 and reason in failed[0], result
    # still the configuration's value (these run before any accepted change)
    assert after.output.split('value is: ')[-1].strip() == str(_config()[name]), after


def test_param_set_accepted_takes_effect(arm, env):
    """An accepted ros2 param set prints success and ros2 param get returns the new value."""
    result = call_service(_param('set', GAIN, '8.0'), env)
    assert result.returncode == 0 and 'Set parameter successful' in result.output, result
    got = call_service(_param('get', GAIN), env)
    assert 'Double value is: 8.0' in got.output, got


# ---------------------------------------------------------------------------- ros2 param dump


@pytest.fixture(scope='module')
def dumped(arm, env):
    """Return the text and the parameters of ``ros2 param dump`` of the running filter."""
    result = call_service(_param('dump'), env)
    assert result.returncode == 0, result
    return result.output, ros2_cli.parse_dump(result.output, FILTER)


def test_param_dump_holds_every_parameter_with_its_value(arm, observer, dumped):
    """
    ros2 param dump holds every parameter the node lists, none empty or null.

    joint_names, not given at start-up, is dumped as the joints the filter controls.
    """
    text, values = dumped
    listed = observer.parameter_names(FILTER)
    assert listed, 'the filter lists no parameters'
    missing = sorted(set(listed) - set(values))
    assert not missing, f'absent from the dump: {missing}\n{text}'
    nulls = sorted(k for k, v in values.items() if v is None)
    assert not nulls, f'dumped as null: {nulls}\n{text}'
    assert values['joint_names'] == _puma_joints(), text


#: node -> (executable, its name, start-up arguments with a non-default value, that value)
_DUMPED_NODES = {
    'filter': (
        'filter_node', FILTER, ['--params-file', f'SHARE/config/{CONFIG}', '-p', f'{GAIN}:=7.5'],
        (GAIN, 7.5),
    ),
    'simulator': (
        'simulator_node',
        '/joint_simulator',
        ['-p', 'robot_model:=puma560', '-p', 'rate_hz:=125.0'],
        ('rate_hz', 125.0),
    ),
}


@pytest.mark.parametrize('node', list(_DUMPED_NODES))
def test_dump_loads_back_with_params_file_and_gives_the_same_values(
    env, share, logs, domain, node
):
    """
    A ``ros2 param dump`` loads back with --params-file and gives the same values.

    The dumped node got joint_names and a non-default value at start-up; a second node
    started from its dump (on another domain, under the same name) dumps the same. (Loading
    a dump into a running filter: test_messages_true.py.)
    """
    executable, name, args, (changed, value) = _DUMPED_NODES[node]
    args = [a.replace('SHARE', str(share)) for a in args]
    first_env, second_env = _on_domain(env, domain + 1), _on_domain(env, domain + 2)
    joints = _puma_joints()
    first = Background(
        ['ros2', 'run', PKG, executable, '--ros-args', *args,
         '-p', f'joint_names:=[{", ".join(joints)}]'],  # fmt: skip
        first_env,
        logs / f'dumped_{node}.log',
    )
    dump_args = ['ros2', 'param', 'dump', '--no-daemon', '--timeout', '15', name]
    second = None
    try:
        dump = call_service(dump_args, first_env)  # waits for the node to be discovered
        assert dump.returncode == 0, f'{dump}\n{first.output()}'
        values = ros2_cli.parse_dump(dump.output, name)
        assert values.get('joint_names') == joints and values.get(changed) == value, dump.output
        nulls = sorted(k for k, v in values.items() if v is None)
        assert not nulls, f'dumped as null: {nulls}\n{dump.output}'
        path = logs / f'dump_{node}.yaml'
        path.write_text(dump.output)
        second = Background(
            ['ros2', 'run', PKG, executable, '--ros-args', '--params-file', str(path)],
            second_env,
            logs / f'reloaded_{node}.log',
        )
        again = call_service(dump_args, second_env)
        assert again.returncode == 0, f'the dumped file does not load:\n{second.output()}'
        assert ros2_cli.parse_dump(again.output, name) == values, again
    finally:
        for proc in (first, second):
            if proc is not None:
                proc.interrupt(15.0)
                proc.kill()


# ---------------------------------------------------------------------------- ros2 topic pub


def test_topic_pub_of_a_nan_twist_gives_zeros_and_input_rejected(arm, env, logs, observer):
    """
    A NaN twist from ros2 topic pub stops a moving arm: status INPUT_REJECTED, then zeros.

    Every cycle from the first rejection on, while the bad twist keeps coming, brakes: no
    joint speeds up, and once at exact zeros the command stays there.
    """
    observer.twist.msg = Twist()
    observer.twist.msg.linear.x = 0.05
    start = len(observer.commands)
    moving = wait_until(lambda: any(any(m.data) for _, m in observer.commands[start:]), 20.0)
    observer.twist.msg = None
    assert moving, 'a valid twist did not move the arm'
    pub = Background(
        ['ros2', 'topic', 'pub', '-r', '20', '/cmd_vel', 'geometry_msgs/msg/Twist',
         '{linear: {x: .nan, y: 0.0, z: 0.0}, angular: {x: 0.0, y: 0.0, z: 0.0}}'],
        env,
        logs / 'nan_pub.log',
    )  # fmt: skip
    try:
        start = len(observer.states)
        rejected = wait_until(
            lambda: any(_status(m) == Status.INPUT_REJECTED for _, m in observer.states[start:]),
            DISCOVERY,
        )
        assert rejected, f'no INPUT_REJECTED on filter_state:\n{pub.output()}'
        first = next(t for t, m in observer.states[start:] if _status(m) == Status.INPUT_REJECTED)
        assert wait_until(lambda: _cycles_after(observer, first) >= HALF_A_SECOND, 10.0)
        later_states = [m for t, m in observer.states if t > first]
        later_commands = [m for t, m in observer.commands if t > first]
    finally:
        pub.interrupt(10.0)
        pub.kill()
    assert later_states and all(_status(m) == Status.INPUT_REJECTED for m in later_states)
    assert all(_field(m, 'status_code') == 13 for m in later_states)  # the documented code
    # the stop is a ramp within the acceleration limits, then exact zeros that stay
    assert later_commands and all(math.isfinite(x) for m in later_commands for x in m.data)
    speeds = [[abs(x) for x in m.data] for m in later_commands]
    assert all(b <= a + 1e-12 for s0, s1 in zip(speeds, speeds[1:]) for a, b in zip(s0, s1))
    rest = next(i for i, m in enumerate(later_commands) if not any(m.data))
    assert all(not any(m.data) for m in later_commands[rest:])


# ---------------------------------------------------------------------------- use_sim_time


def test_param_set_use_sim_time_with_no_clock_stops_the_arm_and_says_why(arm, env, observer):
    """
    ros2 param set use_sim_time true while a twist flows, and no /clock: zeros, not silence.

    The loop runs on steady time, so it goes on publishing: zero commands, INPUT_REJECTED,
    the log names /clock. Set back to false, the same twist moves the arm again.
    """
    filt, _ = arm
    observer.twist.msg = Twist()
    observer.twist.msg.linear.x = 0.05
    start = len(observer.commands)
    assert wait_until(lambda: any(any(m.data) for _, m in observer.commands[start:]), 20.0)
    try:
        result = call_service(_param('set', 'use_sim_time', 'true'), env)
        assert 'Set parameter successful' in result.output, result
        switched = time.monotonic()
        assert wait_until(
            lambda: any(
                t > switched and _status(m) == Status.INPUT_REJECTED for t, m in observer.states
            ),
            10.0,
        ), f'no INPUT_REJECTED after use_sim_time true:\n{filt.output()}'
        first = next(
            t for t, m in observer.states if t > switched and _status(m) == Status.INPUT_REJECTED
        )
        assert wait_until(lambda: _cycles_after(observer, first) >= HALF_A_SECOND, 10.0)
        later = [m for t, m in observer.commands if t > first]
        assert later and all(not any(m.data) for m in later)
        assert wait_until(lambda: 'no /clock has arrived' in filt.output(), 5.0), filt.output()
    finally:
        back = call_service(_param('set', 'use_sim_time', 'false'), env)
    assert 'Set parameter successful' in back.output, back
    start = len(observer.commands)
    moving = wait_until(lambda: any(any(m.data) for _, m in observer.commands[start:]), 10.0)
    observer.twist.msg = None
    assert moving, f'no motion after use_sim_time false:\n{filt.output()}'


# ---------------------------------------------------------------------------- teleop keyboard


@ros2_cli.requires('tmux', 'tmux not installed: the keyboard teleop needs a terminal')
def test_teleop_twist_keyboard_i_moves_and_k_stops(arm, env, logs, observer):
    """
    teleop_twist_keyboard in a tmux pane: key i moves the arm, key k stops it.

    k sends a zero twist: the command ramps down to exact zeros, with the status of a zero
    command (the ramp may outlast command_timeout: teleop_twist_keyboard's 0.5 m/s is fast),
    never that of a rejected input or a lost joint state.
    """
    socket = str(logs / 'tmux.sock')
    tmux = ['tmux', '-S', socket]
    teleop = 'exec ros2 run teleop_twist_keyboard teleop_twist_keyboard'
    subprocess.run(
        [*tmux, 'new-session', '-d', '-s', 'teleop', '-x', '120', '-y', '40', teleop],
        env=env,
        check=True,
    )
    try:

        def pane():
            out = subprocess.run([*tmux, 'capture-pane', '-p', '-t', 'teleop'], env=env,
                                 capture_output=True, text=True)  # fmt: skip
            return out.stdout

        def press(key):
            subprocess.run([*tmux, 'send-keys', '-t', 'teleop', key], env=env, check=True)

        assert wait_until(lambda: 'currently:' in pane(), DISCOVERY), pane()
        start = len(observer.commands)

        def moved():
            press('i')
            time.sleep(0.1)  # the pace of the presses: a held key, not a synchronisation
            return any(any(m.data) for _, m in observer.commands[start:])

        assert wait_until(moved, DISCOVERY), f'key i did not move the arm:\n{pane()}'
        for _ in range(3):  # keep the twist fresh up to the stop: the key held
            press('i')
            time.sleep(0.1)
        stop = len(observer.states)
        press('k')

        def stopped():  # the ramp of k (or of the timeout after it) ends in exact zeros
            return any(
                _field(m, 'qdot_norm') == 0.0 and _status(m) in _STOPPED_BY_THE_OPERATOR
                for _, m in observer.states[stop:]
            )

        def last():
            return [(_status(m), _field(m, 'qdot_norm')) for _, m in observer.states[stop:]][-8:]

        assert wait_until(stopped, 5.0), last()
        press('C-c')
    finally:
        subprocess.run([*tmux, 'kill-server'], env=env, capture_output=True)


#: a zero twist, fresh or timed out (the ramp from teleop_twist_keyboard's 0.5 m/s may
#: outlast command_timeout); not a rejected input or a lost joint state
_STOPPED_BY_THE_OPERATOR = (
    Status.NO_WARNING,
    Status.COMMAND_STALE,
    Status.VELOCITY_LIMITED,
    Status.JOINT_BOUND,
)
