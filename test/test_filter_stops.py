"""
Every stop of the filter node is a ramp within the limits, then exact zeros (issue 17 item 4).

The node runs in-process with a fake robot and operator (test_filter_node.Rig); each stop
is triggered while the arm moves, and the published commands are judged as a driver judges
them: every message's change within the stream's step box (the acceleration as the driver
samples it), the ramp no longer than the time the limits allow plus one cycle, ending in
exact zeros, each joint slowing down along the path (no joint speeds up or reverses).
"""

import math

import numpy as np
import pytest
from rclpy.parameter_client import AsyncParameterClient
from singular_filter.core.status import Status
from std_srvs.srv import SetBool
from test_filter_node import _set, Rig

#: a fast enough motion that its ramp to rest takes many cycles
TWIST = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.6))


def start(ros, **overrides):
    rig = Rig(ros, overrides)
    rig.twist = TWIST
    assert rig.moving()
    # until the command is the filter's solution (the start ramp is over)
    assert ros.spin_until(
        lambda: rig.states and rig.states[-1].data[-1] == float(Status.NO_WARNING), 5.0
    )
    return rig


def judge_stop(rig, first: int, lost: int = 0):
    """
    Check the commands from index ``first`` (the last moving one) to the zeros.

    The motion goes on until the node sees the stop (a timeout, the next message): the ramp
    starts at the first command that differs from the motion. ``lost``: messages the
    transport may drop in a row (each change then lands in one driver sample with the next:
    the jitter margin's case).
    """
    commands = np.array(rig.commands[first:])
    rest = np.flatnonzero(~commands.any(axis=1))
    assert rest.size, 'the stop never reached exact zeros'
    commands = commands[: rest[0] + 1]
    same = np.all(commands == commands[0], axis=1)
    begin = int(np.argmin(same)) - 1  # the last command of the motion
    ramp = commands[begin:]
    B, _ = rig.node.stream.limits.step_bounds()
    steps = np.abs(np.diff(ramp, axis=0))
    assert (steps <= (1 + lost) * B * (1 + 1e-9)).all(), steps.max(axis=0) / B
    # along the path: every joint's speed shrinks towards 0 without changing sign
    assert (np.abs(ramp[1:]) <= np.abs(ramp[:-1]) + 1e-15).all()
    assert (ramp[1:] * ramp[:-1] >= 0.0).all()
    period = 1.0 / rig.node.values['rate_hz']
    allowed = math.ceil(float(np.max(np.abs(ramp[0]) / B))) + 1  # cycles the limits allow, +1
    assert len(ramp) - 1 <= allowed + lost, (len(ramp) - 1, allowed)
    assert len(ramp) > 3, 'the stop was a ramp, not a step'
    return len(ramp) * period


def last_moving(rig):
    return len(rig.commands) - 1


def wait_zeros(ros, rig, timeout=5.0):
    assert ros.spin_until(lambda: rig.commands and not np.any(rig.commands[-1]), timeout)


@pytest.mark.parametrize('twist, status', [
    (((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), None),  # teleop_twist_keyboard's k
    (None, Status.COMMAND_STALE),  # the operator's node is gone: the command timeout
    (((50.0, 0.0, 0.0), (0.0, 0.0, 0.0)), Status.INPUT_REJECTED),  # over the threshold
], ids=['key_k', 'command_timeout', 'rejected_input'])
def test_an_operator_stop_is_a_ramp(ros, twist, status):
    rig = start(ros)
    first = last_moving(rig)
    rig.twist = twist
    wait_zeros(ros, rig)
    judge_stop(rig, first)
    if status is not None:
        assert rig.states[-1].data[-1] == float(status)


def test_parameter_change_that_stops_the_arm_ramps(ros):
    rig = start(ros)
    first = last_moving(rig)
    results = _set_params(ros, rig, twist_scale_angular=0.0)
    assert all(r.successful for r in results)
    wait_zeros(ros, rig)
    judge_stop(rig, first)


def _set_params(ros, rig, **values):
    client = AsyncParameterClient(rig.peer, 'singular_filter')
    assert client.wait_for_services(5.0)
    return _set(ros, client, **values)


def test_pause_ramps_down_holds_and_resumes_on_a_new_command(ros):
    rig = start(ros)
    first = last_moving(rig)
    client = rig.peer.create_client(SetBool, '/singular_filter/pause')
    assert client.wait_for_service(5.0)
    response = ros.spin_future(client.call_async(SetBool.Request(data=True)))
    assert response.success
    wait_zeros(ros, rig)
    judge_stop(rig, first)
    held = len(rig.commands)
    ros.spin_for(0.3)  # the operator keeps sending: nothing moves while paused
    assert not np.any(rig.commands[held:])
    assert rig.states[-1].data[-1] == float(Status.PAUSED)
    response = ros.spin_future(client.call_async(SetBool.Request(data=False)))
    assert response.success
    assert rig.moving()  # a command after the resume moves the arm again


def test_shutdown_ramps_down_before_the_node_goes(ros):
    rig = start(ros)
    first = last_moving(rig)
    ros.remove(rig.node)
    wait_zeros(ros, rig)
    # published while the executor is blocked in destroy_node: the writer's history (depth
    # 10) may drop a message the test's reader did not take in time; the driver's jitter
    # margin (2 by default) covers one
    judge_stop(rig, first, lost=1)


@pytest.mark.parametrize('mode', ['ramp', 'immediate'])
def test_stale_joint_state_stop_is_the_chosen_one(ros, mode):
    rig = start(ros, stale_state_stop=mode)
    first = last_moving(rig)
    rig.js_on = False
    wait_zeros(ros, rig)
    if mode == 'ramp':
        judge_stop(rig, first)
    else:
        commands = np.array(rig.commands[first:])
        rest = np.flatnonzero(~commands.any(axis=1))[0]
        # zeros at once: the last command before them is the motion itself (the joint state
        # stopped, so until the timeout the filter repeats its solution), not a ramp
        assert rest >= 1 and np.array_equal(commands[rest - 1], commands[0])
