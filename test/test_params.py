"""
Tests of the parameter table (no ROS).

Covered: defaults, per-field and cross-field rules, config building, the shipped YAML files
and the generated README table.
"""

import math
from pathlib import Path
import sysconfig

import pytest
from singular_filter.core.damping import lambda_max_from_qdot_max
from singular_filter.core.errors import ConfigError, ModelError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.presets import derive_arm_defaults
from singular_filter.ros import filter_config, filter_params, param_schema, robot_params
from singular_filter.tools import param_docs
import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'
PUMA = ArmKinematics.from_builtin('puma560')
UR5_URDF = (
    Path(sysconfig.get_paths()['purelib'])
    / 'cmeel.prefix'
    / 'share'
    / 'example-robot-data'
    / 'robots'
    / 'ur_description'
    / 'urdf'
    / 'ur5_robot.urdf'
)


def _numeric(spec):
    return spec.kind in (param_schema.DOUBLE, param_schema.INTEGER)


def test_names_are_unique():
    """Each parameter is declared exactly once."""
    names = [s.name for s in filter_params.SPECS]
    assert len(names) == len(set(names))


@pytest.mark.parametrize('spec', filter_params.SPECS, ids=lambda s: s.name)
def test_default_passes_its_own_checks(spec):
    """Every default lies in its range and choices, so the node starts with no overrides."""
    assert filter_config.validate({spec.name: spec.default}) == []
    if spec.bounds is not None:
        assert spec.bounds.low <= spec.default <= spec.bounds.high
    if spec.choices is not None:
        assert spec.default in spec.choices


def test_defaults_form_a_valid_set():
    """The default set as a whole passes every cross-field rule."""
    assert filter_config.validate(param_schema.defaults(filter_params.SPECS)) == []


@pytest.mark.parametrize(
    'spec',
    [s for s in filter_params.SPECS if s.kind in (param_schema.DOUBLE, param_schema.DOUBLE_ARRAY)],
    ids=lambda s: s.name,
)
def test_descriptions_state_units(spec):
    """Every numeric parameter's description gives its unit in brackets."""
    assert '[' in spec.description and ']' in spec.description


@pytest.mark.parametrize(
    'spec', [s for s in filter_params.SPECS if s.choices], ids=lambda s: s.name
)
def test_descriptions_explain_every_choice(spec):
    """
    Each allowed string is explained in the description.

    This catches a choice added in the core but not documented here.
    """
    for choice in spec.choices:
        assert choice.replace('_exact', '') in spec.description, choice


@pytest.mark.parametrize(
    'spec', [s for s in filter_params.SPECS if _numeric(s) and s.bounds], ids=lambda s: s.name
)
def test_out_of_range_is_rejected_by_name(spec):
    """A value just outside the range is refused with a reason naming the parameter."""
    span = spec.bounds.high - spec.bounds.low
    for bad in (spec.bounds.low - 0.01 * span - 1e-3, spec.bounds.high + 0.01 * span + 1e-3):
        reasons = filter_config.validate({spec.name: bad})
        assert reasons and all(spec.name in r for r in reasons)


@pytest.mark.parametrize(
    'spec', [s for s in filter_params.SPECS if s.choices], ids=lambda s: s.name
)
def test_unknown_choice_is_rejected_listing_choices(spec):
    """A string outside the choices is refused and the reason lists what is allowed."""
    (reason,) = filter_config.validate({spec.name: 'no_such_choice'})
    assert spec.name in reason and all(c in reason for c in spec.choices)


def test_integer_is_accepted_for_double_and_coerced():
    """An integer (what `ros2 param set node p 1` sends) is a valid double and becomes a float."""
    assert filter_config.validate({'max_joint_speed_ratio': 3, 'rate_hz': 100}) == []
    value = param_schema.coerce(filter_params.SPEC_BY_NAME['max_joint_speed_ratio'], 3)
    assert isinstance(value, float) and value == 3.0


