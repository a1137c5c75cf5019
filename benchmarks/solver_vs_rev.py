"""
Before/after timing of singular_filter/core/solver.py against the same file at a git revision.

Both versions run in one process on the same PUMA path, interleaved round by round with the
garbage collector off, so a claimed speed-up is a ratio measured in one run. "after" runs the
old defaults' scheme (`SolverConfig.paper`), so the ratio compares the same arithmetic; the
library's current defaults are timed beside it:

    python -m benchmarks.solver_vs_rev --rev <commit>
"""

import argparse
import gc
import importlib.util
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np
from singular_filter.core import solver as current
from singular_filter.core.kinematics import ArmKinematics


def load_revision(rev: str):
    """Import solver.py as it was at `rev` (relative imports made absolute)."""
    for where in ('singular_filter/core/solver.py', 'singular_filter/solver.py'):  # new, old
        proc = subprocess.run(['git', 'show', f'{rev}:{where}'], capture_output=True, text=True)
        if proc.returncode == 0:
            break
    proc.check_returncode()
    src = proc.stdout.replace('from .', 'from singular_filter.core.')
    path = Path(tempfile.mkdtemp()) / 'solver_at_rev.py'
    path.write_text(src)
    spec = importlib.util.spec_from_file_location('solver_at_rev', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--rev', required=True, help='git revision to compare against')
    ap.add_argument('--rounds', type=int, default=20)
    args = ap.parse_args(argv)
    old = load_revision(args.rev)
    kin = ArmKinematics.from_builtin('puma560')
    q0 = np.array([0.1, -0.7, 2.4, 0.2, 0.3, 0.1])
    Js = [kin.jacobian(q0 + 0.3 * np.sin(0.01 * i * np.arange(1, 7))) for i in range(500)]
    x = np.array([0.01, 0.02, 0.0, 0.0, 0.1, 0.0])
    print(f'PUMA, {len(Js)} configurations x {args.rounds} rounds; median per step [µs]')
    for form in ('constant', 'variable', 'filtered'):
        # like with like: the old defaults were the paper's scheme, SolverConfig.paper now
        solvers = {
            'before': old.Solver(old.SolverConfig(formulation=form, qdot_max=6.25)),
            'after': current.Solver(current.SolverConfig.paper(formulation=form, qdot_max=6.25)),
            'defaults': current.Solver(current.SolverConfig(formulation=form, qdot_max=6.25)),
        }
        times = {name: [] for name in solvers}
        gc.disable()
        try:
            for rnd in range(args.rounds):
                order = list(solvers.items())
                for name, solver in order if rnd % 2 == 0 else order[::-1]:
                    for J in Js:
                        t = time.perf_counter_ns()
                        solver.step(J, x)
                        times[name].append(time.perf_counter_ns() - t)
        finally:
            gc.enable()
        before, after, defaults = (
            float(np.median(times[n])) / 1e3 for n in ('before', 'after', 'defaults')
        )
        print(
            f'{form:10s} before {before:6.1f}  after {after:6.1f}  ratio {before / after:.2f}'
            f'  (after, library defaults: {defaults:6.1f})'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
