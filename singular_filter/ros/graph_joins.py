"""
Which nodes joined or left the ROS graph lately: the likely cause of a stale joint state.

Fast DDS's shared-memory transport (the default of Jazzy's rmw_fastrtps_cpp) makes a running
publisher wait while it opens the port of a participant that is starting: a driver's
``joint_states`` stop for a third of a second whenever someone runs ``ros2 topic echo``,
``ros2 node list`` or rqt (README, "DDS transport"). The filter cannot prevent that in a
process that is not its own, but it can say so: `GraphChanges` dates the nodes that appear
in the graph and those that leave it, and a stale joint state within `COINCIDENCE` s of one
is reported with its likely cause and the fix (`advice`). Wall time (monotonic), not the node
clock: nodes come and go in real time, also while a simulated clock is paused.
"""

from __future__ import annotations

from collections import deque

#: s between polls of the node's graph (a poll reads the local graph cache: about 7 us)
POLL_PERIOD = 0.5
#: s either side of a stale joint state's onset within which a change counts as its likely
#: cause: the stall begins at discovery, the joined node's name may arrive a little later,
#: and polls are POLL_PERIOD apart
COINCIDENCE = 1.5


def full_names(names_and_namespaces) -> list[str]:
    """Return ``/namespace/name`` for each ``(name, namespace)``, as ``ros2 node list`` does."""
    return [f'{ns.rstrip("/")}/{name}' for name, ns in names_and_namespaces]


def advice(publishers: list[str]) -> str:
    """Return the likely cause and what to set, naming the ``joint_states`` publishers."""
    who = ', '.join(publishers) if publishers else 'the joint_states publisher (the driver)'
    return (
        "on Fast DDS's shared-memory transport (its default) a publisher waits while it opens "
        f"a new participant's port. If {who} runs on it, run it without shared memory: "
        'FASTDDS_BUILTIN_TRANSPORTS=UDPv4 in its environment, or, under '
        'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT '
        'with FASTRTPS_DEFAULT_PROFILES_FILE=<share/singular_filter>/config/'
        'fastdds_udp_loopback.xml (README, "DDS transport"); the launch files do this for '
        'the nodes they start (dds:=auto)'
    )


class GraphChanges:
    """
    The graph's nodes as last polled, and when each one was first seen there or gone.

    The first poll is the baseline: what was there before this node started is not a join.
    Leaves count too: a ``ros2 topic echo --once`` is gone a second after it joined, and the
    stale onsets measured beside such processes were mostly 3.0 s apart (Fast DDS's default
    announcement period), not only right at a join.
    """

    def __init__(self, keep: float = 10.0) -> None:
        self._known: set[str] | None = None
        self._events: deque[tuple[float, str]] = deque()  # (time, 'joined /x' or 'left /x')
        self._keep = keep  # s an event is remembered

    def observe(self, now: float, names) -> None:
        """Record the fully qualified node ``names`` in the graph at ``now`` [s]."""
        names = set(names)
        if self._known is not None:
            self._events.extend((now, f'{name} joined') for name in sorted(names - self._known))
            self._events.extend((now, f'{name} left') for name in sorted(self._known - names))
        self._known = names
        while self._events and self._events[0][0] < now - self._keep:
            self._events.popleft()

    def changes_near(self, t: float, window: float = COINCIDENCE) -> list[str]:
        """Return the joins and leaves seen within ``window`` s of ``t``, oldest first."""
        return [event for seen, event in self._events if abs(seen - t) <= window]
