"""
The solver and the controller cycle give what the frozen references give, step by step.

`reference_solver` and `reference_controller` are the implementations as they were before
issue 15 restructured them. Both are stepped in lock-step on the same inputs, in closed loop
(the reference's θ̇ moves the arm, so warm-started estimates, the guard and the fallback see
the states a real run produces) through singular poses: every `reproduce_paper` case with
every method it runs, a grid over every solver setting, exactly singular Jacobians, and
controller runs into the position and velocity limits. θ̇ must agree to 1e-12 relative, the
StepResult fields to 1e-12 relative (flags and counts exactly), the estimate too.
"""

from dataclasses import replace
import itertools
import math

from jacobians import Built, orthogonal
import numpy as np
import pytest
import reference_controller
import reference_solver
from singular_filter.core.controller import ControllerConfig, TeleopController
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.solver import Solver, SolverConfig
from singular_filter.core.task_space import TaskSpace
from singular_filter.tools.reproduction import cases
from singular_filter.tools.reproduction.simulate import run
from singular_filter.tools.reproduction.trajectories import paper_cases

RTOL = 1e-12
PUMA = ArmKinematics.from_builtin('puma560')
PLANAR = ArmKinematics.from_builtin('planar_2link')
FLOAT_FIELDS = (
    'sigma_min',
    'lam',
    'alpha',
    'sigma_eff',
    'tracking_error',
    'qdot_norm',
    'alignment',
    'sigma_min_exact',
)
EXACT_FIELDS = ('fallback', 'factorisations', 'guarded')


def close(a: float, b: float) -> bool:
    """Return a == b to RTOL relative; NaN equals NaN, inf equals inf of the same sign."""
    if math.isnan(b) or math.isinf(b):
        return math.isnan(a) if math.isnan(b) else a == b
    return abs(a - b) <= RTOL * max(abs(b), 1e-300) or a == b


def assert_vector_close(new, ref, what: str) -> None:
    """Assert ‖new − ref‖ ≤ RTOL·‖ref‖ (exact equality for a zero reference)."""
    new, ref = np.asarray(new, float), np.asarray(ref, float)
    assert new.shape == ref.shape, f'{what}: shape {new.shape} != {ref.shape}'
    assert np.array_equal(np.isnan(new), np.isnan(ref)), f'{what}: NaN pattern differs'
    new, ref = np.nan_to_num(new), np.nan_to_num(ref)
    err = float(np.linalg.norm(new - ref))
    assert err <= RTOL * float(np.linalg.norm(ref)), f'{what}: {new} != {ref} (‖Δ‖ = {err:.3g})'


def assert_same_step(new, ref, where: str) -> None:
    """Every StepResult field of `new` equals the reference's (see the module docstring)."""
    assert_vector_close(new.qdot, ref.qdot, f'{where}: qdot')
    for name in FLOAT_FIELDS:
        a, b = getattr(new, name), getattr(ref, name)
        assert close(a, b), f'{where}: {name} = {a!r}, reference {b!r}'
    for name in EXACT_FIELDS:
        a, b = getattr(new, name), getattr(ref, name)
        assert a == b, f'{where}: {name} = {a!r}, reference {b!r}'
    for name in ('alphas', 'sigma_hat'):
        a, b = getattr(new, name), getattr(ref, name)
        assert (a is None) == (b is None), f'{where}: {name} = {a!r}, reference {b!r}'
        if b is not None:
            assert_vector_close(a, b, f'{where}: {name}')


class Lockstep:
    """Step the new and the reference solver on the same input; return the reference's result."""

    def __init__(self, config: SolverConfig, label: str) -> None:
        self.new = Solver(config)
        self.ref = reference_solver.Solver(config)
        self.label = label
        self.k = 0

    def step(self, J, x):
        ref = self.ref.step(J, x)
        new = self.new.step(J, x)
        where = f'{self.label}, step {self.k}'
        assert_same_step(new, ref, where)
        if self.ref.subspace is not None or self.new.subspace is not None:
            assert_vector_close(self.new.subspace, self.ref.subspace, f'{where}: subspace')
        assert self.new.factorisations == self.ref.factorisations
        self.k += 1
        return ref

    @property
    def subspace(self):
        return self.ref.subspace


