"""
Whether a subscriber of the command topic takes the stream live: the filter's gate on motion.

A driver that joins (or restarts) while this node publishes can be sent, as DDS completes
the match, the writer's recent history (up to the publisher's depth, 10 messages) all at
once. A driver that holds the last message (a JointGroupVelocityController) then sees
several cycles of the stream in one sample: a step over its acceleration limit if the stream
was ramping. Filter and strict simulator started together with a twist commanded (``python
-m benchmarks.driver_join``, README "Commands a real arm accepts"): without this gate 6 of
24 starts faulted the arm, each on such a replay (10-11 messages, up to 39 ms old, received
within 2 ms) with motion in it; ``ros2 launch singular_filter sim.launch.py`` faulted the
same way in CI. With it: 0 of 24, the replays all rest.

So the filter leaves rest only once the link is up: a subscriber is matched, and every
matched one has acknowledged a message sent while it was matched, so it holds everything
before it (the resent history included), and that history is all rest. A subscriber that
joins while the stream is at rest must do the same before the next motion (a driver that
restarts finds the filter at rest: it stopped on the stale joint states). One that joins a
moving stream does not stop it, so a ``ros2 topic echo`` never brakes the arm; a driver
joining a moving stream (a recorder took it first) would be sent its history at once, and
this node cannot tell a driver from a recorder. With no subscriber left (the driver gone) the
stream brakes to rest and waits for the next one. A matched reader that never acknowledges (a
process stopped or killed, until DDS's lease on it runs out) keeps the arm at rest: the safe
side. An RMW that cannot report acknowledgements gates on the match alone, with a warning.
"""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

_NOW = Duration()  # wait_for_all_acked with no wait: a poll


class CommandLink:
    """
    The link from ``publisher`` to its subscribers.

    :meth:`up` once per cycle before its publish, :meth:`sent` after a publish.
    ``confirmed``: every matched subscriber acknowledged a message sent while it was matched;
    ``subscribers``: how many were matched at the last :meth:`up`.
    A message sent before the match does not count: with nothing sent to a new subscriber,
    "everything acknowledged" holds vacuously while its half of the match may still be
    pending. ``acks_unsupported``: the RMW cannot report acknowledgements (the match alone
    counts; ``logger`` is warned once).
    """

    def __init__(self, publisher, logger=None) -> None:
        self.publisher = publisher
        self.confirmed = False
        self.acks_unsupported = False
        self._logger = logger
        self.subscribers = 0  # matched at the last up()
        self._sent_matched = False  # a message went out since the last join at rest

    def up(self, at_rest: bool) -> bool:
        """Return whether the stream may leave rest (``at_rest``: it is at rest now)."""
        count = self.publisher.get_subscription_count()
        joined = count > self.subscribers
        self.subscribers = count
        if count == 0 or (joined and at_rest):
            self.confirmed = self._sent_matched = False  # the newcomer must take the stream
        elif not self.confirmed and self._sent_matched:
            self.confirmed = self._acknowledged()
        return self.confirmed

    def sent(self) -> None:
        """Record that the cycle published, to the subscribers matched at its up()."""
        self._sent_matched = self._sent_matched or self.subscribers > 0

    def _acknowledged(self) -> bool:
        if self.acks_unsupported:
            return True
        try:
            return bool(self.publisher.wait_for_all_acked(_NOW))
        except _rclpy.RCLError as exc:  # e.g. RMW_RET_UNSUPPORTED
            self.acks_unsupported = True
            if self._logger is not None:
                self._logger.warning(
                    f'{self.publisher.topic_name}: the RMW cannot report acknowledgements '
                    f'({exc}); the stream leaves rest once a subscriber is matched, and a '
                    'driver that joins may be sent its missed messages at once'
                )
            return True

    def describe(self) -> str:
        """Return why the link is not up, for the status line."""
        topic = self.publisher.topic_name  # resolved, as the graph names it
        if self.subscribers == 0:
            return f'no subscriber on {topic}: holding at rest until the driver subscribes'
        return (
            f'a subscriber of {topic} has not yet acknowledged the stream (still joining, or '
            'gone without leaving): holding at rest, since a joining subscriber is sent the '
            'messages it missed at once'
        )
