"""
False stops of the demo: JOINT_STATE_STALE cycles in runs where the simulator never stops.

Runs ``python -m singular_filter.tools.demo --speedup S --no-plot`` (what the
``singular_filter_demo`` entry point runs) ``--runs`` times for this tree and for any
``--trees NAME=PATH``, interleaved, and reads each run's summary: its status counts say how
many cycles were JOINT_STATE_STALE (nothing in the demo stops the simulator, so each is a stop
nobody asked for: the filter misjudged, or the simulator's stream really stalled, which
``benchmarks.dds_stalls`` tells apart) and deferred cycles are not statuses (nothing is
published then).

Each run uses the demo's ``--dds`` transport; ``--dds auto fastdds_defaults`` interleaves both
(Fast DDS's shared memory stalls the simulator when the teleop starts).

``python -m benchmarks.demo_stops [--runs 10] [--speedup 2] [--trees base=/tmp/base]
[--dds auto fastdds_defaults]``
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile

from singular_filter.ros.dds_profile import AUTO, MODES

REPO = Path(__file__).resolve().parents[1]


def run_once(tree: Path, speedup: float, domain: int, dds: str = AUTO) -> dict:
    """Run the demo once from `tree`; return its summary."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'summary.json'
        env = dict(os.environ)
        env['PYTHONPATH'] = str(tree)
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        cmd = [
            sys.executable,
            '-m',
            'singular_filter.tools.demo',
            '--speedup',
            str(speedup),
            '--no-plot',
            '--summary-json',
            str(out),
            '--domain-id',
            str(domain),
            '--dds',
            dds,
        ]
        proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=300)
        if not out.exists():
            return {'error': proc.stderr[-500:], 'statuses': {}}
        return json.loads(out.read_text())


def main(argv=None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--runs', type=int, default=10)
    ap.add_argument('--speedup', type=float, default=1.0)
    ap.add_argument('--domain', type=int, default=66)
    ap.add_argument('--trees', nargs='*', default=[])
    ap.add_argument('--dds', nargs='+', default=[AUTO], choices=MODES)
    args = ap.parse_args(argv)
    trees = [('this tree', REPO)] + [
        (t.split('=', 1)[0], Path(t.split('=', 1)[1])) for t in args.trees
    ]
    tally = {f'{name}, dds {dds}': [] for name, _ in trees for dds in args.dds}
    for _ in range(args.runs):
        for name, tree in trees:
            for dds in args.dds:
                summary = run_once(tree, args.speedup, args.domain, dds)
                key = f'{name}, dds {dds}'
                tally[key].append(int(summary.get('statuses', {}).get('JOINT_STATE_STALE', 0)))
                print(key, tally[key][-1], summary.get('error', ''), flush=True)
    print('| tree, DDS | runs | runs with a false stop | JOINT_STATE_STALE cycles per run |')
    print('|---|---:|---:|---|')
    for name, counts in tally.items():
        print(
            f'| {name} | {len(counts)} | {sum(c > 0 for c in counts)} | '
            f'{", ".join(map(str, counts))} |'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
