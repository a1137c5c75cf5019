"""
Per-step cost of the solver, for every formulation and baseline, on three arms.

Protocol: one smooth joint path per arm (home pose plus a sinusoid of 0.5 rad on each joint,
distinct frequencies, clipped to the limits), so the Jacobian changes every step as in a
control loop; a slowly rotating 6-D command. The Jacobians are computed once, beforehand, so
a timed step is ``stepper.step(J_k, ẋ_k)`` alone (``jacobian`` times Pinocchio's
``forward_and_jacobian`` for comparison), timed with ``time.perf_counter_ns``. Every method
gets a warm-up pass; then the path is walked `rounds` times in chunks of `CHUNK` steps, every
method running each chunk in turn, in an order rotated per chunk (so a slow spell of the
shared machine hits all methods alike), with the garbage collector disabled during sampling.
Reported: median and p99 [µs]; the ratio of medians to the floor and to constant damping,
from the same run.

``floor`` is `FloorFilter`: the filtered step (eq. 27, one direction, eq. 25 and 14) written
with raw LAPACK calls (dpotrf, dpotrs), no input checks and no diagnostics: what one
filtered step costs in Python at the least. ``default`` is ``Solver(SolverConfig(...))`` with
only the bound set (k = 2 by default), ``default_k1`` and ``default_k3`` the same with k = 1
and 3, ``paper`` the paper's PUMA scheme (`SolverConfig.paper`, α = 0.01). ``default_flat`` is
`FlatDefault`, the default algorithm written as one flat method without the library's checks,
fallbacks and result record: the difference to ``default`` is the price of that structure,
the difference to ``floor`` that of the algorithm (budget law, Ritz update, σ_o, residual).
``default_trusted`` is the same solver through `Solver.step_trusted` (no input checks: the
controller's cycle has checked them), ``default_before`` the frozen copy of the solver from
before issue 15 (test/reference_solver.py): the before/after ratio comes from the same run.

The controller cycle (`TeleopController.update`, kinematics included, as the node calls it:
base-frame twist, checked on arrival, a fresh joint state, no joint near a limit) is timed the
same way against the frozen copy of the cycle (test/reference_controller.py) on the PUMA,
with the node's derived defaults. Beside the times: the numpy/LAPACK calls and the array
allocations of one steady-state call (`benchmarks.numpy_counts`).

``python -m benchmarks.solver_cost [--samples N] [--rounds R] [--robots puma560,ur5,panda]``
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import gc
import math
import os
from pathlib import Path
import platform
import sys
import time
from typing import Callable

from benchmarks.harness import median_p99, test_helper
from benchmarks.numpy_counts import count
import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs
from singular_filter.core.controller import ControllerConfig, TeleopController
from singular_filter.core.damping import budget_damping
from singular_filter.core.presets import derive_arm_defaults
from singular_filter.core.solver import Solver, SolverConfig
from singular_filter.core.subspace import ritz_update

robots = test_helper('robots')  # the benchmark arms (test/robots.py)

#: λ_max [m/rad] and α of the paper's PUMA runs; θ̇_max = 1/(2λ_max) (eq. 10).
LAMBDA_MAX = 0.08
QDOT_MAX = 1.0 / (2.0 * LAMBDA_MAX)

METHODS = (
    'floor',
    'default_flat',
    'default',
    'default_trusted',
    'default_before',
    'default_k1',
    'default_k3',
    'paper',
    'pseudoinverse',
    'constant',
    'variable',
    'filtered_exact',
    'moveit_style',
    'kdl_wdls',
)


@dataclass(frozen=True)
class CostRow:
    """Timing of one method on one arm: median, p99 [µs], samples, factorisations per step."""

    robot: str
    method: str
    median_us: float
    p99_us: float
    samples: int
    factorisations: float = math.nan


def joint_path(kin, q_home: np.ndarray, samples: int, amplitude: float = 0.5) -> np.ndarray:
    """Return a (samples, n) smooth path: home + amplitude·sin(2π f_i t), within limits."""
    n = kin.n
    t = np.arange(samples) / samples
    freq = 1.0 + np.arange(n) * 0.37
    q = q_home + amplitude * np.sin(2 * math.pi * np.outer(t, freq) + np.arange(n))
    return np.clip(q, kin.lower + 1e-3, kin.upper - 1e-3)


def commands(samples: int, m: int = 6) -> np.ndarray:
    """Return a (samples, m) slowly rotating command of norm 0.1 (task units per step)."""
    t = np.arange(samples)[:, None] * 2e-3
    phase = np.arange(m)[None, :]
    x = np.sin(t * (1.0 + 0.3 * phase) + phase)
    return 0.1 * x / np.linalg.norm(x, axis=1, keepdims=True)


class FloorFilter:
    """
    The least a filtered step costs in Python: eq. 27 with one direction, raw LAPACK.

    Per step: J Jᵀ, the α² û ûᵀ update, dpotrf, dpotrs on [ẋ, û], θ̇ = Jᵀz, eq. 25 for σ̂,
    eq. 26 for û and eq. 14 for the next α. No input checks, no λ law, no diagnostics, no
    result record: a floor to measure the library's step against, not a usable solver.
    """

    def __init__(self, qdot_max: float) -> None:
        self.qdot_max = qdot_max
        self.cap = 1.0 / (2.0 * qdot_max)
        self.u = None

    def step(self, J, x):
        if self.u is None:
            U, s, _ = np.linalg.svd(J)
            self.u, self.sigma, self.alpha = U[:, -1].copy(), float(s[-1]), 0.0
        m = J.shape[0]
        A = J @ J.T
        u, alpha = self.u, self.alpha
        A += (alpha * alpha) * (u[:, None] * u)
        c, _ = dpotrf(A, lower=0, clean=0, overwrite_a=1)
        rhs = np.empty((m, 2))
        rhs[:, 0], rhs[:, 1] = x, u
        Z, _ = dpotrs(c, rhs, lower=0, overwrite_b=1)
        w = Z[:, 1]
        norm = math.sqrt(float(w @ w))
        self.u = w / norm
        sigma = math.sqrt(max(1.0 / norm - alpha * alpha, 0.0))
        q = self.qdot_max
        self.alpha = (
            0.0
            if sigma * q >= 1.0
            else (math.sqrt(sigma / q - sigma * sigma) if 2.0 * sigma * q >= 1.0 else self.cap)
        )
        return J.T @ Z[:, 0]


class FlatDefault:
    """
    The default algorithm flattened into one method: where the library's step spends its time.

    Budget law (water-filled, 99 % of the bound), k = 2 Ritz update, σ_o, the guard's check
    and the tracking error, as `Solver(SolverConfig(...))` computes them in the steady state,
    but with no input checks, no fallback or re-factorisation, no result record and no
    function boundaries. Its θ̇ equals the library's along the benchmark path (`flat_deviation`).
    """

    def __init__(self, qdot_max: float, lambda_max: float) -> None:
        self.qdot_max, self.lambda_max = qdot_max, lambda_max
        self.U = None

    def step(self, J, x):
        if self.U is None:
            U, s, _ = np.linalg.svd(J, full_matrices=False)
            self.U, self.sig = U[:, ::-1][:, :2].copy(), s[::-1][:2].copy()
            c = U[:, :-2].T @ x
            self.sigma_o = math.sqrt(c @ c) / math.sqrt((c / s[:-2]) @ (c / s[:-2]))
        U, m = self.U, J.shape[0]
        x_norm = math.sqrt(x @ x)
        s = U.T @ x
        xo = x - U @ s
        xo_norm = math.sqrt(xo @ xo)
        s0, s1 = s.tolist()
        sizes = [abs(s0), abs(s1), xo_norm]
        sig = self.sig.tolist() + [self.sigma_o]
        budget = (0.99 * self.qdot_max * x_norm) ** 2
        open_ = [j for j in range(3) if sizes[j] > 1e-12 * x_norm]
        beta = math.inf
        while open_:
            beta = math.sqrt(max(budget, 0.0) / sum(sizes[j] ** 2 for j in open_))
            fits = [j for j in open_ if beta * sig[j] >= 1.0]
            if not fits:
                break
            for j in fits:
                budget -= (sizes[j] / sig[j]) ** 2
                open_.remove(j)
        d = [0.0, 0.0, 0.0]
        for j in open_:
            d[j] = budget_damping(sig[j], beta, self.lambda_max)
        lam = d[2]
        alphas = [min(math.sqrt(max(d[i] ** 2 - lam * lam, 0.0)), self.lambda_max) for i in (0, 1)]
        JJt = J @ J.T
        A = JJt.copy()
        if lam > 0.0:
            A.flat[:: m + 1] += lam * lam
        if alphas[0] or alphas[1]:
            Ua = U * np.array(alphas)
            A += Ua @ Ua.T
        c, _ = dpotrf(A, lower=0, clean=0, overwrite_a=1)
        rhs = np.empty((m, 3))
        rhs[:, 0], rhs[:, 1:] = x, U
        Z, _ = dpotrs(c, rhs, lower=0, overwrite_b=1)
        z, W = Z[:, 0], Z[:, 1:]
        self.U, self.sig = ritz_update(JJt, W)
        zo = z - W @ s
        so_sq = xo_norm / math.sqrt(zo @ zo) - lam * lam
        self.sigma_o = max(math.sqrt(max(so_sq, 0.0)), float(self.sig[-1]))
        qdot = J.T @ z
        self.over = math.sqrt(qdot @ qdot) > self.qdot_max * x_norm * (1 + 1e-9)
        r = x - J @ qdot
        self.error = math.sqrt(r @ r) / x_norm
        return qdot


def flat_deviation(name: str = 'ur5', samples: int = 1000) -> float:
    """Return max |θ̇_flat − θ̇_default| [rad/s] along the benchmark path (0 up to round-off)."""
    kin = robots.load(name)
    qs, xs = joint_path(kin, robots.home(name), samples), commands(samples)
    flat, lib = make_stepper('default_flat', kin), make_stepper('default', kin)
    worst = 0.0
    for q, x in zip(qs, xs):
        J = kin.forward_and_jacobian(q)[2]
        worst = max(worst, float(np.max(np.abs(flat.step(J, x) - lib.step(J, x).qdot))))
    return worst


def frozen():
    """Return the frozen references (reference_solver, reference_controller) from test/."""
    return test_helper('reference_solver'), test_helper('reference_controller')


class TrustedStep:
    """`Solver.step_trusted` as a stepper: ‖ẋ‖ computed in the timed call, nothing checked."""

    def __init__(self, solver: Solver) -> None:
        self.solver = solver

    def step(self, J, x):
        return self.solver.step_trusted(J, x, math.sqrt(float(x @ x)))

    @property
    def factorisations(self) -> int:
        return self.solver.factorisations

    @property
    def steps(self) -> int:
        return self.solver.steps


def make_stepper(method: str, kin) -> Callable:
    """Return a fresh stepper for `method` (MoveIt-style recomputes J at a perturbed q)."""
    if method == 'default_before':
        reference = frozen()[0]
        return reference.Solver(
            reference.SolverConfig(qdot_max=QDOT_MAX, lambda_max=LAMBDA_MAX)
        )
    if method == 'default_trusted':
        return TrustedStep(make_stepper('default', kin))
    if method == 'moveit_style':
        return test_helper('baselines').MoveItServoStyle(kin.jacobian, speed_bound=QDOT_MAX)
    if method == 'kdl_wdls':
        baselines = test_helper('baselines')
        return baselines.KdlWdls(baselines.WdlsConfig.from_qdot_max(QDOT_MAX))
    if method == 'floor':
        return FloorFilter(QDOT_MAX)
    if method == 'default_flat':
        return FlatDefault(QDOT_MAX, LAMBDA_MAX)
    bound = {'qdot_max': QDOT_MAX, 'lambda_max': LAMBDA_MAX}
    if method == 'default':
        return Solver(SolverConfig(**bound))
    if method.startswith('default_k'):
        return Solver(SolverConfig(directions=int(method[-1]), **bound))
    if method == 'paper':
        return Solver(SolverConfig.paper(alpha_law='constant', alpha_max=0.01, **bound))
    return Solver(SolverConfig(formulation=method, **bound))


CHUNK = 200  # steps per method before the next method runs


def _time_steps(kin, stepper, qs, Js, xs, out: list) -> None:
    """
    Time the steps over (Js, xs); appends per-step nanoseconds to `out`.

    A stepper of None times Pinocchio's forward_and_jacobian at qs instead.
    """
    clock = time.perf_counter_ns
    if stepper is None:
        fj = kin.forward_and_jacobian
        for q in qs:
            t0 = clock()
            fj(q)
            out.append(clock() - t0)
        return
    observe = getattr(stepper, 'observe', None)
    step = stepper.step
    for q, J, x in zip(qs, Js, xs):
        if observe is not None:
            observe(q)  # MoveIt-style: its own Jacobian at a perturbed q, outside the timing
        t0 = clock()
        step(J, x)
        out.append(clock() - t0)


def measure(
    robot_names=('puma560', 'ur5', 'panda'), samples: int = 4000, rounds: int = 5, methods=METHODS
) -> list[CostRow]:
    """Median/p99 per step of every method (and the Jacobian alone) on every arm."""
    rows = []
    for name in robot_names:
        kin = robots.load(name)
        qs = joint_path(kin, robots.home(name), samples)
        Js = [kin.forward_and_jacobian(q)[2].copy() for q in qs]
        xs = commands(samples)
        steppers = {'jacobian': None, **{m: make_stepper(m, kin) for m in methods}}
        times: dict[str, list] = {m: [] for m in steppers}
        for m, st in steppers.items():  # warm-up: first-step SVD initialisation, caches
            _time_steps(kin, st, qs[:CHUNK], Js[:CHUNK], xs[:CHUNK], [])
        order = list(steppers)
        gc.collect()
        gc.disable()
        try:
            for r in range(rounds):
                for c, start in enumerate(range(0, samples, CHUNK)):
                    sl = slice(start, start + CHUNK)
                    k = (c + r) % len(order)
                    for m in order[k:] + order[:k]:
                        _time_steps(kin, steppers[m], qs[sl], Js[sl], xs[sl], times[m])
        finally:
            gc.enable()
        for m, t in times.items():
            a = np.asarray(t) / 1e3
            st = steppers[m]
            per_step = st.factorisations / st.steps if hasattr(st, 'factorisations') else math.nan
            rows.append(
                CostRow(
                    name, m, *median_p99(a), len(a), per_step
                )
            )
    return rows


def cycle_setup(name: str = 'puma560', samples: int = 4000):
    """
    Return (kinematics, ControllerConfig, joint path, twists, period) of the cycle benchmark.

    The node's derived defaults for the arm (presets), 250 Hz, base-frame twists of 5 cm/s and
    0.1 rad/s slowly rotating, along the benchmark path kept 0.2 rad inside every limit.
    """
    kin = robots.load(name)
    arm = derive_arm_defaults(kin)
    axes = ('vx', 'vy', 'vz', 'wx', 'wy', 'wz')
    config = ControllerConfig(solver=arm.solver_config(), task=arm.task(axes))
    qs = joint_path(kin, robots.home(name), samples, amplitude=0.3)
    qs = np.clip(qs, kin.lower + 0.2, kin.upper - 0.2)
    x = commands(samples)
    twists = np.hstack((0.5 * x[:, :3], 1.0 * x[:, 3:]))
    return kin, config, qs, twists, 1.0 / 250.0


def measure_cycle(name: str = 'puma560', samples: int = 4000, rounds: int = 5) -> list[CostRow]:
    """Median/p99 of the whole controller cycle, now and before (frozen), interleaved."""
    kin, config, qs, twists, period = cycle_setup(name, samples)
    before = frozen()[1].TeleopController(kin, config)
    cycles = {'cycle': TeleopController(kin, config), 'cycle_before': before}
    times: dict[str, list] = {m: [] for m in cycles}
    clock = time.perf_counter_ns

    def walk(ctl, sl, out):
        update = ctl.update
        for q, tw in zip(qs[sl], twists[sl]):
            t0 = clock()
            update(q, tw, 'base', period, 0.0, twist_checked=True)
            out.append(clock() - t0)

    for ctl in cycles.values():
        walk(ctl, slice(0, CHUNK), [])
    order = list(cycles)
    gc.collect()
    gc.disable()
    try:
        for r in range(rounds):
            for c, start in enumerate(range(0, samples, CHUNK)):
                k = (c + r) % len(order)
                for m in order[k:] + order[:k]:
                    walk(cycles[m], slice(start, start + CHUNK), times[m])
    finally:
        gc.enable()
    rows = []
    for m, t in times.items():
        a = np.asarray(t) / 1e3
        rows.append(CostRow(name, m, *median_p99(a), len(a)))
    return rows


def steady_state_counts(name: str = 'puma560') -> dict:
    """Return {method: Counts} of one steady-state call (after 300 warm-up steps)."""
    kin = robots.load(name)
    qs = joint_path(kin, robots.home(name), 400)
    Js = [kin.forward_and_jacobian(q)[2].copy() for q in qs]
    xs = commands(400)
    out = {}
    for method in ('floor', 'default_flat', 'default', 'default_trusted', 'default_before'):
        st = make_stepper(method, kin)
        for J, x in zip(Js[:300], xs[:300]):
            st.step(J, x)
        out[method] = count(lambda: st.step(Js[300], xs[300]))
    kin, config, qs, twists, period = cycle_setup(name, 400)
    for method, ctl in (
        ('cycle', TeleopController(kin, config)),
        ('cycle_before', frozen()[1].TeleopController(kin, config)),
    ):
        for q, tw in zip(qs[:300], twists[:300]):
            ctl.update(q, tw, 'base', period, 0.0, twist_checked=True)
        out[method] = count(
            lambda: ctl.update(qs[300], twists[300], 'base', period, 0.0, twist_checked=True)
        )
    return out


def piece_costs(name: str = 'puma560', repeats: int = 3000) -> dict:
    """
    Return {piece: median µs} of the default step's pieces, each called alone on one input.

    The pieces are built from their public classes (the composition `Solver` makes for the
    default settings), warmed along the benchmark path; each is then called `repeats` times
    on the same steady-state input, and the whole trusted step likewise, for comparison:
    what the sum of the pieces leaves out of the whole is the glue between them (calls,
    records, scalar reads).
    """
    from singular_filter.core.damping_choice import BudgetGains, lambda_law
    from singular_filter.core.solver import CholeskySolve
    from singular_filter.core.subspace import norm, ritz_update

    kin = robots.load(name)
    qs, xs = joint_path(kin, robots.home(name), 400), commands(400)
    Js = [kin.forward_and_jacobian(q)[2].copy() for q in qs]
    config = SolverConfig(qdot_max=QDOT_MAX, lambda_max=LAMBDA_MAX)
    solver = Solver(config)
    for J, x in zip(Js[:300], xs[:300]):
        solver.step(J, x)
    J, x = Js[300], xs[300]
    x_norm = math.sqrt(x.dot(x))
    est = solver._estimate  # the warmed estimate the pieces read (not changed below)
    gains, chol = BudgetGains(config, lambda_law(config)), CholeskySolve()
    JJt, U = J.dot(J.T), est.U
    s = x.dot(U)
    xo_norm = norm(x - U.dot(s))
    damping = gains.choose(est, x_norm, s, xo_norm)
    z, W = (a.copy() for a in chol.solve(JJt, x, U, damping, True))
    pieces = {
        'J Jᵀ': lambda: J.dot(J.T),
        'command split Ûᵀẋ, ‖ẋ_o‖': lambda: norm(x - U.dot(x.dot(U))),
        'damping choice (budget law)': lambda: gains.choose(est, x_norm, s, xo_norm),
        'Cholesky: fill, dpotrf, dpotrs, finite check': lambda: chol.solve(
            JJt, x, U, damping, True
        ),
        'Ritz update, k = 2': lambda: ritz_update(JJt, W),
        'σ_o: ‖z − W s‖': lambda: norm(z - W.dot(s)),
        'θ̇ = Jᵀz, ‖θ̇‖': lambda: norm(z.dot(J)),
        'residual ‖ẋ − Jθ̇‖': lambda: norm(x - J.dot(z.dot(J))),
    }
    twin = Solver(config)
    for J2, x2 in zip(Js[:300], xs[:300]):
        twin.step(J2, x2)
    pieces['whole trusted step'] = lambda: twin.step_trusted(J, x, x_norm)
    clock = time.perf_counter_ns
    out = {}
    gc.disable()
    try:
        for label, fn in pieces.items():
            ts = []
            for _ in range(repeats):
                t0 = clock()
                fn()
                ts.append(clock() - t0)
            out[label] = float(np.median(ts)) / 1e3
    finally:
        gc.enable()
    return out


def machine_note() -> str:
    """Machine facts the figures depend on (cores, CPU, BLAS environment)."""
    cpu = 'unknown'
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    env = {
        k: os.environ.get(k, 'unset')
        for k in ('OPENBLAS_CORETYPE', 'OPENBLAS_L2_SIZE', 'OMP_NUM_THREADS')
    }
    return (
        f'{os.cpu_count()} cores, {cpu}; Python {platform.python_version()}, '
        f'numpy {np.__version__}; ' + ', '.join(f'{k}={v}' for k, v in env.items())
    )


def table(rows: list[CostRow]) -> str:
    """Markdown table: per arm and method, median/p99, factorisations per step, ratios."""
    by = {(r.robot, r.method): r for r in rows}
    lines = [
        '| arm | method | median µs | p99 µs | factorisations/step | / floor | / constant |',
        '|---|---|---:|---:|---:|---:|---:|',
    ]
    for r in rows:
        floor, const = by.get((r.robot, 'floor')), by.get((r.robot, 'constant'))
        solver_row = r.method != 'jacobian' and not r.method.startswith('cycle')
        ratio_floor = f'{r.median_us / floor.median_us:.2f}' if floor and solver_row else ''
        ratio_const = f'{r.median_us / const.median_us:.2f}' if const and solver_row else ''
        f = '' if math.isnan(r.factorisations) else f'{r.factorisations:.3f}'
        lines.append(
            f'| {r.robot} | {r.method} | {r.median_us:.1f} | {r.p99_us:.1f} | {f} | '
            f'{ratio_floor} | {ratio_const} |'
        )
    return '\n'.join(lines)


def counts_table(counts: dict, rows: list[CostRow], robot: str = 'puma560') -> str:
    """
    Markdown table: median µs, numpy calls and array allocations of one steady-state call.

    "numpy calls" are the numpy/scipy functions and methods the profiler sees (``a.dot(b)``
    is one, ``a @ b`` is not: see `benchmarks.numpy_counts`); allocations count every new
    array buffer, operators' results included, and are the figure to compare.
    """
    by = {r.method: r.median_us for r in rows if r.robot == robot}
    lines = [
        f'| {robot}: one steady-state call | median µs | numpy function calls '
        '| array allocations | peak extra B |',
        '|---|---:|---:|---:|---:|',
    ]
    for method, c in counts.items():
        t = by.get(method)
        median = f'{t:.1f}' if t else ''
        lines.append(
            f'| {method} | {median} | {c.calls} | {c.allocations} | {c.peak_bytes} |'
        )
    return '\n'.join(lines)


def target_ratios(rows: list[CostRow]) -> str:
    """Return issue 15's ratios per arm, each from medians of this one run."""
    by = {(r.robot, r.method): r.median_us for r in rows}
    out = []
    for robot in dict.fromkeys(r.robot for r in rows):
        g = {m: by.get((robot, m)) for m in (
            'default', 'default_trusted', 'default_before', 'default_flat', 'floor',
            'cycle', 'cycle_before',
        )}
        parts = []
        for num, den in (
            ('default', 'default_flat'),
            ('default_trusted', 'default_flat'),
            ('default', 'floor'),
            ('default_trusted', 'floor'),
            ('default', 'default_before'),
            ('cycle', 'cycle_before'),
        ):
            if g[num] and g[den]:
                parts.append(f'{num}/{den} = {g[num] / g[den]:.2f}')
        if parts:
            out.append(f'{robot}: ' + ', '.join(parts))
    return '\n'.join(out)


