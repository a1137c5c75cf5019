"""
Every message the filter node gives is true: it names what exists and says what the node does.

Reasons name declared parameters; the start-up line's speeds hold against runs of the core;
velocity limits above the URDF's are refused, not shown and ignored; task_axes is stored in
one spelling; a dump of the parameters loads back through the parameter service although
it sets them one at a time.
"""

import ast
import math
from pathlib import Path
import re

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from singular_filter.core.controller import ControllerConfig, TeleopController
from singular_filter.core.errors import ConfigError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.status import Status
from singular_filter.core.validation import check_twist
from singular_filter.ros import filter_config, filter_params, simulator_params, teleop_params
from singular_filter.ros.filter_node import FilterNode, unscaled_speeds
from singular_filter.ros.param_schema import DOUBLE, INTEGER
from test_filter_node import Rig
import yaml

ROOT = Path(__file__).resolve().parents[1]
PUMA = ArmKinematics.load('puma560', base_frame='base_link', tip_frame='tool')
#: the node waits for /robot_description unless told a model (issue 13): these tests name it
PUMA_MODEL = Parameter('robot_model', value='puma560')
DECLARED = set(filter_params.SPEC_BY_NAME) | set(simulator_params.SPEC_BY_NAME)
DECLARED |= set(teleop_params.SPEC_BY_NAME) | {'use_sim_time'}

#: advice to change a parameter ("raise X", "set X to") and a value shown as "X=..."
ADVICE = re.compile(r'\b(?:raise|lower|set|increase|reduce)\s+([a-z][a-z0-9]*(?:_[a-z0-9]+)+)\b')
ASSIGNED = re.compile(r'\b([a-z][a-z0-9]*(?:_[a-z0-9]+)+)=')


def named_parameters(text):
    """Return the snake_case names ``text`` advises to change or shows as ``name=value``."""
    return set(ADVICE.findall(text)) | set(ASSIGNED.findall(text))


# ---------------------------------------------------------------------------- reasons


def _message_strings(path):
    """Yield (line, text) of every string literal of a module but its docstrings."""
    tree = ast.parse(path.read_text())
    docstrings = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docstrings.add(id(body[0].value))
    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr):
            parts = (v.value if isinstance(v, ast.Constant) else '{}' for v in node.values)
            yield node.lineno, ''.join(parts)
            for v in node.values:
                if isinstance(v, ast.Constant):
                    docstrings.add(id(v))  # already part of the f-string's text
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            if id(node) not in docstrings:
                yield node.lineno, node.value


def test_every_message_of_the_ros_layer_names_declared_parameters():
    """
    In the ROS layer, a name a message tells to change, or shows as name=value, is declared.

    Every string literal of singular_filter/ros (docstrings aside) is scanned, so a message
    added later with a parameter name that does not exist fails here.
    """
    wrong = []
    for path in sorted((ROOT / 'singular_filter' / 'ros').glob('*.py')):
        for line, text in _message_strings(path):
            wrong += [f'{path.name}:{line}: {name}' for name in named_parameters(text) - DECLARED]
    assert not wrong, wrong


def _bad_sets():
    """Yield parameter sets that break each per-field and cross-field rule once."""
    for spec in filter_params.SPECS:
        if spec.bounds is not None and spec.kind in (DOUBLE, INTEGER):
            yield {spec.name: spec.bounds.high * 2 + 1}
        if spec.choices:
            yield {spec.name: 'nonsense'}
    yield {'max_joint_speed_ratio': 0.001}
    yield {'characteristic_length': 1e-4}
    yield {'task_axes': 'vx,vq'}
    yield {'task_axes': ''}
    yield {'velocity_limits': [1.0, 0.0, 1.0, 1.0, 1.0, 1.0]}
    yield {'velocity_limits': [1.0, 1.0]}
    yield {'velocity_limits': [9.0] * 6}  # above the URDF's
    yield {'max_joint_speed_ratio': 6.25, 'lambda_max': 0.01}
    yield {'lambda_max': 0.001}  # below eq. 10 for the derived bound
    yield {'estimator': 'norm'}
    yield {'rate_hz': 1.0, 'command_timeout': 0.5}
    yield {'stamp_max_age': 2.0}
    yield {'joint_names': ['joint1', 'joint1']}


