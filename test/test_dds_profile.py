"""
The Fast DDS profile without shared memory (config/fastdds_udp_loopback.xml) and its use.

The profile must really take shared memory away (rmw_fastrtps adds it back under
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, which is why the range is switched), and processes
that use it must still find each other on this machine.
"""

import os
from pathlib import Path
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest
import ros2_cli
from singular_filter.ros import dds_profile

REPO = Path(__file__).resolve().parents[1]
NS = {'f': 'http://www.eprosima.com'}

# a participant that publishes its name, and reports the names it heard and its DDS threads
_PEER = """
import os, sys, time
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('peer_' + sys.argv[1])
heard = set()
node.create_subscription(String, 'dds_profile_test', lambda m: heard.add(m.data), 10)
pub = node.create_publisher(String, 'dds_profile_test', 10)
end = time.monotonic() + float(sys.argv[2])
while time.monotonic() < end and len(heard) < 2:
    pub.publish(String(data=sys.argv[1]))
    rclpy.spin_once(node, timeout_sec=0.1)
# Let the other one hear us too: hearing it says our subscription matched its publisher, not
# that its subscription matched ours (endpoints match one pair at a time), so stay 3 s, by
# the clock: spin_once returns at the other's every message, so 30 spins could last 30 ms.
linger = time.monotonic() + 3.0
while time.monotonic() < linger:
    pub.publish(String(data=sys.argv[1]))
    rclpy.spin_once(node, timeout_sec=0.1)
task = f'/proc/{os.getpid()}/task'
threads = sorted(open(f'{task}/{t}/comm').read().strip() for t in os.listdir(task))
print('heard', ','.join(sorted(heard)))
print('threads', ','.join(t for t in threads if t.startswith('dds')))
"""


def test_the_profile_is_udp_on_the_loopback_without_builtin_transports():
    """The XML turns the built-in transports off and gives one UDPv4 transport on 127.0.0.1."""
    path = dds_profile.profile_path()
    assert path == REPO / 'config' / dds_profile.PROFILE
    root = ET.parse(path).getroot()
    transports = root.findall('f:transport_descriptors/f:transport_descriptor', NS)
    assert [t.findtext('f:type', namespaces=NS) for t in transports] == ['UDPv4']
    assert [a.text for a in transports[0].iter('{%s}address' % NS['f'])] == ['127.0.0.1']
    participant = root.find('f:participant', NS)
    assert participant.get('is_default_profile') == 'true'
    assert participant.findtext('f:rtps/f:useBuiltinTransports', namespaces=NS) == 'false'
    used = participant.findall('f:rtps/f:userTransports/f:transport_id', NS)
    assert [u.text for u in used] == [transports[0].findtext('f:transport_id', namespaces=NS)]
    assert participant.find('f:rtps/f:builtin/f:metatrafficMulticastLocatorList', NS) is None


def test_environment_switches_the_range_and_names_the_profile():
    """Fast DDS without a profile of the user's: the range is SYSTEM_DEFAULT, the file set."""
    given = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    env, what = dds_profile.udp_loopback_environment(given)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(dds_profile.profile_path())
    assert 'UDP on the loopback' in what


