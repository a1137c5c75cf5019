"""
The ``thread_priority`` parameter: SCHED_FIFO for every thread of the filter_node process.

Through the console script users run: with the permission, every thread of the process
(the DDS threads too) is SCHED_FIFO at the given priority; without it (CAP_SYS_NICE dropped
with setpriv), one warning and every thread at normal scheduling, and the node runs on.
"""

import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest
from singular_filter.ros import scheduling

ROOT = Path(__file__).resolve().parents[1]
FILTER_NODE = str(Path(sys.executable).parent / 'filter_node')


def _fifo_allowed() -> bool:
    probe = 'import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))'
    return subprocess.run([sys.executable, '-c', probe], capture_output=True).returncode == 0


class _Node:
    """filter_node as a process, its output collected by a thread."""

    def __init__(self, prefix, priority):
        self.proc = subprocess.Popen(
            [*prefix, FILTER_NODE, '--ros-args', '-p', 'robot_model:=puma560', '-p',
             f'thread_priority:={priority}'],  # fmt: skip
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.lines = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line)

    def output(self):
        return ''.join(self.lines)

    def wait_for(self, needle, timeout=60.0):
        """Return the output once a line holds ``needle``; fail if the node exits first."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if needle in self.output():
                return self.output()
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        pytest.fail(f'no {needle!r} from filter_node:\n{self.output()}')

    def policies(self):
        """Return {thread id: (policy, priority)} of the node's threads."""
        found = {}
        for tid in os.listdir(f'/proc/{self.proc.pid}/task'):
            try:
                found[int(tid)] = (
                    os.sched_getscheduler(int(tid)),
                    os.sched_getparam(int(tid)).sched_priority,
                )
            except ProcessLookupError:
                pass
        return found

    def stop(self):
        """SIGINT, as Ctrl-C; return the exit status."""
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(15.0)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
        self._reader.join(5.0)
        return self.proc.returncode


@pytest.mark.skipif(not _fifo_allowed(), reason='SCHED_FIFO is not permitted to this user')
@pytest.mark.slow  # starts processes
def test_every_thread_of_the_node_runs_at_the_given_fifo_priority():
    """thread_priority 7: the log says so and every thread is SCHED_FIFO 7."""
    node = _Node([], 7)
    try:
        node.wait_for('running at SCHED_FIFO 7')
        policies = node.policies()
        assert len(policies) > 3, policies  # the main thread and the DDS threads
        assert set(policies.values()) == {(os.SCHED_FIFO, 7)}, (policies, node.output())
    finally:
        status = node.stop()
    assert status == 0, node.output()


DROP_SYS_NICE = ['setpriv', '--inh-caps=-sys_nice', '--bounding-set=-sys_nice']


def _refused_without_sys_nice() -> bool:
    """Whether setpriv can drop CAP_SYS_NICE here and SCHED_FIFO is then refused."""
    if shutil.which('setpriv') is None:
        return False
    probe = 'import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))'
    result = subprocess.run([*DROP_SYS_NICE, sys.executable, '-c', probe], capture_output=True)
    return result.returncode != 0 and b'PermissionError' in result.stderr


@pytest.mark.skipif(
    not _refused_without_sys_nice(),
    reason='needs setpriv able to drop CAP_SYS_NICE, after which SCHED_FIFO is refused',
)
@pytest.mark.slow  # starts processes
def test_a_refused_priority_is_one_warning_and_the_node_runs_at_normal_priority():
    """Without CAP_SYS_NICE (and rtprio 0): a warning naming the fix; every thread normal."""
    node = _Node(DROP_SYS_NICE, 7)
    try:
        out = node.wait_for('thread_priority 7 not applied')
        assert 'CAP_SYS_NICE' in out and 'running at normal priority' in out
        assert {p for p, _ in node.policies().values()} == {os.SCHED_OTHER}
    finally:
        status = node.stop()
    assert status == 0, node.output()


def test_a_refusal_after_some_threads_names_the_fix(monkeypatch):
    """raise_to_fifo stops at the first refusal and says how many threads it had raised."""
    calls = []

    def setscheduler(tid, policy, param):
        calls.append((tid, policy, param.sched_priority))
        if len(calls) > 1:
            raise PermissionError(1, 'Operation not permitted')

    monkeypatch.setattr(scheduling.os, 'sched_setscheduler', setscheduler)
    monkeypatch.setattr(scheduling, '_threads', lambda: [11, 12, 13])
    raised, refused = scheduling.raise_to_fifo(30)
    assert raised == 1 and calls == [(11, os.SCHED_FIFO, 30), (12, os.SCHED_FIFO, 30)]
    assert 'CAP_SYS_NICE' in refused and 'at least 30' in refused
