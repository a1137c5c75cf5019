"""
Whether a subscriber of the command topic takes the stream live: the filter's gate on motion.

A driver that joins (or restarts) while this node publishes is matched by DDS in two halves.
When the writer's half comes first, what it sends is dropped by the reader, which does not
know the writer yet; once the reader's half matches, the reliable protocol resends the
writer's history (the publisher's depth, 10 messages) at once. A driver that holds the last
message (a JointGroupVelocityController) then sees 10 cycles of the stream in one sample: a
step of several cycles' worth, over its acceleration limit if the stream was ramping. Measured
with the strict simulator in its own process, filter and simulator started together beside two
busy loops: the burst came 11 messages, 3-38 ms old at their source, inside 1 ms, and faulted
the arm in 2 of 8 starts (``ros2 launch singular_filter sim.launch.py`` faulted the same way).

So the filter leaves rest only once the link is up: a subscriber is matched and has
acknowledged everything sent so far (the resent history included). The history it replays is
then all rest. Once up the link stays up while any subscriber is matched, so a
``ros2 topic echo`` joining never stops the arm; with no subscriber left (the driver gone),
the stream brakes to rest and waits for the next one. An RMW that cannot report
acknowledgements (rmw_zenoh in Jazzy) gates on the match alone.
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
