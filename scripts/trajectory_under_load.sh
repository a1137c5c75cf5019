#!/usr/bin/env bash
# How often the in-process end-to-end test faults the strict simulator on the trajectory
# interface: RUNS runs (default 10) on each harness executor, on a quiet machine and beside
# BUSY (default 2) busy loops. Prints one line per case. Needs the .venv of setup_env.sh.
set -u
cd "$(dirname "$0")/.."
RUNS=${RUNS:-10}
BUSY=${BUSY:-2}
TEST='test/test_interfaces_end_to_end.py::test_the_strict_simulator_accepts_the_stream[trajectory]'
pids=()
trap 'kill "${pids[@]}" 2>/dev/null' EXIT

count() {  # count EXECUTOR LABEL
    local failed=0
    for _ in $(seq "$RUNS"); do
        SINGULAR_FILTER_TEST_EXECUTOR=$1 .venv/bin/python -m pytest -q -p no:logging "$TEST" \
            >/dev/null 2>&1 || failed=$((failed + 1))
    done
    echo "$2, $1: the strict simulator faulted in $failed of $RUNS runs"
}

for executor in events single_threaded; do count "$executor" quiet; done
for _ in $(seq "$BUSY"); do python3 -c 'while True: pass' & pids+=($!); done
for executor in events single_threaded; do count "$executor" "beside $BUSY busy loops"; done
