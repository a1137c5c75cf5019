"""
Run every benchmark and write REPORT.md plus PNG figures.

    python -m benchmarks.run_all --output results/bench [--quick] [--no-node-loop]

The default run is the reported one (about 2.5 min on the 2-core machine: solver cost ~25 s,
tracking ~6 s, posture ~11 s, node loop ~2 min). ``--quick`` shrinks the sample counts and the
node-loop window for a smoke test; its figures are not the reported ones.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import shlex
import sys
import time

from benchmarks import command_limits, node_loop, posture, report, solver_cost, tracking


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description='Run all singular_filter benchmarks.')
    ap.add_argument('--output', type=Path, default=Path('results/bench'))
    ap.add_argument('--quick', action='store_true', help='smoke test: fewer samples')
    ap.add_argument('--no-node-loop', action='store_true', help='skip the ROS node loop')
    args = ap.parse_args(argv)
    out = args.output
    out.mkdir(parents=True, exist_ok=True)
    command = 'python -m benchmarks.run_all ' + ' '.join(
        shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:])
    )
    timings, figures = {}, []
    start = time.monotonic()
    load_before = os.getloadavg()

    t = time.monotonic()
    samples, rounds = (1000, 2) if args.quick else (4000, 5)
    cost_rows = solver_cost.measure(samples=samples, rounds=rounds)
    report.cost_figure(cost_rows, out / 'solver_cost.png')
    timings['solver cost'] = time.monotonic() - t
    print(solver_cost.machine_note())
    print(solver_cost.table(cost_rows), flush=True)

    t = time.monotonic()
    track_rows, sims = tracking.run_all()
    for case, (case_sims, _kin, setting, ref) in sims.items():
        name = f'tracking_{case}.png'
        report.tracking_figure(case, case_sims, setting, ref, out / name)
        figures.append(name)
    timings['tracking'] = time.monotonic() - t
    print(tracking.table(track_rows), flush=True)

    t = time.monotonic()
    posture_text = posture.report_section(loops=2 if args.quick else 10)
    timings['posture'] = time.monotonic() - t
    print(posture_text, flush=True)

    t = time.monotonic()
    limits_text = command_limits.report_section()
    timings['command limits'] = time.monotonic() - t
    print(limits_text, flush=True)

    loop_rows, loop_error = [], None
    if args.no_node_loop:
        loop_error = '--no-node-loop'
    else:
        t = time.monotonic()
        try:
            loop_rows = node_loop.run_all(
                window=3.0 if args.quick else 15.0,
                repeats=1 if args.quick else 2,
                logdir=out / 'node_logs',
            )
            report.loop_figure(loop_rows, out / 'node_loop.png')
            print(node_loop.table(loop_rows), flush=True)
        except (RuntimeError, ImportError, OSError) as exc:
            loop_error = f'{type(exc).__name__}: {exc}'
            print('node loop failed:', loop_error, file=sys.stderr)
        timings['node loop'] = time.monotonic() - t
    timings['total'] = time.monotonic() - start

    load = (
        '1-min load average {:.2f} at start, {:.2f} at end (other users of the shared '
        'machine included)'
    ).format(load_before[0], os.getloadavg()[0])
    path = report.write_report(
        out,
        command=command,
        machine=solver_cost.machine_note() + '; ' + load,
        cost_rows=cost_rows,
        track_rows=track_rows,
        loop_rows=loop_rows,
        timings=timings,
        figures=figures,
        loop_error=loop_error,
    )
    # the posture objective's section (issue 18), after the report's own four
    with path.open('a') as report_file:
        report_file.write('\n## 5. The posture objective\n\n' + posture.__doc__.split('\n\n', 1)[1]
                          + '\n' + posture_text)
        # the command stream as the driver sees it (issue 17)
        report_file.write('\n## 6. Commands a real arm accepts\n\n'
                          + command_limits.__doc__.split('\n\n', 2)[2] + '\n' + limits_text)
    print(f'wrote {path} in {timings["total"]:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
