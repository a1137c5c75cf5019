"""
Count how often Ctrl-C, delivered as ``ros2 launch`` delivers it, leaves a node unclean.

Each round starts the console scripts ``filter_node`` and ``simulator_node`` (what
``ros2 run`` and a launch file start) in one process group, as a launch file does, lets
them run for a random 1-3 s (``--delay``; they are still starting for part of it), then
sends SIGINT to the group and, 20 ms later, to each process again (launch signals the
group and then each process). A round is clean
when both exit 0 and neither printed a traceback or an "Exception ignored" line.

    python -m benchmarks.shutdown_stress --rounds 30
"""

import argparse
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
MODULES = ('filter_node', 'simulator_node')
BAD_MARKERS = ('Traceback', 'Exception ignored')


def one_round(delay: float, env: dict) -> list[tuple[str, int, str]]:
    """Run both nodes for ``delay`` s, signal them; return (module, status, output) each."""
    first = None
    procs = []
    for module in MODULES:
        procs.append(
            subprocess.Popen(
                [str(BIN / module)],
                cwd=ROOT,
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
                process_group=0 if first is None else first,
            )
        )
        first = first or procs[0].pid
    time.sleep(delay)
    os.killpg(first, signal.SIGINT)
    time.sleep(0.02)
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    results = []
    for module, p in zip(MODULES, procs):
        try:
            out = p.communicate(timeout=15.0)[0]
        except subprocess.TimeoutExpired:
            p.kill()
            out = p.communicate()[0] + '\n(killed after 15 s)'
        results.append((module, p.returncode, out))
    return results


def main(argv=None) -> int:
    """Run the rounds and print how many were clean."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--delay', type=float, nargs=2, default=(1.0, 3.0), metavar=('MIN', 'MAX'))
    ap.add_argument('--rounds', type=int, default=30)
    ap.add_argument('--seed', type=int, default=1)
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    env = {
        **os.environ,
        'ROS_DOMAIN_ID': os.environ.get('ROS_DOMAIN_ID', str(rng.randint(120, 200))),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'ROS_LOG_DIR': tempfile.mkdtemp(prefix='sf_stress_'),
    }
    unclean = 0
    for i in range(args.rounds):
        results = one_round(rng.uniform(*args.delay), env)
        bad = [
            (m, rc, out) for m, rc, out in results if rc != 0 or any(b in out for b in BAD_MARKERS)
        ]
        unclean += bool(bad)
        for module, rc, out in bad:
            print(f'round {i}: {module} exit {rc}\n{out[-2000:]}')
    print(f'shutdown stress: {args.rounds - unclean} of {args.rounds} rounds clean')
    return 0


if __name__ == '__main__':
    sys.exit(main())
