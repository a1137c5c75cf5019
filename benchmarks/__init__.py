"""
Benchmarks of singular_filter: solver cost, tracking, the peer, posture, the node loop.

Scripts that measure and print; none of them is a pass/fail test, and no test imports them.
Run everything with ``python -m benchmarks.run_all --output results/bench`` from the
repository root. What they share is in :mod:`benchmarks.harness`; the investigations removed
from here are in docs/investigations.md.
"""
