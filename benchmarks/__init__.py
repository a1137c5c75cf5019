"""
Benchmarks of singular_filter: solver cost, peer baselines, tracking, node loop.

Scripts that measure and print; none of them is a pass/fail test. Run everything with
``python -m benchmarks.run_all --output results/bench`` from the repository root.
"""
