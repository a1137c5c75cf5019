"""
What each lever of the node's cycle buys: the old and the new form of each piece, side by side.

Each piece is timed in one process, old and new interleaved: the least of ``--repeats``
runs of ``--calls`` calls (CPU time, ``time.process_time``), the figure least disturbed by
the machine's other users. The pieces are those the node's cycle changed (PUMA 560, its
limits and a filtered step):

- constant arrays: the limits' checks of the model's position limits and flags every cycle
  (``guard_position_limits`` + ``travel_speed_caps`` + ``scale_to_velocity_limits``) against
  the same maths on arrays checked once (``blocked_checked`` + ``caps_checked`` +
  ``scale_checked``);
- in-flight sum: the list sum of the last n commands against the running sums
  (n = 1, a fresh joint state; n = 25, a state 0.1 s old at 250 Hz);
- status string: ``describe`` per cycle, against none;
- twist check and tracking error: the second ``check_twist`` and the second eq. 37 norm;
- joint-state mapping: ``map_joint_state`` against ``JointStateMapper``;
- messages and clock: a Float64MultiArray publish from a list against a preallocated
  array.array; ``get_clock().now()`` against the clock handle.

``python -m benchmarks.node_levers [--calls 5000] [--repeats 7]``
"""

from __future__ import annotations

import argparse
import array
import sys
import time

import numpy as np

JOINTS = [f'joint{i}' for i in range(1, 7)]


def _least(fn, calls: int, repeats: int) -> float:
    """Return the least CPU time per call [µs] over `repeats` runs of `calls` calls."""
    best = float('inf')
    for _ in range(repeats):
        t = time.process_time()
        for _ in range(calls):
            fn()
        best = min(best, (time.process_time() - t) / calls * 1e6)
    return best


def pieces():
    """Return (lever, old, new) callables; new None means the piece is gone."""
    from singular_filter.core import limits
    from singular_filter.core.controller import _RecentSums
    from singular_filter.core.kinematics import ArmKinematics
    from singular_filter.core.solver import Solver, SolverConfig
    from singular_filter.core.status import describe, Status
    from singular_filter.core.validation import check_twist, JointStateMapper, map_joint_state

    kin = ArmKinematics.load('puma560', joint_names=JOINTS)
    q = np.array([0.0, -0.5, 0.6, 0.0, 0.3, 0.0])
    J = kin.jacobian(q)
    x = np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
    step = Solver(SolverConfig()).step(J, x)
    qdot = np.array(step.qdot)
    lo, hi = kin.lower, kin.upper
    cont = np.asarray(kin.continuous, dtype=bool)
    vlim = kin.velocity_limits
    lo_c, hi_c = np.array(lo, dtype=float), np.array(hi, dtype=float)

    def limits_old():
        limits.guard_position_limits(q, qdot, lo, hi, 0.02, kin.continuous)
        caps = limits.travel_speed_caps(q, qdot, lo, hi, 0.02, 0.004, kin.continuous)
        limits.scale_to_velocity_limits(qdot, np.minimum(vlim, caps))

    def limits_new():
        limits.blocked_checked(q, qdot, lo_c, hi_c, 0.02, cont)
        caps = limits.caps_checked(q, qdot, lo_c, hi_c, 0.02, 0.004, cont)
        limits.scale_checked(qdot, np.minimum(vlim, caps))

    sent_list = [np.random.default_rng(k).uniform(-1, 1, 6) for k in range(256)]
    sums = _RecentSums(6, 256)
    for v in sent_list:
        sums.append(v)

    def in_flight_old(n):
        return lambda: 0.004 * np.sum([sent_list[-k] for k in range(1, n + 1)], axis=0)

    def in_flight_new(n):
        return lambda: 0.004 * sums.last(n)

    def status_text():
        describe(Status.NO_WARNING, step, velocity_scale=1.0, blocked_names=())

    def twist_check():
        check_twist(x[:3], x[3:], 2.0, 3.0)

    def tracking_error():
        float(np.linalg.norm(x - J @ qdot)) / float(np.linalg.norm(x))

    positions = array.array('d', q.tolist())  # what a JointState message holds
    mapper = JointStateMapper(JOINTS)

    def map_old():
        map_joint_state(JOINTS, positions, array.array('d'), JOINTS)

    def map_new():
        mapper.sample(JOINTS, positions, array.array('d'))

    return [
        ('constant arrays checked once (limits)', limits_old, limits_new),
        ('O(1) in-flight sum, fresh state (n = 1)', in_flight_old(1), in_flight_new(1)),
        ('O(1) in-flight sum, state 0.1 s old (n = 25)', in_flight_old(25), in_flight_new(25)),
        ('no per-cycle status string', status_text, None),
        ('twist checked once (the second check)', twist_check, None),
        ('tracking error once (the second norm)', tracking_error, None),
        ('joint state mapped with the kept name order', map_old, map_new),
    ]


def ros_pieces(context):
    """Return (lever, old, new) of the message and clock pieces (needs rclpy)."""
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    node = Node('lever_bench', context=context)
    pub = node.create_publisher(Float64MultiArray, 'lever_bench_data', 10)
    msg = Float64MultiArray()
    q = np.random.default_rng(0).uniform(-1, 1, 6)
    buf = array.array('d', bytes(48))
    view = np.frombuffer(buf, dtype=float)
    handle = node.get_clock().handle

    def publish_list():
        msg.data = q.tolist()
        pub.publish(msg)

    def publish_array():
        view[:] = q
        msg.data = buf
        pub.publish(msg)

    def now_time():
        return node.get_clock().now().nanoseconds * 1e-9

    def now_handle():
        with handle:
            return handle.get_now().nanoseconds * 1e-9

    return node, [
        ('preallocated message (one publish)', publish_list, publish_array),
        ('clock read without a Time object (one read)', now_time, now_handle),
    ]


def main(argv=None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--calls', type=int, default=5000)
    ap.add_argument('--repeats', type=int, default=7)
    args = ap.parse_args(argv)
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    node, extra = ros_pieces(context)
    print('| lever | old µs | new µs | saved µs per call |')
    print('|---|---:|---:|---:|')
    try:
        for name, old, new in pieces() + extra:
            t_old = _least(old, args.calls, args.repeats)
            t_new = _least(new, args.calls, args.repeats) if new is not None else 0.0
            print(f'| {name} | {t_old:.2f} | {t_new:.2f} | {t_old - t_new:.2f} |')
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return 0


if __name__ == '__main__':
    sys.exit(main())
