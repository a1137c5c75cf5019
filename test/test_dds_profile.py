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
import xml.etree.ElementTree as ET

import pytest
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
for _ in range(10):  # let the other one hear us too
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
    'given',
    [
        {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'},
        {'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/my_profile.xml'},
    ],
    ids=['other RMW', 'own profile'],
)
def test_a_users_own_dds_configuration_is_left_alone(given):
    """Another RMW or a profile file of the user's: the environment is returned unchanged."""
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', **given}
    out, what = dds_profile.udp_loopback_environment(env)
    assert out == env
    assert what


def test_two_processes_with_the_profile_find_each_other_without_shared_memory():
    """Two participants on the profile hear each other, and neither runs a shared-memory thread."""
    env, _ = dds_profile.udp_loopback_environment(dict(os.environ))
    procs = [
        subprocess.Popen(
            [sys.executable, '-c', _PEER, name, '30'],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for name in ('a', 'b')
    ]
    outputs = [p.communicate(timeout=60)[0] for p in procs]
    for proc, out in zip(procs, outputs):
        assert proc.returncode == 0, out
        lines = dict(line.split(' ', 1) for line in out.splitlines() if ' ' in line)
        assert lines.get('heard') == 'a,b', out
        threads = lines['threads'].split(',')
        assert any(t.startswith('dds.udp') for t in threads), threads
        assert not any(t.startswith('dds.shm') for t in threads), threads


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