@pytest.mark.parametrize(
    'given, expected',
    [
        ({}, {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}),
        ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}, {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}),
        (
            {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT'},
            {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'},
        ),
        ({'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'}, {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}),
        (
            {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'},
            {
                'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',
                'FASTRTPS_DEFAULT_PROFILES_FILE': '',
            },
        ),
        (
            {'ROS_LOCALHOST_ONLY': '1'},
            {
                'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',
                'ROS_LOCALHOST_ONLY': '0',
                'FASTRTPS_DEFAULT_PROFILES_FILE': '',
            },
        ),
        ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'}, {}),
    ],
    ids=[
        'unset',
        'SUBNET',
        'SYSTEM_DEFAULT',
        'Fast DDS named',
        'LOCALHOST',
        'LOCALHOST_ONLY',
        'OFF',
    ],
)
def test_auto_keeps_the_range_without_shared_memory(given, expected, tmp_path):
    """
    Keep the user's range without shared memory: UDP everywhere, or the loopback profile.

    Under LOCALHOST (or the deprecated ROS_LOCALHOST_ONLY=1) only the loopback profile with
    the range switched removes shared memory; OFF has nothing to discover and is left as it is.
    """
    if 'FASTRTPS_DEFAULT_PROFILES_FILE' in expected:
        expected['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(dds_profile.profile_path())
    changed, what = dds_profile.changes(dds_profile.AUTO, given, tmp_path)
    assert changed == expected
    assert what


@pytest.mark.parametrize('mode', dds_profile.MODES)
@pytest.mark.parametrize(
    'given',
    [
        {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'},
        {'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/my_profile.xml'},
        {'FASTDDS_BUILTIN_TRANSPORTS': 'SHM'},
        {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': '192.168.0.7'},
    ],
    ids=['other RMW', 'own profile', 'own transports', 'static peers under LOCALHOST'],
)
def test_a_users_own_dds_configuration_is_left_alone(given, mode, tmp_path):
    """Another RMW, a profile, transports or static peers of the user's: nothing changes."""
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', **given}
    out, what = dds_profile.environment(mode, env, tmp_path)
    assert out == env
    assert what


@pytest.mark.parametrize('mode', dds_profile.MODES)
@pytest.mark.parametrize('discovery_range', ['SUBNET', 'LOCALHOST'])
def test_a_profile_file_in_the_working_directory_is_left_alone(mode, discovery_range, tmp_path):
    """Fast DDS loads DEFAULT_FASTRTPS_PROFILES.xml from the working directory: it wins."""
    (tmp_path / dds_profile.CWD_PROFILE).write_text('<profiles/>')
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': discovery_range}
    assert dds_profile.changes(mode, env, tmp_path)[0] == {}
    assert dds_profile.changes(dds_profile.AUTO, env, tmp_path.parent)[0] != {}


def test_an_unknown_transport_is_refused():
    """A name that is not one of MODES is an error naming the choices, not a silent default."""
    with pytest.raises(ValueError, match='udp_loopback'):
        dds_profile.environment('shm', {})


def _peers(envs: dict[str, dict]) -> dict[str, tuple[set[str], list[str]]]:
    """Run a `_PEER` per name at once; return, per name, the names it heard and its threads."""
    procs = {
        name: subprocess.Popen(
            [sys.executable, '-c', _PEER, name, '30'],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for name, env in envs.items()
    }
    found = {}
    for name, proc in procs.items():
        out = proc.communicate(timeout=60)[0]
        assert proc.returncode == 0, out
        lines = dict(line.split(' ', 1) for line in out.splitlines() if ' ' in line)
        found[name] = (set(lines.get('heard', '').split(',')), lines['threads'].split(','))
    return found


def _no_shared_memory(threads: list[str]) -> bool:
    return any(t.startswith('dds.udp') for t in threads) and not any(
        t.startswith('dds.shm') for t in threads
    )


@pytest.mark.slow  # starts processes
def test_two_processes_with_the_profile_find_each_other_without_shared_memory():
    """Two participants on the profile hear each other, and neither runs a shared-memory thread."""
    env, _ = dds_profile.udp_loopback_environment(dict(os.environ))
    for heard, threads in _peers({'a': env, 'b': env}).values():
        assert heard == {'a', 'b'}
        assert _no_shared_memory(threads), threads


@pytest.mark.parametrize('discovery_range', ['SUBNET', 'LOCALHOST'])
@pytest.mark.slow  # starts processes
def test_auto_has_no_shared_memory_and_talks_with_fast_dds_defaults(discovery_range):
    """
    On ``auto``, no shared-memory thread in either range, and talk with Fast DDS's defaults.

    The other participant is a user's ``ros2`` tool or teleop: same range, defaults; each
    hears the other.
    """
    user = {
        k: v
        for k, v in os.environ.items()
        if k not in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_BUILTIN_TRANSPORTS')
    }
    user['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery_range
    ours, _ = dds_profile.environment(dds_profile.AUTO, user)
    found = _peers({'a': ours, 'b': user})
    assert found['a'][0] == found['b'][0] == {'a', 'b'}
    assert _no_shared_memory(found['a'][1]), found['a'][1]
    assert not _no_shared_memory(found['b'][1])  # the user's side keeps Fast DDS's defaults


@pytest.mark.slow  # starts processes
def test_without_the_range_switch_rmw_adds_shared_memory_back():
    """Under LOCALHOST the profile alone does not remove shared memory (why the range changes)."""
    env, _ = dds_profile.udp_loopback_environment(dict(os.environ))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    out = subprocess.run(
        [sys.executable, '-c', _PEER, 'a', '0.5'],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    ).stdout
    assert any(t.startswith('dds.shm') for t in out.split('threads ', 1)[1].split(',')), out


_ROS2 = ros2_cli.requires('ros2', ros2_cli.MISSING_ROS2)
#: a profile a user keeps in the working directory: Fast DDS's built-in transports as they are
_OWN_CWD_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com">
  <participant profile_name="mine" is_default_profile="true"><rtps/></participant>
</profiles>
"""


@_ROS2
@pytest.mark.slow  # starts processes
def test_filter_launch_keeps_off_shared_memory_unless_the_user_says_otherwise(
    colcon_overlay, tmp_path
):
    """
    filter.launch.py's default: no shared memory in either range; the user's own settings win.

    The launch file is what a real arm's user starts. Four launches at once, each on its own
    domain: the default under SUBNET and under LOCALHOST (UDP threads only), and the default
    beside FASTDDS_BUILTIN_TRANSPORTS=DEFAULT or a DEFAULT_FASTRTPS_PROFILES.xml in the working
    directory (Fast DDS's shared memory is there: the user's choice was left alone).
    """
    first, second = ros2_cli.private_domain_triple(), ros2_cli.private_domain_triple()
    cases = {
        'SUBNET': ({}, False),
        'LOCALHOST': ({}, False),
        'own transports': ({'FASTDDS_BUILTIN_TRANSPORTS': 'DEFAULT'}, True),
        'own cwd profile': ({}, True),
    }
    share = ros2_cli.package_share(colcon_overlay)
    launches = {}
    try:
        for i, (name, (extra, _)) in enumerate(cases.items()):
            cwd = tmp_path / name.replace(' ', '_')
            cwd.mkdir()
            if name == 'own cwd profile':
                (cwd / dds_profile.CWD_PROFILE).write_text(_OWN_CWD_PROFILE)
            domain = (first, first + 1, first + 2, second)[i]
            env = ros2_cli.ros_environment(colcon_overlay, domain, cwd / 'ros_log')
            env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST' if name == 'LOCALHOST' else 'SUBNET'
            env.update(extra)
            args = ['ros2', 'launch', 'singular_filter', 'filter.launch.py']
            args.append(f'params_file:={share / "config" / "puma560.yaml"}')
            launches[name] = ros2_cli.Background(args, env, cwd / 'launch.log', cwd=cwd)
        for name, (_, shared_memory) in cases.items():
            launch = launches[name]

            def dds_threads():
                return [t for t in launch.thread_names('filter_node') if t.startswith('dds.')]

            up = ros2_cli.wait_until(
                lambda: any(t.startswith('dds.udp') for t in dds_threads()), 60.0
            )
            assert up, f'{name}: no filter_node with DDS threads:\n{launch.output()}'
            time.sleep(0.5)  # the transports are set up together; let every thread start
            has_shm = any(t.startswith('dds.shm') for t in dds_threads())
            assert has_shm == shared_memory, (name, dds_threads(), launch.output())
    finally:
        for launch in launches.values():
            launch.interrupt(30.0)
            launch.kill()
