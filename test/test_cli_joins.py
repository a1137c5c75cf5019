"""
Looking must not stop the arm: the real ros2 CLI joins and leaves beside the package's defaults.

``sim.launch.py`` without arguments (in the user's default discovery range and under
LOCALHOST) and the demo without ``--dds``, while 20 ``ros2 topic echo --once /joint_states``
start one every 1.5 s, with ``ros2 node list`` and ``ros2 param get`` among them, all on Fast
DDS's defaults: no JOINT_STATE_STALE cycle, and the CLI and a teleop on Fast DDS's defaults
still talk to the nodes. With Fast DDS's shared memory the same looks cost 36-49 stale cycles
per run (``python -m benchmarks.cli_joins``, README "DDS transport").

About 45 s per case (marked slow); skipped where ``ros2`` is not on PATH.
"""

import cli_looks
import pytest
import ros2_cli

pytestmark = [ros2_cli.requires('ros2', ros2_cli.MISSING_ROS2), pytest.mark.slow]

JOINS, EVERY = 20, 1.5


@pytest.mark.parametrize(
    'target, discovery_range',
    [('launch', 'SUBNET'), ('launch', 'LOCALHOST'), ('demo', 'SUBNET')],
    ids=['sim.launch.py, default range', 'sim.launch.py, LOCALHOST', 'demo, CLI default range'],
)
def test_the_cli_joining_and_leaving_never_stops_the_arm(
    target, discovery_range, colcon_overlay, tmp_path
):
    """20 CLI joins at 1.5 s: 0 stale cycles, the loop runs, the CLI and the teleop are heard."""
    domain = ros2_cli.private_domain_triple()
    env = cli_looks.user_env(colcon_overlay, domain, discovery_range, tmp_path)
    looked = cli_looks.session(target, None, env, domain, JOINS, EVERY, tmp_path)
    assert looked.stale == 0, (looked, _stale_lines(tmp_path))
    # the filter ran through the window (a stuck filter would publish no stale cycle)
    assert looked.cycles > 0 and looked.silent_seconds == 0, looked
    if target == 'launch':  # a teleop on Fast DDS's defaults drove the arm meanwhile
        assert looked.moving > 0.5 * looked.cycles, looked
    # the CLI on Fast DDS's defaults got answers (an echo may miss the type on a loaded
    # machine: ros2 topic echo gives up if discovery takes longer than its wait)
    assert looked.answered >= looked.joins // 2, looked


def _stale_lines(logs):
    """
    Return the nodes' stale warnings, with the cause the filter named, to tell them apart.

    A stall named with a graph change is the transport's; one without any, on a loaded
    machine, is the simulator not being scheduled (this test then fails all the same).
    """
    return [
        line
        for log in sorted(logs.rglob('*.log'))
        if not log.name.startswith('cli_')
        for line in log.read_text(errors='replace').splitlines()
        if 'stale' in line or 'DDS transport' in line
    ]