@pytest.mark.parametrize(
    'name,value',
    [
        ('max_joint_speed_ratio', True),
        ('max_joint_speed_ratio', '3'),
        ('task_axes', 3),
        ('joint_names', ['a', 1]),
        ('velocity_limits', ['1.0']),
        ('max_joint_speed_ratio', math.nan),
        ('max_joint_speed_ratio', math.inf),
    ],
)
def test_wrong_type_or_non_finite_is_rejected_by_name(name, value):
    """Booleans, strings for numbers, mixed lists and non-finite numbers are refused by name."""
    reasons = filter_config.validate({name: value})
    assert reasons and name in reasons[0]


def test_unknown_parameter_is_rejected():
    """A misspelt name is reported rather than silently ignored."""
    assert any('qdotmax' in r for r in filter_config.validate({'qdotmax': 1.0}))


# Each cross-field rule: an update that breaks it, and the names its reason must mention.
CROSS_FIELD = [
    ({'base_frame': 'link3', 'tip_frame': 'link3'}, ['tip_frame', 'base_frame']),
    ({'joint_names': ['joint1', 'joint1']}, ['joint_names']),
    ({'joint_names': ['joint1', ' ']}, ['joint_names']),
    ({'task_axes': 'vx,vq'}, ['task_axes']),
    ({'task_axes': 'vx,vx'}, ['task_axes']),
    ({'task_axes': ''}, ['task_axes']),
    ({'velocity_limits': [1.0, 0.0, 2.0]}, ['velocity_limits']),
    ({'velocity_limits': [1.0, -2.0]}, ['velocity_limits']),
    ({'max_joint_speed_ratio': 5.0, 'lambda_max': 0.05}, ['lambda_max', 'max_joint_speed_ratio']),
    ({'rate_hz': 5.0, 'joint_state_timeout': 0.1}, ['joint_state_timeout', 'rate_hz']),
    (
        {'rate_hz': 2.0, 'command_timeout': 0.4, 'stamp_max_age': 0.3, 'joint_state_timeout': 1.0},
        ['command_timeout', 'rate_hz'],
    ),
    ({'command_timeout': 0.2, 'stamp_max_age': 0.3}, ['stamp_max_age', 'command_timeout']),
    ({'estimator': 'norm', 'singular_directions': 2}, ['estimator', 'singular_directions']),
]


@pytest.mark.parametrize('update,names', CROSS_FIELD, ids=[str(c[0]) for c in CROSS_FIELD])
def test_cross_field_rule_rejects_naming_the_parameters(update, names):
    """Each cross-field rule refuses its violation with one reason naming the parameters."""
    reasons = filter_config.validate(update)
    assert len(reasons) == 1
    assert all(name in reasons[0] for name in names)


@pytest.mark.parametrize(
    'update',
    [
        {'max_joint_speed_ratio': 5.0, 'lambda_max': 0.1},  # eq. 10 exactly
        {'max_joint_speed_ratio': 5.0, 'lambda_max': 0.05, 'damping_law': 'residual'},
        {'max_joint_speed_ratio': 5.0, 'lambda_max': 0.05, 'formulation': 'constant'},
        {'rate_hz': 20.0, 'joint_state_timeout': 0.06},
        {'command_timeout': 0.3, 'stamp_max_age': 0.3},
        {'estimator': 'norm', 'singular_directions': 1},
    ],
)
def test_cross_field_rules_admit_their_boundary(update):
    """The rules reject only what they must: boundary and out-of-scope cases pass."""
    assert filter_config.validate(update) == []


def test_lambda_rule_is_eq10():
    """The lambda_max rule's threshold is eq. 10's 1/(2 qdot_max): at it passes, below fails."""
    for ratio in (0.5, 2.0, 6.25, 40.0):
        lam = lambda_max_from_qdot_max(ratio)
        at_threshold = {'max_joint_speed_ratio': ratio, 'lambda_max': lam * (1 + 1e-9)}
        below_threshold = {'max_joint_speed_ratio': ratio, 'lambda_max': lam * (1 - 1e-6)}
        assert filter_config.validate(at_threshold) == []
        assert filter_config.validate(below_threshold)