def _reproduction_runs():
    """(trajectory, kinematics, k_p, method) of every run `reproduce_paper` makes."""
    trajectories = paper_cases(PUMA)
    out = [(trajectories[0], PLANAR, cases.PLANAR_KP, m) for m in cases.planar_methods()]
    for traj in trajectories[1:]:
        out += [(traj, PUMA, cases.PUMA_KP, m) for m in cases.puma_methods()]
    return out


REPRODUCTION = _reproduction_runs()


@pytest.mark.parametrize(
    'run_case', REPRODUCTION, ids=[f'{t.name}-{m.label}' for t, _, _, m in REPRODUCTION]
)
def test_every_reproduction_run_matches_the_reference(run_case):
    """Each paper case with each of its methods, closed loop: the same θ̇ at every step."""
    traj, kin, kp, method = run_case
    run(kin, traj, Lockstep(method.config, f'{traj.name}/{method.label}'), kp)


def _setting_grid():
    """
    Every damping law x α law x estimator and k, the flags cycled through all four pairs.

    Formulations other than 'filtered' ignore α law and estimator, so they get every
    damping law with each flag pair instead.
    """
    base = {'qdot_max': 6.25, 'lambda_max': 0.08}
    estimators = [('ritz', 1), ('ritz', 2), ('ritz', 3), ('norm', 1), ('rayleigh', 1)]
    flags = list(itertools.product((False, True), repeat=2))
    grid = []
    combos = itertools.product(
        reference_solver.ALPHA_LAWS, reference_solver.DAMPING_LAWS, estimators
    )
    for i, (alpha_law, law, (est, k)) in enumerate(combos):
        correct, guard = flags[i % 4]
        grid.append(
            SolverConfig(
                alpha_law=alpha_law,
                damping_law=law,
                estimator=est,
                directions=k,
                same_cycle_correction=correct,
                bound_guard=guard,
                compute_reference=(i % 3 == 0),
                **base,
            )
        )
    for form in ('constant', 'variable', 'variable_exact', 'filtered_exact', 'pseudoinverse'):
        for law, (correct, guard) in itertools.product(reference_solver.DAMPING_LAWS, flags):
            grid.append(
                SolverConfig(
                    formulation=form,
                    damping_law=law,
                    same_cycle_correction=correct,
                    bound_guard=guard,
                    **base,
                )
            )
    # λ_max = 0: the undamped factorisation fails at the singularity and falls back
    grid.append(SolverConfig(formulation='variable', qdot_max=0.5, lambda_max=0.0))
    grid.append(SolverConfig.paper(qdot_max=0.5, lambda_max=0.0, alpha_max=0.0))
    grid.append(SolverConfig(qdot_max=6.25, lambda_max=0.0, alpha_max=0.05))
    grid.append(SolverConfig(qdot_max=6.25, directions=3, alpha_max=0.2, bound_guard=False))
    return grid


GRID = _setting_grid()
PUMA_C = paper_cases(PUMA)[3]  # the triple singularity, where every branch is reached


@pytest.mark.parametrize('config', GRID, ids=[f'grid{i}' for i in range(len(GRID))])
def test_every_setting_matches_the_reference_through_a_triple_singularity(config):
    """The setting grid on PUMA C (shoulder, elbow and wrist singular together)."""
    run(PUMA, PUMA_C, Lockstep(config, f'grid {config}'), cases.PUMA_KP)


SINGULAR = GRID[::7] + GRID[-4:]


@pytest.mark.parametrize('config', SINGULAR, ids=[f'singular{i}' for i in range(len(SINGULAR))])
def test_exactly_singular_and_degenerate_jacobians_match_the_reference(config):
    """Rank-deficient, zero, redundant and tiny/huge inputs, in one warm-started sequence."""
    rng = np.random.default_rng(3)
    solver = Lockstep(config, f'singular {config}')
    U, V = orthogonal(rng, 6), orthogonal(rng, 7)
    for t in range(40):
        s = np.array([2.0, 1.5, 1.0, 0.5, 0.1 * (1 - t / 20), 0.01 * max(1 - t / 10, 0.0)])
        s = np.abs(s)
        J = Built(U, s, V, 7).J
        x = rng.normal(size=6) * (0.1 if t % 9 else 10.0 ** rng.integers(-160, 150))
        solver.step(J, x if t % 11 else np.zeros(6))
        if t % 13 == 12:
            solver.step(np.zeros((6, 7)), x)
    solver.step(np.ones((3, 4)), np.ones(3))  # the task changed size: both reset
    solver.step(np.zeros((3, 4)), np.ones(3))


