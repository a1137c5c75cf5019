"""
Drive the package with the real ros2 command line, as a ROS user would.

Used by test_ros2_cli.py and test_launch.py. The tools come from a ROS 2 installation
(``ros2`` on PATH) or from ``../shared/ros2-tools`` installed into this venv, whose
``env.sh`` :func:`use_ros2_tools_of` reproduces; without them those tests skip.

Every command runs with a private ``ROS_DOMAIN_ID``, localhost discovery, logs under a
temporary ``ROS_LOG_DIR``, and in its own process group, which teardown signals as a whole:
``ros2 run`` does not forward signals to the node it starts, and a terminal's Ctrl-C, which
the launch tests imitate, reaches every process of the group.
"""

from __future__ import annotations

import os
from pathlib import Path
import random
import shutil
import signal
import subprocess
import threading
import time
from typing import Callable

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = 'singular_filter'

MISSING_ROS2 = (
    'ros2 CLI not on PATH: install ../shared/ros2-tools into the venv (scripts/setup_env.sh '
    'does it when that folder exists) or source a ROS 2 Jazzy installation'
)
MISSING_COLCON = 'colcon not on PATH: pip install colcon-common-extensions (scripts/setup_env.sh)'

#: domain ids of these tests: above the 1-101 that conftest.py picks for the in-process tests
_DOMAINS = range(102, 230, 3)


def use_ros2_tools_of(prefix: str, environ=os.environ) -> bool:
    """
    Give ``environ`` the environment ``source ros2-tools/env.sh PREFIX`` would; return whether.

    Only when the bundle is installed in ``prefix`` (its install.sh wrote a stamp there) and
    no ``ros2`` is on PATH yet, so that a sourced ROS 2 installation is left as it is.
    """
    bin_dir = os.path.join(prefix, 'bin')
    stamp = os.path.join(prefix, 'share', 'ros2-tools', 'installed')
    if not os.path.isfile(stamp) or shutil.which('ros2', path=environ.get('PATH')):
        return False
    for name, entry in (('PATH', bin_dir), ('AMENT_PREFIX_PATH', prefix)):
        parts = [p for p in environ.get(name, '').split(os.pathsep) if p and p != entry]
        environ[name] = os.pathsep.join([entry, *parts])
    for name, value in (
        ('ROS_DISTRO', 'jazzy'),
        ('ROS_VERSION', '2'),
        ('ROS_PYTHON_VERSION', '3'),
        ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST'),
        ('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp'),
    ):
        environ.setdefault(name, value)
    return True


def private_domain_triple() -> int:
    """Return a domain id; it and the next two are this caller's (see _DOMAINS)."""
    return random.SystemRandom().choice(_DOMAINS)


def ros_environment(base: dict[str, str], domain_id: int, log_dir: Path) -> dict[str, str]:
    """Return ``base`` with this test's domain, localhost discovery and log folder."""
    env = dict(base)
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        ROS_LOG_DIR=str(log_dir),
        PYTHONUNBUFFERED='1',
    )
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated; would conflict with the range
    return env


def _sigint_not_ignored() -> None:
    """
    Make SIGINT reach the children by default.

    A process started in the background by a non-interactive shell (as CI may start pytest)
    inherits SIGINT as ignored and passes that on through exec: the nodes would then never
    stop on the Ctrl-C these tests send. A handled signal is reset to the default on exec.
    """
    main = threading.current_thread() is threading.main_thread()
    if main and signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