def test_every_refusal_reason_names_declared_parameters():
    """The reasons of refused parameter sets only name parameters that are declared."""
    seen = 0
    for values in _bad_sets():
        reasons = filter_config.validate(values)
        if not reasons:
            with pytest.raises(ConfigError) as err:
                filter_config.build_config(values, PUMA)
            reasons = [str(err.value)]
        for reason in reasons:
            names = named_parameters(reason)
            assert names <= DECLARED, (values, reason)
            seen += bool(names)
    assert seen > 20  # the reasons do name parameters


def test_core_twist_check_names_what_its_caller_calls_the_thresholds():
    """check_twist's advice names ControllerConfig's fields, or the names its caller passes."""
    with pytest.raises(Exception, match='raise max_linear_speed') as err:
        check_twist([6.0, 0.0, 0.0], [0.0, 0.0, 0.0], 5.0, 10.0)
    assert set(ControllerConfig.__dataclass_fields__) >= named_parameters(str(err.value))
    with pytest.raises(Exception, match='raise angular_speed_reject_threshold'):
        check_twist([0.0] * 3, [0.0, 0.0, 11.0], 5.0, 10.0, filter_params.TWIST_THRESHOLDS)


@pytest.mark.parametrize(
    'twist,parameter',
    [
        (((6.0, 0.0, 0.0), (0.0, 0.0, 0.0)), 'linear_speed_reject_threshold'),
        (((0.0, 0.0, 0.0), (0.0, 0.0, 11.0)), 'angular_speed_reject_threshold'),
    ],
)
def test_rejected_twist_names_the_threshold_parameter(ros, twist, parameter):
    """A twist above a threshold is rejected with advice naming the node's parameter."""
    rig = Rig(ros)
    rig.twist = twist
    rejected = ros.spin_until(
        lambda: rig.node.last_tick is not None
        and rig.node.last_tick.status == Status.INPUT_REJECTED
    )
    assert rejected
    text = rig.node.last_tick.message
    assert f'raise {parameter}' in text and named_parameters(text) <= DECLARED, text


# ---------------------------------------------------------------------------- start-up line

LINE = re.compile(
    r'commands up to (?P<lin>[0-9.e+-]+) m/s linear or (?P<ang>[0-9.e+-]+) rad/s angular '
    r'\(\|\|task twist\|\| (?P<task>[0-9.e+-]+) m/s\) are never slowed by the velocity limits'
)