def test_solver_config_derives_caps_from_zero():
    """lambda_max = alpha_max = 0 mean "derive": the cap in force is eq. 10's 1/(2 qdot_max)."""
    cfg = filter_config.solver_config({'max_joint_speed_ratio': 4.0})
    assert cfg.lambda_max is None and cfg.alpha_max is None
    assert cfg.lambda_cap == pytest.approx(1.0 / 8.0) and cfg.alpha_cap == cfg.lambda_cap
    cfg = filter_config.solver_config(
        {'max_joint_speed_ratio': 4.0, 'lambda_max': 0.2, 'alpha_max': 0.01}
    )
    assert (cfg.lambda_cap, cfg.alpha_cap) == (0.2, 0.01)


def test_build_config_carries_every_value():
    """build_config hands each parameter to the matching ControllerConfig field."""
    values = {
        'task_axes': 'vx,vy,wz',
        'characteristic_length': 0.3,
        'twist_scale_linear': 0.5,
        'twist_scale_angular': 2,
        'velocity_limits': [1, 2, 1.5, 4, 3, 2],  # each at or below the PUMA's 2 / 4 rad/s
        'velocity_limit_scale': 0.7,
        'position_margin': 0.05,
        'linear_speed_reject_threshold': 2.0,
        'angular_speed_reject_threshold': 3.0,
        'formulation': 'variable',
        'damping_law': 'residual',
        'residual_max': 0.1,
    }
    cfg = filter_config.build_config(values, PUMA)
    assert cfg.task.axes == ('vx', 'vy', 'wz') and cfg.task.characteristic_length == 0.3
    assert (cfg.twist_scale_linear, cfg.twist_scale_angular) == (0.5, 2.0)
    assert cfg.velocity_limits == (1.0, 2.0, 1.5, 4.0, 3.0, 2.0)
    assert (cfg.velocity_limit_scale, cfg.position_margin) == (0.7, 0.05)
    assert (cfg.max_linear_speed, cfg.max_angular_speed) == (2.0, 3.0)
    assert (cfg.solver.formulation, cfg.solver.damping_law, cfg.solver.residual_max) == (
        'variable',
        'residual',
        0.1,
    )
    assert filter_config.build_config({}, PUMA).velocity_limits is None  # empty list: URDF limits


@pytest.mark.parametrize(
    'update,n,name',
    [
        ({}, 'planar_2link', 'task_axes'),  # 6 axes, 2 joints
        ({'velocity_limits': [1.0, 1.0]}, 'puma560', 'velocity_limits'),
        ({'max_joint_speed_ratio': 5.0, 'lambda_max': 0.05}, 'puma560', 'lambda_max'),
        ({'lambda_max': 1e-4}, 'puma560', 'lambda_max'),  # below eq. 10 for the derived bound
    ],
)
def test_build_config_rejects_naming_the_parameter(update, n, name):
    """Rules that need the arm (and every validate rule) raise ConfigError by name."""
    with pytest.raises(ConfigError, match=name):
        filter_config.build_config(update, ArmKinematics.from_builtin(n))


def test_zero_means_derived_from_the_arm():
    """Check that 0 for the bound and L gives derive_arm_defaults' values, and given ones stay."""
    derived = derive_arm_defaults(PUMA)
    cfg = filter_config.build_config({}, PUMA)
    assert cfg.solver.qdot_max == derived.qdot_max
    assert cfg.task.characteristic_length == derived.characteristic_length
    assert cfg.solver.lambda_cap == pytest.approx(derived.lambda_max)
    given = filter_config.build_config(
        {'max_joint_speed_ratio': 6.25, 'characteristic_length': 0.5}, PUMA
    )
    assert (given.solver.qdot_max, given.task.characteristic_length) == (6.25, 0.5)
    only_length = filter_config.build_config({'characteristic_length': 0.5}, PUMA)
    expected = derive_arm_defaults(PUMA, characteristic_length=0.5).qdot_max
    assert only_length.solver.qdot_max == expected


def test_small_nonzero_bound_or_length_is_refused():
    """Check that values between 0 (derive) and the smallest sensible value are refused."""
    assert filter_config.validate({'max_joint_speed_ratio': 1e-3})
    assert filter_config.validate({'characteristic_length': 1e-4})
    assert (
        filter_config.validate({'max_joint_speed_ratio': 0.0, 'characteristic_length': 0.0}) == []
    )