class Background:
    """A command in its own process group, its output (stdout and stderr) in a file."""

    def __init__(self, args: list[str], env: dict[str, str], log_path: Path, cwd=None) -> None:
        _sigint_not_ignored()
        self.args = args
        self.log_path = log_path
        self._log = open(log_path, 'w')
        self.proc = subprocess.Popen(
            args,
            env=env,
            cwd=cwd,
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def output(self) -> str:
        """Return everything the process group printed so far."""
        self._log.flush()
        return self.log_path.read_text(errors='replace')

    def running(self) -> bool:
        """Return whether the process is still running."""
        return self.proc.poll() is None

    def thread_names(self, executable: str) -> list[str]:
        """Return the thread names of the group's processes whose command line names it."""
        names = []
        for pid in filter(str.isdigit, os.listdir('/proc')):
            try:
                if os.getpgid(int(pid)) != self.proc.pid:
                    continue
                with open(f'/proc/{pid}/cmdline', 'rb') as stream:
                    if executable.encode() not in stream.read():
                        continue
                for tid in os.listdir(f'/proc/{pid}/task'):
                    with open(f'/proc/{pid}/task/{tid}/comm') as stream:
                        names.append(stream.read().strip())
            except (OSError, ProcessLookupError):
                continue  # ended meanwhile
        return names

    def send_interrupt(self) -> None:
        """Send SIGINT to the whole group, as a terminal's Ctrl-C does."""
        if self.running():
            _signal_group(self.proc.pid, signal.SIGINT)

    def wait(self, timeout: float) -> int | None:
        """Return the exit code once the process has ended, or None after ``timeout`` s."""
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def interrupt(self, timeout: float) -> int | None:
        """Send SIGINT to the whole group; return the exit code, or None after ``timeout`` s."""
        self.send_interrupt()
        return self.wait(timeout)

    def kill(self) -> None:
        """Kill what is left of the group (teardown; normally nothing)."""
        _signal_group(self.proc.pid, signal.SIGKILL)
        try:
            self.proc.wait(5.0)
        except subprocess.TimeoutExpired:
            pass
        self._log.close()


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except ProcessLookupError:
        pass


class Result:
    """Exit code and combined output of a finished command."""

    def __init__(self, args: list[str], returncode: int, output: str) -> None:
        self.args, self.returncode, self.output = args, returncode, output

    def __repr__(self) -> str:
        return f'exit {self.returncode} of {" ".join(self.args)!r}:\n{self.output}'


def run(args: list[str], env: dict[str, str], timeout: float = 30.0, cwd=None) -> Result:
    """Run a command to completion in its own process group; kill the group on timeout."""
    _sigint_not_ignored()
    proc = subprocess.Popen(
        args,
        env=env,
        cwd=cwd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        output, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _signal_group(proc.pid, signal.SIGKILL)
        output, _ = proc.communicate()
        raise AssertionError(f'timed out after {timeout} s: {args}\n{output}') from None
    finally:
        _signal_group(proc.pid, signal.SIGKILL)  # anything it left behind
    return Result(args, proc.returncode, output)


#: attempts of a ``ros2 param`` call before a hang counts as a failure (see call_service)
SERVICE_ATTEMPTS = 3
#: discovery spin [s] of a ``ros2 param --no-daemon`` call (the CLI's default is 0.5)
PARAM_SPIN_TIME = 3.0


def call_service(args: list[str], env: dict[str, str], timeout: float = 30.0) -> Result:
    """
    Run a ``ros2 param`` command; run it again (up to SERVICE_ATTEMPTS in all) if it hangs.

    ros2param waits for a service response without a timeout (``spin_until_future_complete``
    in ros2param/api), and Fast DDS can drop a response when the server has not yet matched
    the new client's response reader (ros2/system_tests#420: parameter clients "waiting
    forever for a service response"). CI saw one such hang among the ~15 calls of a run. The
    calls used here are idempotent, so a second call is what a user does; a node that does
    not answer at all still fails, after every attempt has hung.

    "Node not found" is retried the same way: a ``--no-daemon`` call discovers the graph in
    its own short spin, which a loaded machine can outlast (seen in a full run beside three
    other test runs, right after another call had found the node); a node that is not there
    still fails after every attempt.
    """
    if args[:2] == ['ros2', 'param'] and '--no-daemon' in args and '--spin-time' not in args:
        # the CLI's own discovery spin is 0.5 s by default (ros2cli DirectNode), which the
        # filter's participant outlasts about half the time here, even on an idle machine
        args = [*args[:3], '--spin-time', str(PARAM_SPIN_TIME), *args[3:]]
    hangs = []
    for attempt in range(SERVICE_ATTEMPTS):
        try:
            result = run(args, env, timeout)
        except AssertionError as hang:
            hangs.append(str(hang))
            continue
        if 'Node not found' in result.output and attempt + 1 < SERVICE_ATTEMPTS:
            hangs.append(f'{result!r}: node not discovered yet')
            time.sleep(1.0)
            continue
        if hangs:
            result.output += f'\n[{len(hangs)} attempt(s) failed before this one answered]'
        return result
    raise AssertionError(f'{len(hangs)} attempts hung:\n' + '\n'.join(hangs))


def wait_until(predicate: Callable[[], bool], timeout: float, period: float = 0.05) -> bool:
    """Poll ``predicate`` until it holds or ``timeout`` seconds pass; return whether it held."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period)
    return predicate()


def wait_for_nodes(env: dict[str, str], names: set[str], timeout: float = 30.0) -> set[str]:
    """Poll ``ros2 node list`` (without the daemon, whose graph lags) until ``names`` are up."""
    deadline = time.monotonic() + timeout
    seen: set[str] = set()
    while time.monotonic() < deadline:
        result = run(['ros2', 'node', 'list', '--no-daemon', '--spin-time', '1.5'], env, 30.0)
        seen = set(result.output.split())
        if names <= seen:
            return seen
    raise AssertionError(f'nodes {sorted(names - seen)} not up after {timeout} s (saw {seen})')


def build_overlay(workspace: Path, base_env: dict[str, str]) -> dict[str, str]:
    """
    Return the environment after ``colcon build`` of this repository into ``workspace``.

    That is the base environment with ``workspace/install/setup.bash`` sourced, as on a ROS
    machine: ``ros2 run`` and ``ros2 launch`` then find the colcon-installed package.
    """
    workspace.mkdir(parents=True, exist_ok=True)
    build = run(
        [
            'colcon',
            '--log-base',
            str(workspace / 'log'),
            'build',
            '--base-paths',
            str(REPO),
            '--build-base',
            str(workspace / 'build'),
            '--install-base',
            str(workspace / 'install'),
        ],
        base_env,
        timeout=300.0,
        cwd=workspace,
    )
    assert build.returncode == 0, build
    setup = workspace / 'install' / 'setup.bash'
    dump = subprocess.run(
        ['bash', '-c', 'source "$1" && env -0', 'bash', str(setup)],
        env=base_env,
        capture_output=True,
        check=True,
    ).stdout
    env = dict(entry.split('=', 1) for entry in dump.decode().split('\0') if '=' in entry)
    return env


def package_share(env: dict[str, str]) -> Path:
    """Return the package's share folder as ``ros2 pkg prefix`` finds it."""
    result = run(['ros2', 'pkg', 'prefix', PACKAGE], env)
    assert result.returncode == 0, result
    return Path(result.output.strip()) / 'share' / PACKAGE


class Observer:
    """
    An in-process rclpy participant on a given domain that records topics.

    It spins in a thread of its own, so recording goes on while a test waits for a command.
    """

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node('ros2_cli_test_observer', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except (ExternalShutdownException, Exception):  # noqa: B902 - closing
            pass

    def record(self, msg_type, topic: str, depth: int = 1000) -> list:
        """Return a list that fills with ``(monotonic time, message)`` for each message."""
        from rclpy.qos import QoSProfile

        received: list = []
        self.node.create_subscription(
            msg_type,
            topic,
            lambda msg: received.append((time.monotonic(), msg)),
            QoSProfile(depth=depth),
        )
        return received

    def publish_periodically(self, msg_type, topic: str, period: float):
        """Return a holder whose ``.msg`` (None: nothing) is published every ``period`` s."""
        holder = _Holder()
        publisher = self.node.create_publisher(msg_type, topic, 10)

        def tick():
            if holder.msg is not None:
                publisher.publish(holder.msg)

        self.node.create_timer(period, tick)
        return holder

    def parameter_names(self, node: str, timeout: float = 15.0) -> list[str]:
        """Return the names ``node`` lists on its ~/list_parameters service."""
        from rclpy.parameter_client import AsyncParameterClient

        client = AsyncParameterClient(self.node, node)
        assert client.wait_for_services(timeout), f'no parameter services of {node}'
        future = client.list_parameters()
        assert wait_until(future.done, timeout), f'{node} did not list its parameters'
        return list(future.result().result.names)

    def close(self) -> None:
        """Stop spinning and shut the participant down."""
        import rclpy

        rclpy.try_shutdown(context=self.context)
        self._thread.join(5.0)
        self.executor.shutdown()
        self.node.destroy_node()


class _Holder:
    msg = None


def requires(tool: str, reason: str):
    """Return a skip marker for tests that need ``tool`` on PATH."""
    return pytest.mark.skipif(shutil.which(tool) is None, reason=reason)


def run_all(
    commands: list[list[str]],
    env: dict[str, str],
    timeout: float = 60.0,
    runner: Callable[..., Result] = run,
) -> list[Result]:
    """Run several commands at once (each costs seconds of start-up and discovery)."""
    from concurrent.futures import ThreadPoolExecutor

    _sigint_not_ignored()
    with ThreadPoolExecutor(max_workers=len(commands)) as pool:
        return list(pool.map(lambda args: runner(args, env, timeout), commands))


def parse_dump(text: str, node: str) -> dict:
    """Return the ``ros__parameters`` of ``node`` in ``ros2 param dump`` output."""
    import yaml

    data = yaml.safe_load(text)
    assert isinstance(data, dict) and node in data, f'no {node} in the dump:\n{text}'
    return data[node]['ros__parameters'] or {}