def _interior_poses(kin, count, seed):
    """Poses at least 0.3 rad inside every position limit, and the wrist-singular ones."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(kin.lower) + 0.3, np.asarray(kin.upper) - 0.3
    poses = list(rng.uniform(lo, hi, size=(count, kin.n)))
    for q in poses[: count // 4]:
        q[4] = rng.uniform(-1e-3, 1e-3)  # PUMA wrist singularity: q5 = 0
    return poses


@pytest.mark.parametrize(
    'values',
    [
        {},
        {'twist_scale_linear': 2.0, 'twist_scale_angular': 0.5, 'velocity_limit_scale': 0.3},
        {'max_joint_speed_ratio': 6.25, 'formulation': 'variable'},
        {'estimator': 'norm', 'singular_directions': 1, 'alpha_law': 'constant'},
    ],
)
def test_startup_speeds_are_never_slowed_in_runs_of_the_core(values):
    """
    Commands at the start-up line's speeds run unscaled at every pose the core is run at.

    Linear, angular and mixed twists of the line's size (less 0.1 %), in random directions,
    at random poses inside the position limits and at the wrist singularity: the velocity
    scale is 1 in every cycle.
    """
    config = filter_config.build_config(values, PUMA)
    controller = TeleopController(PUMA, config)
    text = unscaled_speeds(config, controller)
    found = LINE.search(text)
    assert found, text
    lin, ang = float(found['lin']) * 0.999, float(found['ang']) * 0.999
    rng = np.random.default_rng(3)
    cycles = 0
    for q in _interior_poses(PUMA, 80, 5):
        controller.reset()
        for _ in range(4):
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            mix = rng.uniform()
            for twist in (
                np.r_[lin * u, 0, 0, 0],
                np.r_[0, 0, 0, ang * u],
                np.r_[lin * math.sqrt(mix) * u, ang * math.sqrt(1 - mix) * u[::-1]],
            ):
                out = controller.update(q, twist, period=0.004)
                assert out.velocity_scale == 1.0, (q, twist, out.velocity_scale)
                cycles += 1
    assert cycles == 80 * 4 * 3


def test_startup_line_of_the_node_is_the_checked_one(ros, capfd):
    """The node logs the sentence the test above checks, for the configuration in force."""
    node = ros.add(FilterNode(context=ros.context, parameter_overrides=[PUMA_MODEL]))
    err = capfd.readouterr().err
    expected = unscaled_speeds(node.controller.config, node.controller)
    assert LINE.search(expected) and expected in err, err


def test_startup_line_without_a_bound_says_so():
    """The pseudoinverse bounds no joint speed: the line promises nothing."""
    config = filter_config.build_config({'formulation': 'pseudoinverse'}, PUMA)
    text = unscaled_speeds(config, TeleopController(PUMA, config))
    assert not LINE.search(text) and 'any command may be slowed' in text


# ---------------------------------------------------------------------------- velocity limits


def test_velocity_limits_above_the_urdf_are_refused_by_the_core():
    """The core refuses a limit above the URDF's instead of quietly using the URDF's."""
    above = list(PUMA.velocity_limits)
    above[3] += 0.5
    with pytest.raises(ConfigError, match='joint4 4.5 > 4'):
        TeleopController(PUMA, ControllerConfig(velocity_limits=tuple(above)))
    controller = TeleopController(PUMA, ControllerConfig())
    with pytest.raises(ConfigError, match='can only tighten'):
        controller.reconfigure(ControllerConfig(velocity_limits=tuple(above)))
    np.testing.assert_array_equal(controller.velocity_limits, PUMA.velocity_limits)


def test_velocity_limits_above_the_urdf_are_refused_at_startup(ros):
    """A node given limits above the URDF's does not start; the reason names the joint."""
    with pytest.raises(ConfigError, match='velocity_limits above the URDF .*joint6 5 > 4'):
        FilterNode(
            context=ros.context,
            parameter_overrides=[
                PUMA_MODEL, Parameter('velocity_limits', value=[2.0] * 5 + [5.0])
            ],
        )


def test_velocity_limits_above_the_urdf_are_refused_at_runtime(ros):
    """ros2 param set of limits above the URDF's is refused, and param get keeps the old."""
    rig = Rig(ros)
    client = AsyncParameterClient(rig.peer, 'singular_filter')
    assert client.wait_for_services(5.0)
    before = list(rig.node.get_parameter('velocity_limits').value)
    (result,) = ros.spin_future(
        client.set_parameters([Parameter('velocity_limits', value=[1.0] * 5 + [6.0])])
    ).results
    assert not result.successful and 'joint6 6 > 4' in result.reason
    got = ros.spin_future(client.get_parameters(['velocity_limits'])).values[0]
    assert list(got.double_array_value) == before
    np.testing.assert_array_equal(rig.node.controller.velocity_limits, PUMA.velocity_limits)


# ---------------------------------------------------------------------------- task_axes


def test_task_axes_given_at_startup_are_stored_in_one_spelling(ros):
    """task_axes 'vx vy vz wx' runs and is stored (and shown) as 'vx,vy,vz,wx'."""
    node = ros.add(
        FilterNode(
            context=ros.context,
            parameter_overrides=[PUMA_MODEL, Parameter('task_axes', value='wx vx  vy,vz')],
        )
    )
    assert node.get_parameter('task_axes').value == 'vx,vy,vz,wx'
    assert node.values['task_axes'] == 'vx,vy,vz,wx'
    assert node.controller.config.task.axes == ('vx', 'vy', 'vz', 'wx')