def ratios(rows: list[CostRow]) -> str:
    """Return the two cost ratios per arm: default / floor (≤ 2), k = 2 / k = 1 (≤ 1.25)."""
    by = {(r.robot, r.method): r.median_us for r in rows}
    out = []
    for robot in dict.fromkeys(r.robot for r in rows):
        d, f, k1, flat = (
            by.get((robot, m)) for m in ('default', 'floor', 'default_k1', 'default_flat')
        )
        if d and f and k1:
            line = f'{robot}: default/floor = {d / f:.2f}, k=2/k=1 = {d / k1:.2f}'
            if flat:
                line += f', default_flat/floor = {flat / f:.2f}'
            out.append(line)
    return '; '.join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--samples', type=int, default=4000)
    ap.add_argument('--rounds', type=int, default=5)
    ap.add_argument('--robots', default='puma560,ur5,panda')
    ap.add_argument(
        '--pieces', action='store_true', help="only the default step's pieces, on the PUMA"
    )
    args = ap.parse_args(argv)
    print(machine_note())
    if args.pieces:
        costs = piece_costs()
        for label, us in costs.items():
            print(f'{label:48s} {us:6.1f} µs')
        whole = costs.pop('whole trusted step')
        print(f'{"sum of the pieces":48s} {sum(costs.values()):6.1f} µs (whole: {whole:.1f} µs)')
        return 0
    robots_ = tuple(args.robots.split(','))
    rows = measure(robots_, samples=args.samples, rounds=args.rounds)
    if 'puma560' in robots_:
        rows += measure_cycle('puma560', samples=args.samples, rounds=args.rounds)
    print(table(rows))
    print(ratios(rows))
    print(target_ratios(rows))
    if 'puma560' in robots_:
        print(counts_table(steady_state_counts('puma560'), rows))
    print(f'default_flat vs default, max |Δθ̇| along the UR5 path: {flat_deviation():.3g} rad/s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
