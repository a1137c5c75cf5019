"""filter.launch.py's command_interface argument: the topic each interface is remapped to."""

import importlib.util
from pathlib import Path

import pytest
from singular_filter.ros.output_params import OUTPUT_SPECS

pytest.importorskip('launch_ros')

LAUNCH = Path(__file__).resolve().parents[1] / 'launch' / 'filter.launch.py'


@pytest.fixture(scope='module')
def launch_file():
    spec = importlib.util.spec_from_file_location('filter_launch', LAUNCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_each_interface_goes_to_its_controllers_topic(launch_file):
    remap = launch_file.command_remapping
    assert remap('velocity', '') == ('commands', '/forward_velocity_controller/commands')
    assert remap('position', '') == ('commands', '/forward_position_controller/commands')
    assert remap('trajectory', '') == (
        'joint_trajectory', '/joint_trajectory_controller/joint_trajectory'
    )
    assert remap('trajectory', '/scaled_joint_trajectory_controller/') == (
        'joint_trajectory', '/scaled_joint_trajectory_controller/joint_trajectory'
    )
    assert remap('velocity', 'my_ctrl') == ('commands', '/my_ctrl/commands')


def test_the_argument_offers_exactly_the_parameters_choices(launch_file):
    (argument,) = [
        a for a in launch_file.generate_launch_description().entities
        if getattr(a, 'name', None) == 'command_interface'
    ]
    spec = {s.name: s for s in OUTPUT_SPECS}['command_interface']
    assert list(argument.choices) == list(spec.choices)
    assert argument.default_value[0].text == spec.default
