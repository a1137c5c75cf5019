#!/usr/bin/env bash
# How often the in-process end-to-end run of the trajectory interface faults the strict
# simulator (test_interfaces_end_to_end._drive: press, turn, release, key, pause), and how
# many of those faults a late receipt explains (later than the horizon less a period after
# its stamp, in the 50 ms before the fault: the test's rule). RUNS runs (default 10) on each
# harness executor, on a quiet machine and beside BUSY (default 2) busy loops; one run per
# process. Prints one line per case. Needs the .venv of setup_env.sh.
set -u
cd "$(dirname "$0")/.."
RUNS=${RUNS:-10}
BUSY=${BUSY:-2}
pids=()
trap 'kill "${pids[@]:-}" 2>/dev/null' EXIT

# the test session's isolation (test/conftest.py): a domain of this script's own, localhost only
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((RANDOM % 101 + 1))}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
LOG=${LOG:-results/trajectory_under_load.log}  # each run's stderr, for a run that did not finish
mkdir -p "$(dirname "$LOG")" && : >"$LOG"

one_run() {  # prints "faults late-receipts-before-the-fault"
    SINGULAR_FILTER_TEST_EXECUTOR=$1 PYTHONPATH="test${PYTHONPATH:+:$PYTHONPATH}" \
        .venv/bin/python -c '
from ros_helpers import ros_harness
import test_interfaces_end_to_end as e2e
with ros_harness() as ros:
    moved, drift, driver, late = e2e._drive(ros, "trajectory")
print("RESULT", driver.faults, len(late))
' 2>>"$LOG" | awk '/^RESULT/ {print $2, $3}'
}

count() {  # count EXECUTOR LABEL
    local faulted=0 explained=0 failed=0 result faults late
    for _ in $(seq "$RUNS"); do
        result=$(one_run "$1")
        if [ -z "$result" ]; then failed=$((failed + 1)); continue; fi
        read -r faults late <<<"$result"
        if [ "$faults" -gt 0 ]; then
            faulted=$((faulted + 1))
            [ "$late" -gt 0 ] && explained=$((explained + 1))
        fi
    done
    echo "$2, $1: the strict simulator faulted in $faulted of $RUNS runs, $explained of them" \
        "after a late receipt ($failed runs did not finish, see $LOG)"
}

for executor in events single_threaded; do count "$executor" quiet; done
for _ in $(seq "$BUSY"); do python3 -c 'while True: pass' & pids+=($!); done
for executor in events single_threaded; do count "$executor" "beside $BUSY busy loops"; done