def test_model_source_prefers_robot_description():
    """robot_description (the URDF text) wins over robot_model; neither given: nothing."""
    assert robot_params.model_source({}) == ''  # the filter then waits for the topic
    assert robot_params.model_source({'robot_model': 'puma560'}) == 'puma560'
    given = {'robot_description': '<robot/>', 'robot_model': 'puma560'}
    assert robot_params.model_source(given) == '<robot/>'


def test_no_model_is_guessed_and_the_named_builtin_loads_with_default_config():
    """No model named: loading refuses, naming both parameters; the PUMA when named."""
    with pytest.raises(ModelError, match='robot_description and robot_model are both empty'):
        robot_params.load_kinematics({})
    kin = robot_params.load_kinematics({'robot_model': 'puma560'})
    assert kin.n == 6 and (kin.base_frame, kin.tip_frame) == ('base_link', 'tool')
    filter_config.build_config({}, kin)


def test_bad_model_names_the_parameter():
    """An unknown frame or model raises ModelError whose text says which parameter to fix."""
    with pytest.raises(ModelError, match='tip_frame'):
        robot_params.load_kinematics({'robot_model': 'puma560', 'tip_frame': 'no_such_link'})
    with pytest.raises(ModelError, match='robot_model'):
        robot_params.load_kinematics({'robot_model': '/no/such/file.urdf'})


# ------------------------------------------------------------------ shipped YAML files


def _yaml_params(name):
    data = yaml.safe_load((CONFIG / name).read_text())
    (node,) = data.values()
    return node['ros__parameters']


@pytest.mark.parametrize(
    'name', ['puma560.yaml', 'planar_2link.yaml', 'puma560_paper.yaml', 'planar_2link_paper.yaml']
)
def test_builtin_config_files_are_valid(name):
    """The built-in robots' YAML files hold only known parameters and build a config."""
    values = _yaml_params(name)
    assert set(values) <= set(filter_params.SPEC_BY_NAME)
    assert filter_config.validate(values) == []
    kin = robot_params.load_kinematics(values)
    filter_config.build_config(values, kin)


def test_ur5_config_needs_a_urdf_and_works_with_one():
    """ur5.yaml alone is valid (the URDF comes from the topic); with the UR5 URDF it matches."""
    values = _yaml_params('ur5.yaml')
    assert set(values) <= set(filter_params.SPEC_BY_NAME)
    assert filter_config.validate(values) == []
    assert robot_params.model_source(values) == ''
    if not UR5_URDF.is_file():
        pytest.skip(f'example-robot-data UR5 URDF not found at {UR5_URDF}')
    values['robot_model'] = str(UR5_URDF)
    assert filter_config.validate(values) == []
    kin = robot_params.load_kinematics(values)
    assert list(kin.joint_names) == values['joint_names']
    filter_config.build_config(values, kin)


# ------------------------------------------------------------------ README table


def test_docs_table_has_one_row_per_parameter():
    """The generated table lists every parameter once, with its default."""
    rows = [r for r in param_docs.table().splitlines() if r.startswith('| `')]
    assert [r.split('`')[1] for r in rows] == [s.name for s in filter_params.SPECS]


def test_readme_table_extraction_round_trips():
    """What the markers enclose is read back exactly, whatever surrounds it."""
    text = f'intro\n{param_docs.BEGIN}\n\n{param_docs.table()}\n{param_docs.END}\noutro\n'
    assert param_docs.readme_table(text) == param_docs.table()
    assert param_docs.readme_table('no markers here') is None


def test_readme_table_is_up_to_date():
    """README.md's parameter table is the one param_docs generates from the specs."""
    readme = ROOT / 'README.md'
    current = param_docs.readme_table(readme.read_text()) if readme.is_file() else None
    if current is None:
        pytest.skip(
            'README.md has no <!-- params:begin --> ... <!-- params:end --> section '
            'yet; paste the output of `python -m singular_filter.tools.param_docs` there'
        )
    assert current == param_docs.table(), (
        'README parameter table is stale: regenerate with '
        'python -m singular_filter.tools.param_docs'
    )