def test_task_axes_set_at_runtime_are_stored_in_one_spelling(ros):
    """A set of 'vx vy vz wx' is stored as 'vx,vy,vz,wx'; a bad spelling is still refused."""
    rig = Rig(ros)
    client = AsyncParameterClient(rig.peer, 'singular_filter')
    assert client.wait_for_services(5.0)
    (ok,) = ros.spin_future(
        client.set_parameters([Parameter('task_axes', value='vx vy vz wx')])
    ).results
    assert ok.successful, ok.reason
    got = ros.spin_future(client.get_parameters(['task_axes'])).values[0]
    assert got.string_value == 'vx,vy,vz,wx' == rig.node.values['task_axes']
    (bad,) = ros.spin_future(
        client.set_parameters([Parameter('task_axes', value='vx vq')])
    ).results
    assert not bad.successful and "'vq'" in bad.reason
    assert rig.node.get_parameter('task_axes').value == 'vx,vy,vz,wx'


# ---------------------------------------------------------------------------- param load

#: changes whose order matters: each of the first of a pair alone breaks a rule
PAIRS = {
    'estimator': 'norm',
    'singular_directions': 1,
    'command_timeout': 0.2,
    'stamp_max_age': 0.1,
}


def _dump_file(node, path, name='/singular_filter'):
    """Write ``node``'s parameters as ros2 param dump does (keys in alphabetical order)."""
    values = {k: p.value for k, p in node.get_parameters_by_prefix('').items()}
    values = {k: (list(v) if isinstance(v, (list, tuple)) or hasattr(v, 'tolist') else v)
              for k, v in values.items()}
    path.write_text(yaml.dump({name: {'ros__parameters': values}}, sort_keys=True))
    return values


def test_a_dump_loads_back_through_the_parameter_service(ros, tmp_path):
    """
    load_parameter_file of a dump (what ros2 param load calls) restores every runtime value.

    The dump holds pairs that a one-at-a-time check in alphabetical order would refuse
    (estimator norm before singular_directions 1, command_timeout 0.2 before stamp_max_age
    0.1); only the read-only parameters fail, as for any node.
    """
    source = FilterNode(
        context=ros.context,
        namespace='source',
        parameter_overrides=[PUMA_MODEL] + [Parameter(k, value=v) for k, v in PAIRS.items()],
    )
    dumped = _dump_file(source, tmp_path / 'dump.yaml')
    source.destroy_node()
    rig = Rig(ros)
    client = AsyncParameterClient(rig.peer, 'singular_filter')
    assert client.wait_for_services(5.0)
    names = list(yaml.safe_load((tmp_path / 'dump.yaml').read_text())['/singular_filter']
                 ['ros__parameters'])
    results = ros.spin_future(client.load_parameter_file(str(tmp_path / 'dump.yaml'))).results
    failed = {n: r.reason for n, r in zip(names, results) if not r.successful}
    assert all('read-only' in reason for reason in failed.values()), failed
    assert filter_params.READ_ONLY <= set(failed)
    for name, value in PAIRS.items():
        assert rig.node.get_parameter(name).value == value == rig.node.values[name]
    solver = rig.node.controller.config.solver
    assert (solver.estimator, solver.directions) == ('norm', 1)
    assert {k: rig.node.values[k] for k in dumped if k in rig.node.values} == {
        k: v for k, v in dumped.items() if k in rig.node.values
    }


def test_a_lone_inconsistent_set_is_still_refused_and_kept(ros):
    """
    A lone estimator norm (singular_directions 2) is refused; the stored value stays ritz.

    Held only while its request is served, the change is set back when the request ends
    inconsistent, and its result turns into a refusal that names both parameters.
    """
    rig = Rig(ros)
    client = AsyncParameterClient(rig.peer, 'singular_filter')
    assert client.wait_for_services(5.0)
    before = rig.node.controller.config
    (result,) = ros.spin_future(
        client.set_parameters([Parameter('estimator', value='norm')])
    ).results
    assert not result.successful
    assert 'estimator' in result.reason and 'singular_directions' in result.reason
    assert rig.node.get_parameter('estimator').value == 'ritz' == rig.node.values['estimator']
    assert rig.node.controller.config is before
    both = ros.spin_future(
        client.set_parameters(
            [Parameter('estimator', value='norm'), Parameter('singular_directions', value=1)]
        )
    ).results
    assert all(r.successful for r in both), [r.reason for r in both]
    assert rig.node.controller.config.solver.estimator == 'norm'
