"""
Whether a subscriber of the command topic takes the stream live: the filter's gate on motion.

A driver that joins (or restarts) while this node publishes can be sent, as DDS completes
the match, the writer's recent history (up to the publisher's depth, 10 messages) all at
once. Observed here: 7-8 messages, 4-40 ms old at their DDS receipt, arriving within 1 ms,
some of them published while this node's publisher still counted no subscriber. A driver
that holds the last message (a JointGroupVelocityController) then sees several cycles of the
stream in one sample: a step over its acceleration limit if the stream was ramping. Filter
and strict simulator started together with a twist commanded (``python -m
benchmarks.driver_join``): without this gate 2 of 24 starts faulted the arm, each on a burst
of 8 messages with motion in it (``ros2 launch singular_filter sim.launch.py`` faulted the
same way in CI).

So the filter leaves rest only once the link is up: a subscriber is matched and has
acknowledged a message sent while it was matched, so it holds everything before it (the
resent history included), and that history is all rest (0 of 24 starts faulted, the 4
bursts were zeros). Once up the link stays up while any subscriber is matched, so a
``ros2 topic echo`` joining never stops the arm; with no subscriber left (the driver gone),
the stream brakes to rest and waits for the next one. Any subscriber counts, as the node
cannot tell the driver from a recorder: one that took the stream first would let a driver
join a moving stream (motion also needs joint states, which come from the driver's own
process on a ros2_control arm). An RMW that cannot report acknowledgements gates on the
match alone.
"""

from __future__ import annotations

from rclpy.duration import Duration

_NOW = Duration()  # wait_for_all_acked with no wait: a poll (0.7 us on Fast DDS)


class CommandLink:
    """
    The link from ``publisher`` to its subscribers.

    :meth:`up` once per cycle before its publish, :meth:`sent` after it.

    ``confirmed``: a subscriber acknowledged a message sent while it was matched, and one is
    still matched. A message sent before the match does not count: with nothing sent to the
    new subscriber, "everything acknowledged" holds vacuously while its half of the match may
    still be pending.
    ``acks_unsupported``: the RMW cannot report acknowledgements (the match alone counts).
    """

    def __init__(self, publisher) -> None:
        self.publisher = publisher
        self.confirmed = False
        self.acks_unsupported = False
        self._matched = False  # a subscriber was matched at the last up()
        self._sent_matched = False  # a message went out while one was matched

    def up(self) -> bool:
        """Return whether the stream may leave rest (about 1 us a cycle)."""
        self._matched = self.publisher.get_subscription_count() > 0
        if not self._matched:
            self.confirmed = self._sent_matched = False
        elif not self.confirmed and self._sent_matched:
            self.confirmed = self._acknowledged()
        return self.confirmed

    def sent(self) -> None:
        """Record that the cycle published, to the subscribers matched at its up()."""
        self._sent_matched = self._sent_matched or self._matched

    def _acknowledged(self) -> bool:
        if self.acks_unsupported:
            return True
        try:
            return bool(self.publisher.wait_for_all_acked(_NOW))
        except Exception:  # noqa: BLE001  rclpy's RCLError / an unsupported-RMW error
            self.acks_unsupported = True
            return True

    def describe(self, topic: str) -> str:
        """Return why the link is not up, for the status line."""
        if not self._matched:
            return f'no subscriber on {topic}: holding at rest until the driver subscribes'
        return (
            f'a subscriber of {topic} has not yet acknowledged the stream (it is still '
            'joining): holding at rest, since it gets the messages it missed at once'
        )