def test_reconfigure_matches_the_reference():
    """A change of settings mid-run keeps (or resets) the estimate as the reference does."""
    configs = [SolverConfig(), SolverConfig.paper(qdot_max=6.25), GRID[17], SolverConfig()]
    configs += [SolverConfig(formulation='pseudoinverse'), SolverConfig(directions=3)]
    solver = Lockstep(configs[0], 'reconfigure')
    traj = paper_cases(PUMA)[1]

    class Switching:
        subspace = None

        def step(self, J, x):
            if solver.k % 30 == 29:
                config = configs[(solver.k // 30) % len(configs)]
                solver.new.reconfigure(config)
                solver.ref.reconfigure(config)
            return solver.step(J, x)

    run(PUMA, traj, Switching(), cases.PUMA_KP)


def _assert_same_output(new, ref, where: str) -> None:
    assert_vector_close(new.qdot, ref.qdot, f'{where}: qdot')
    assert new.status == ref.status, f'{where}: status {new.status!r} != {ref.status!r}'
    assert np.array_equal(new.blocked, ref.blocked), f'{where}: blocked'
    assert close(new.velocity_scale, ref.velocity_scale), f'{where}: velocity_scale'
    assert new.blocked_names == ref.blocked_names
    assert (new.step is None) == (ref.step is None)
    if ref.step is not None:
        assert_same_step(new.step, ref.step, where)


CONTROLLER_CONFIGS = [
    ControllerConfig(),
    ControllerConfig(solver=SolverConfig(qdot_max=6.25, lambda_max=0.08)),
    ControllerConfig(solver=SolverConfig.paper(qdot_max=6.25), position_margin=0.1),
    ControllerConfig(solver=SolverConfig(formulation='pseudoinverse'), velocity_limit_scale=0.2),
    # 4 task axes on 6 joints: the posture objective (issue 18) would be on by default; the
    # frozen reference has none, and off the cycle must be exactly the reference's
    ControllerConfig(
        solver=SolverConfig(directions=3),
        task=TaskSpace(('vx', 'vy', 'vz', 'wz'), 0.5),
        posture=False,
    ),
]


@pytest.mark.parametrize('config', CONTROLLER_CONFIGS, ids=lambda c: f'{c.solver.formulation}')
@pytest.mark.parametrize('frame', ['base', 'tip'])
def test_controller_cycle_matches_the_reference_into_limits_and_singularities(config, frame):
    """
    Closed-loop teleop into the wrist singularity, the elbow's reach and the joint limits.

    The commands push joints into their position margins (blocking, re-solve, caps), above
    the velocity limits (uniform scaling) and through singular poses, with a late joint
    state (in-flight travel) part of the time.

    Cycles where the joint limits reached into the singular part (``limit_damping`` > 0:
    issue 16's limits inside the filter, a change of behaviour by design) are not compared;
    the joints move on the reference's speeds, so every other cycle still is.
    """
    new = TeleopController(PUMA, config)
    ref = reference_controller.TeleopController(PUMA, config)
    rng = np.random.default_rng(1)
    q = np.array([0.0, -0.6, 2.6, 0.0, 0.15, 0.0])
    period = 0.02
    twist = np.array([0.3, 0.0, 0.2, 0.0, 0.8, 0.4])
    fitted = 0
    for k in range(300):
        if k % 40 == 0:
            twist = rng.normal(size=6) * np.array([0.4, 0.4, 0.4, 1.5, 1.5, 1.5])
            if k == 120:
                twist[:] = 0.0
        age = 0.0 if k % 3 else 2.5 * period
        out_ref = ref.update(q, twist, frame, period, age)
        out_new = new.update(q, twist, frame, period, age)
        if out_new.limit_damping > 0.0:
            fitted += 1
        else:
            _assert_same_output(out_new, out_ref, f'controller step {k}')
        q = q + period * out_ref.qdot
        if k == 200:
            new.reset()
            ref.reset()
        if k == 250:
            changed = replace(config, position_margin=0.05, velocity_limit_scale=0.5)
            new.reconfigure(changed)
            ref.reconfigure(changed)
    assert fitted < 150, f'{fitted} of 300 cycles not compared'  # most cycles still are
