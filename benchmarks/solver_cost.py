"""
Per-step cost of Jacobian + solver, for every formulation and baseline, on three arms.

Protocol: one smooth joint path per arm (home pose plus a sinusoid of 0.5 rad on each joint,
distinct frequencies, clipped to the limits), so the Jacobian changes every step as in a
control loop; a slowly rotating 6-D command. A step is ``kin.forward_and_jacobian(q_k)``
followed by ``stepper.step(J_k, ẋ_k)``, timed alone with ``time.perf_counter_ns``. Every
method gets a warm-up pass; then the path is walked `rounds` times in chunks of `CHUNK`
steps, every method running each chunk in turn, in an order rotated per chunk (so a slow
spell of the shared machine hits all methods alike), with the garbage collector disabled
during sampling. Reported: median and p99 [µs]; ratios of medians to the exact-SVD
implementation of the same law and to constant damping, from the same run.

``*_patched`` rows time a copy of singular_filter/core/solver.py built at run time with the
rewrites of `PATCHES` applied; the copy is not committed and solver.py itself is unchanged:
the proposed cheap speed-up, measured beside the original in the same interleaved run.

``python -m benchmarks.solver_cost [--samples N] [--rounds R]``
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from functools import lru_cache
import gc
import importlib.util
import math
import os
from pathlib import Path
import platform
import sys
import time
from typing import Callable

from benchmarks import robots
from benchmarks.baselines import KdlWdls, MoveItServoStyle, WdlsConfig
import numpy as np
from singular_filter.core import solver as solver_module
from singular_filter.core.solver import Solver, SolverConfig

#: λ_max [m/rad] and α of the paper's PUMA runs; θ̇_max = 1/(2λ_max) (eq. 10).
LAMBDA_MAX = 0.08
QDOT_MAX = 1.0 / (2.0 * LAMBDA_MAX)

METHODS = (
    'pseudoinverse',
    'constant',
    'variable',
    'variable_exact',
    'filtered',
    'filtered_exact',
    'filtered_patched',
    'constant_patched',
    'moveit_style',
    'kdl_wdls',
)
EXACT_OF = {
    'variable': 'variable_exact',
    'filtered': 'filtered_exact',
    'filtered_patched': 'filtered_exact',
}


@dataclass(frozen=True)
class CostRow:
    """Timing of one method on one arm: per-step median and p99 [µs] and sample count."""

    robot: str
    method: str
    median_us: float
    p99_us: float
    samples: int


def joint_path(kin, q_home: np.ndarray, samples: int, amplitude: float = 0.5) -> np.ndarray:
    """(samples, n) smooth joint path: home + amplitude·sin(2π f_i t), clipped to limits."""
    n = kin.n
    t = np.arange(samples) / samples
    freq = 1.0 + np.arange(n) * 0.37
    q = q_home + amplitude * np.sin(2 * math.pi * np.outer(t, freq) + np.arange(n))
    return np.clip(q, kin.lower + 1e-3, kin.upper - 1e-3)


def commands(samples: int, m: int = 6) -> np.ndarray:
    """(samples, m) slowly rotating command of norm 0.1 (task units per step)."""
    t = np.arange(samples)[:, None] * 2e-3
    phase = np.arange(m)[None, :]
    x = np.sin(t * (1.0 + 0.3 * phase) + phase)
    return 0.1 * x / np.linalg.norm(x, axis=1, keepdims=True)


#: The proposed speed-up: (text in solver.py, replacement, reason). Both are exact rewrites
#: of the same arithmetic. (An earlier list here, norm(v) -> sqrt(v·v), ndarray.all() and a
#: preallocated right-hand side, has since been applied to solver.py by its owner.)
PATCHES = (
    (
        'A.flat[::m + 1] += lam * lam',
        'A.reshape(-1)[::m + 1] += lam * lam',
        'a strided view of the diagonal instead of a flatiter',
    ),
    ('np.outer(u, u)', '(u[:, None] * u)', "broadcast product instead of np.outer's generic path"),
)


@lru_cache(maxsize=1)
def patched_solver_module():
    """A copy of singular_filter.core.solver with `PATCHES` applied (see module docstring)."""
    src = Path(solver_module.__file__).read_text()
    src = src.replace('from .', 'from singular_filter.')
    for old, new, _ in PATCHES:
        if old not in src:
            raise RuntimeError(f'solver.py no longer contains {old!r}: update PATCHES')
        src = src.replace(old, new)
    name = 'singular_filter_solver_patched'
    spec = importlib.util.spec_from_loader(name, loader=None)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses look their module up there
    exec(compile(src, '<solver.py patched copy>', 'exec'), mod.__dict__)
    return mod


def make_stepper(method: str, kin) -> Callable:
    """A fresh stepper for `method`; MoveIt's direction test recomputes J at a perturbed q."""
    if method == 'moveit_style':
        return MoveItServoStyle(kin.jacobian, speed_bound=QDOT_MAX)
    if method == 'kdl_wdls':
        return KdlWdls(WdlsConfig.from_qdot_max(QDOT_MAX))
    if method.endswith('_patched'):
        mod = patched_solver_module()
        form = method.replace('_patched', '')
        return mod.Solver(
            mod.SolverConfig(
                formulation=form,
                qdot_max=QDOT_MAX,
                lambda_max=LAMBDA_MAX,
                alpha_law='constant',
                alpha_max=0.01,
            )
        )
    return Solver(
        SolverConfig(
            formulation=method,
            qdot_max=QDOT_MAX,
            lambda_max=LAMBDA_MAX,
            alpha_law='constant',
            alpha_max=0.01,
        )
    )


