"""The command-interface parameters (ros.output_params) and the UR5 example files."""

from pathlib import Path

import pytest
from singular_filter.core.command_output import OutputSettings
from singular_filter.core.errors import ConfigError
from singular_filter.ros import filter_config, filter_params
from singular_filter.ros.output_params import output_settings, OUTPUT_SPECS
from singular_filter.ros.param_schema import by_name, check_fields, defaults
import yaml

CONFIG = Path(__file__).resolve().parents[1] / 'config'
OUTPUT = set(by_name(OUTPUT_SPECS))
#: what may differ between the UR5 files: the output, and the rate it needs
PER_INTERFACE = OUTPUT | {'rate_hz'}


def _params(name):
    (section,) = yaml.safe_load((CONFIG / name).read_text()).values()
    return section['ros__parameters']


def test_defaults_make_the_cores_default_settings_and_name_every_choice():
    table = by_name(OUTPUT_SPECS)
    assert output_settings(defaults(OUTPUT_SPECS)) == OutputSettings()
    assert table['command_interface'].default == 'velocity'
    for name in table['command_interface'].choices:
        assert name in table['command_interface'].description
    with pytest.raises(ConfigError):
        output_settings({**defaults(OUTPUT_SPECS), 'position_source': 'nowhere'})


@pytest.mark.parametrize(
    'name, interface', [('ur5_position.yaml', 'position'), ('ur5_trajectory.yaml', 'trajectory')]
)
def test_ur5_interface_files_are_valid_and_differ_from_ur5_yaml_only_in_the_output(
    name, interface
):
    values = _params(name)
    base = _params('ur5.yaml')
    assert values['command_interface'] == interface
    own = {k: v for k, v in values.items() if k in OUTPUT}
    assert check_fields(OUTPUT_SPECS, own) == []
    output_settings({**defaults(OUTPUT_SPECS), **own})
    rest = {k: v for k, v in values.items() if k not in OUTPUT}
    assert set(rest) <= set(filter_params.SPEC_BY_NAME)
    assert filter_config.validate(rest) == []
    differing = {k for k in set(values) | set(base) if values.get(k) != base.get(k)}
    assert differing <= PER_INTERFACE, differing
