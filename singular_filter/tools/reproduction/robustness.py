"""
Robustness of the 2-link result: elbow branch, feedback gain and sampling phase varied.

    python -m singular_filter.tools.reproduction.robustness [--json]

Runs the library defaults (and the paper's filtered scheme beside them) on the 2-link square
for both elbow branches of the start, k_p in {0.05, 0.1, 0.2} and the samples shifted by
0, 1/4, 1/2 and 3/4 of an interval, and prints the window peak error, the error integral and
the number of intervals over the joint-speed bound of each run.
"""

import argparse
import json
import sys

from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.solver import Solver, SolverConfig
from singular_filter.tools.reproduction.cases import PLANAR_QDOT_MAX
from singular_filter.tools.reproduction.metrics import summarise
from singular_filter.tools.reproduction.simulate import run
from singular_filter.tools.reproduction.trajectories import planar_square

BRANCHES = (1.0, -1.0)
GAINS = (0.05, 0.1, 0.2)
PHASES = (0.0, 0.25, 0.5, 0.75)
METHODS = {
    'default': SolverConfig(qdot_max=PLANAR_QDOT_MAX),
    'filtered (paper)': SolverConfig.paper(qdot_max=PLANAR_QDOT_MAX),
}


def sweep(branches=BRANCHES, gains=GAINS, phases=PHASES, methods=None) -> list:
    """One row per (method, branch, k_p, phase): peak %, integral (cm), intervals over."""
    kin = ArmKinematics.from_builtin('planar_2link')
    rows = []
    for label, config in (methods or METHODS).items():
        for branch in branches:
            for kp in gains:
                for phase in phases:
                    traj = planar_square(elbow_sign=branch, phase=phase)
                    m = summarise(run(kin, traj, Solver(config), kp, label), config.qdot_max)
                    rows.append(
                        {
                            'method': label,
                            'elbow_sign': branch,
                            'kp': kp,
                            'phase': phase,
                            'peak_error_pct': m['peak_error_pct'],
                            'error_integral': m['error_integral'],
                            'bound_exceeded_intervals': m['bound_exceeded_intervals'],
                            'factorisations_per_cycle_mean': m['factorisations_per_cycle_mean'],
                        }
                    )
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1].strip())
    parser.add_argument('--json', action='store_true', help='print one JSON list instead')
    args = parser.parse_args(argv)
    rows = sweep()
    if args.json:
        json.dump(rows, sys.stdout, indent=1)
        sys.stdout.write('\n')
        return 0
    print(
        '| method | elbow | k_p | phase | peak err % | ∫err (cm) | intervals over bound | '
        'factorisations/cycle |'
    )
    print('|---|---|---|---|---|---|---|---|')
    for r in rows:
        print(
            f'| {r["method"]} | {r["elbow_sign"]:+.0f} | {r["kp"]:g} | {r["phase"]:g} | '
            f'{r["peak_error_pct"]:.2f} | {r["error_integral"]:.3g} | '
            f'{r["bound_exceeded_intervals"]} | {r["factorisations_per_cycle_mean"]:.3f} |'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
