"""
One ``~/set_parameters`` request at a time: the hook that lets a node check a request as a set.

rclpy's parameter service runs the node's on-set callbacks once per parameter of a
``SetParameters`` request, and ``ros2 param load`` sends a whole dump in one such request,
in the file's (alphabetical) order. A rule between two parameters (``estimator: norm`` needs
``singular_directions: 1``) would then refuse the first of a pair that is consistent once
both are set. :class:`RequestScope` wraps the service's callback so that the node knows when
a request is open and is called once it has been served, with the request and the response:
a node can hold a change that only the rest of the request can make consistent, and, when
the request ends inconsistent, revert it and turn its result into a refusal.

Outside a request (a direct ``Node.set_parameters`` call in-process) ``open`` is False, so
nothing is held and every change is checked on its own, as before.
"""

from __future__ import annotations

from typing import Callable

from rcl_interfaces.srv import SetParameters
from rclpy.node import Node


class RequestScope:
    """
    Wrap ``node``'s ``~/set_parameters`` service; ``open`` is True while a request is served.

    ``on_served(request, response)`` runs after rclpy has handled every parameter of the
    request and returns the response to send (it may change its results).
    """

    def __init__(self, node: Node, on_served: Callable) -> None:
        self.open = False
        self._on_served = on_served
        services = [s for s in node.services if s.srv_type is SetParameters]
        if len(services) != 1:  # parameter services off: no requests to scope
            return
        service = services[0]
        inner = service.callback

        def callback(request, response):
            self.open = True
            try:
                response = inner(request, response)
            finally:
                self.open = False
            return self._on_served(request, response)

        service.callback = callback