CHUNK = 200  # steps per method before the next method runs


def _time_steps(kin, stepper, qs, xs, out: list) -> None:
    """
    Time Jacobian + step over (qs, xs); appends per-step nanoseconds to `out`.

    A stepper of None times the Jacobian alone.
    """
    observe = getattr(stepper, 'observe', None)
    step = None if stepper is None else stepper.step
    clock = time.perf_counter_ns
    fj = kin.forward_and_jacobian
    for q, x in zip(qs, xs):
        t0 = clock()
        if observe is not None:
            observe(q)
        J = fj(q)[2]
        if step is not None:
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
        xs = commands(samples)
        steppers = {'jacobian': None, **{m: make_stepper(m, kin) for m in methods}}
        times: dict[str, list] = {m: [] for m in steppers}
        for m, st in steppers.items():  # warm-up: first-step SVD initialisation, caches
            _time_steps(kin, st, qs[:CHUNK], xs[:CHUNK], [])
        order = list(steppers)
        gc.collect()
        gc.disable()
        try:
            for r in range(rounds):
                for c, start in enumerate(range(0, samples, CHUNK)):
                    sl = slice(start, start + CHUNK)
                    k = (c + r) % len(order)
                    for m in order[k:] + order[:k]:
                        _time_steps(kin, steppers[m], qs[sl], xs[sl], times[m])
        finally:
            gc.enable()
        for m, t in times.items():
            a = np.asarray(t) / 1e3
            rows.append(CostRow(name, m, float(np.median(a)), float(np.percentile(a, 99)), len(a)))
    return rows


def patched_deviation(name: str = 'puma560', samples: int = 2000) -> dict[str, float]:
    """Max |θ̇_patched − θ̇_original| [rad/step] along the benchmark path, per formulation."""
    kin = robots.load(name)
    qs, xs = joint_path(kin, robots.home(name), samples), commands(samples)
    out = {}
    for form in ('constant', 'filtered'):
        a, b = make_stepper(form, kin), make_stepper(form + '_patched', kin)
        worst = 0.0
        for q, x in zip(qs, xs):
            J = kin.jacobian(q)
            worst = max(worst, float(np.max(np.abs(a.step(J, x).qdot - b.step(J, x).qdot))))
        out[form] = worst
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
    """Markdown table: per arm and method, median/p99 and the two ratios."""
    by = {(r.robot, r.method): r for r in rows}
    lines = [
        '| arm | method | median µs | p99 µs | / exact-SVD same law | / constant |',
        '|---|---|---:|---:|---:|---:|',
    ]
    for r in rows:
        exact = by.get((r.robot, EXACT_OF.get(r.method, '')))
        const = by.get((r.robot, 'constant'))
        ratio_exact = f'{r.median_us / exact.median_us:.2f}' if exact else ''
        ratio_const = (
            f'{r.median_us / const.median_us:.2f}' if const and r.method != 'jacobian' else ''
        )
        lines.append(
            f'| {r.robot} | {r.method} | {r.median_us:.1f} | {r.p99_us:.1f} | '
            f'{ratio_exact} | {ratio_const} |'
        )
    return '\n'.join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--samples', type=int, default=4000)
    ap.add_argument('--rounds', type=int, default=5)
    args = ap.parse_args(argv)
    print(machine_note())
    print(table(measure(samples=args.samples, rounds=args.rounds)))
    print('patched copy, max |dqdot| vs original:', patched_deviation())
    return 0


if __name__ == '__main__':
    sys.exit(main())
