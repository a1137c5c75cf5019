"""A publish that tolerates the context being shut down under it (ROS layer only)."""


def publish_unless_shutting_down(node, publisher, msg) -> bool:
    """
    Publish `msg`; return False instead of raising when the node's context is shutting down.

    Ctrl-C shuts the context down from the signal handler, possibly while a timer callback
    runs: a failed publish is then part of shutting down, not an error. Any failure while the
    context is still up is re-raised.
    """
    try:
        publisher.publish(msg)
    except Exception:  # noqa: BLE001  (rclpy raises several types here)
        if node.context.ok():
            raise
        return False
    return True
