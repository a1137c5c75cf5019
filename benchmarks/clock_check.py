"""
What the per-cycle judgement of the ROS clock (issue 13) costs the filter node's cycle.

    python -m benchmarks.clock_check [--cycles 3000] [--repeats 6]

One FilterNode (PUMA 560, defaults) in this process, no DDS traffic: each cycle is a joint
state taken by the callback plus ``compute()``, measured with the clock judgement and with it
replaced by a no-op, interleaved in one run (the machine's speed drifts); the best of the
repeats of each, and their ratio, are printed. Figures, not a pass/fail test.
"""

from __future__ import annotations

import argparse
import time


def measure(cycles: int, repeats: int) -> dict[str, float]:
    """Return the best time per cycle [us] with and without the clock judgement."""
    from geometry_msgs.msg import Twist, Vector3
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from singular_filter.core.models import HOME_POSES
    from singular_filter.ros.filter_node import FilterNode

    context = Context()
    rclpy.init(context=context)
    node = FilterNode(
        context=context, parameter_overrides=[Parameter('robot_model', value='puma560')]
    )
    try:
        state = JointState(name=list(node.joint_names), position=list(HOME_POSES['puma560']))
        twist = Twist(linear=Vector3(x=0.02))
        judge = node._judge_clock
        best = {'with': float('inf'), 'without': float('inf')}
        for _ in range(repeats):
            for label in best:
                node._judge_clock = judge if label == 'with' else (lambda now: None)
                node._on_twist(twist)
                start = time.perf_counter()
                for _ in range(cycles):
                    node._on_joint_state(state)
                    node.compute(node._now())
                best[label] = min(best[label], (time.perf_counter() - start) / cycles * 1e6)
        return best
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def main(argv=None) -> None:
    """Print the two times and their ratio."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--cycles', type=int, default=3000)
    parser.add_argument('--repeats', type=int, default=6)
    args = parser.parse_args(argv)
    best = measure(args.cycles, args.repeats)
    print(
        f'cycle with the clock judgement {best["with"]:.1f} us, without {best["without"]:.1f} '
        f'us, ratio {best["with"] / best["without"]:.3f} (best of {args.repeats} x '
        f'{args.cycles}, interleaved)'
    )


if __name__ == '__main__':
    main()
