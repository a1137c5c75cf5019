"""
The set-up of the real-tool tests and the launch files' packaging; needs no ROS tools.

The environment that conftest.py gives the tests when ../shared/ros2-tools is installed in
the venv must be the one its env.sh sets, and must leave a sourced ROS 2 installation alone;
the launch files must be installed where ``ros2 launch`` looks, with their dependencies
declared.
"""

import ast
import os
from pathlib import Path
import sys
import xml.etree.ElementTree as ET

import pytest
import ros2_cli
import setuptools

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted((REPO / 'launch').glob('*.launch.py'))


def _fake_venv(tmp_path, with_stamp=True, with_ros2=True):
    prefix = tmp_path / 'venv'
    (prefix / 'bin').mkdir(parents=True)
    if with_ros2:
        ros2 = prefix / 'bin' / 'ros2'
        ros2.write_text('#!/bin/sh\n')
        ros2.chmod(0o755)
    if with_stamp:
        (prefix / 'share' / 'ros2-tools').mkdir(parents=True)
        (prefix / 'share' / 'ros2-tools' / 'installed').write_text('stamp\n')
    return str(prefix)


def test_installed_bundle_gets_the_environment_of_env_sh(tmp_path):
    """With the bundle stamp in the venv: venv/bin first on PATH, the venv on AMENT_PREFIX_PATH."""
    prefix = _fake_venv(tmp_path)
    environ = {'PATH': '/usr/bin:/bin', 'AMENT_PREFIX_PATH': '/opt/other'}
    assert ros2_cli.use_ros2_tools_of(prefix, environ)
    assert environ['PATH'].split(os.pathsep) == [f'{prefix}/bin', '/usr/bin', '/bin']
    assert environ['AMENT_PREFIX_PATH'].split(os.pathsep) == [prefix, '/opt/other']
    assert environ['ROS_DISTRO'] == 'jazzy' and environ['ROS_VERSION'] == '2'
    assert environ['ROS_PYTHON_VERSION'] == '3'
    assert environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert environ['RMW_IMPLEMENTATION'] == 'rmw_fastrtps_cpp'


def test_caller_settings_are_kept(tmp_path):
    """Like env.sh, the discovery range and RMW are set only when unset."""
    prefix = _fake_venv(tmp_path)
    environ = {
        'PATH': '/bin',
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
        'RMW_IMPLEMENTATION': 'x',
    }
    assert ros2_cli.use_ros2_tools_of(prefix, environ)
    assert environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    assert environ['RMW_IMPLEMENTATION'] == 'x'


def test_no_bundle_leaves_the_environment_alone(tmp_path):
    """A user's clone (no bundle installed in the venv) keeps its environment: the tests skip."""
    prefix = _fake_venv(tmp_path, with_stamp=False)
    environ = {'PATH': '/bin'}
    assert not ros2_cli.use_ros2_tools_of(prefix, environ)
    assert environ == {'PATH': '/bin'}


def test_a_sourced_ros2_installation_is_left_alone(tmp_path):
    """With ros2 already on PATH (e.g. /opt/ros/jazzy sourced) nothing is changed."""
    prefix = _fake_venv(tmp_path)
    other = _fake_venv(tmp_path / 'other', with_stamp=False)
    environ = {'PATH': f'{other}/bin', 'AMENT_PREFIX_PATH': '/opt/ros/jazzy'}
    before = dict(environ)
    assert not ros2_cli.use_ros2_tools_of(prefix, environ)
    assert environ == before


def test_launch_files_are_installed_to_share_launch(monkeypatch):
    """setup.py installs every launch/*.launch.py to share/singular_filter/launch."""
    captured = {}
    monkeypatch.setattr(setuptools, 'setup', lambda **kw: captured.update(kw))
    monkeypatch.chdir(REPO)
    exec(compile((REPO / 'setup.py').read_text(), 'setup.py', 'exec'), {'__name__': '__main__'})
    installed = {(dest, src) for dest, files in captured['data_files'] for src in files}
    assert {p.name for p in LAUNCH_FILES} == {'sim.launch.py', 'filter.launch.py'}
    for path in LAUNCH_FILES:
        assert ('share/singular_filter/launch', f'launch/{path.name}') in installed


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_imports_are_exec_depends(path):
    """The ROS packages a launch file imports are <exec_depend>s of package.xml."""
    root = ET.parse(REPO / 'package.xml').getroot()
    deps = {e.text.strip() for e in root.iter('exec_depend')}
    imported = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module.split('.')[0])
        elif isinstance(node, ast.Import):
            imported.update(a.name.split('.')[0] for a in node.names)
    # yaml (python3-yaml) is not declared on its own: launch depends on it and loads YAML too;
    # singular_filter is this package (its DDS transport choice, dds_profile)
    ros_packages = imported - set(sys.stdlib_module_names) - {'yaml', 'singular_filter'}
    assert ros_packages <= deps, sorted(ros_packages - deps)


@pytest.mark.slow  # starts processes
def test_a_service_call_that_hangs_is_run_again_and_one_that_always_hangs_fails(tmp_path):
    """call_service runs a hung command again; it fails only when every attempt hung."""
    marker = tmp_path / 'answered_once'
    # hangs on its first run, answers on the next: the lost-response case
    once = ['sh', '-c', f'if [ -e {marker} ]; then echo answer; else touch {marker}; sleep 30; fi']
    result = ros2_cli.call_service(once, dict(os.environ), timeout=1.0)
    assert result.returncode == 0 and 'answer' in result.output
    assert '1 attempt(s) failed' in result.output
    with pytest.raises(AssertionError, match=f'{ros2_cli.SERVICE_ATTEMPTS} attempts hung'):
        ros2_cli.call_service(['sleep', '30'], dict(os.environ), timeout=0.5)


@pytest.mark.slow  # starts processes
def test_a_node_not_found_yet_is_asked_again_and_one_never_found_fails(tmp_path):
    """call_service retries 'Node not found' (discovery still running); never found: failure."""
    marker = tmp_path / 'discovered'
    late = ['sh', '-c', f'if [ -e {marker} ]; then echo answer; '
            f'else touch {marker}; echo Node not found; exit 1; fi']
    result = ros2_cli.call_service(late, dict(os.environ), timeout=5.0)
    assert result.returncode == 0 and 'answer' in result.output
    never = ros2_cli.call_service(['sh', '-c', 'echo Node not found; exit 1'], dict(os.environ))
    assert never.returncode == 1 and 'Node not found' in never.output
