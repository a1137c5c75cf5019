"""
The floor plus the least work of a damped least-squares teleop node in Python.

:mod:`benchmarks.floor_node` (its entities, executor and publishes, unchanged) with a tick
that computes what any damped least-squares teleop node must compute with the design card's
dependencies (numpy, Pinocchio): the PUMA 560's base-frame Jacobian at the last joint state
(one Pinocchio call), A = J Jᵀ + λ²I, one numpy solve A y = ẋ and θ̇ = Jᵀ y into the
command. No estimate of the minimum singular value, no limits, no checks, no diagnostics:
a lower bound on what the filter's cycle can cost in Python. In the node-loop benchmark
(``--nodes floor dls_floor filter``) it tells what is the method's cost from what is the
language's: the filter's CPU target against the floor can be no tighter than this node's.
``python -m benchmarks.dls_floor_node --ros-args -p rate_hz:=250.0``
"""

from __future__ import annotations

import sys

from benchmarks.floor_node import FloorNode, main as spin_floor
from geometry_msgs.msg import Twist
import numpy as np
import pinocchio as pin
from singular_filter.core.models import builtin_urdf_path

DAMPING = 1e-4  # λ² [m²]: any constant, its value costs nothing


class LeastDls:
    """One damped least-squares step of the PUMA 560: a Jacobian, a solve, a product."""

    def __init__(self) -> None:
        self._model = pin.buildModelFromUrdf(str(builtin_urdf_path('puma560')))
        self._data = self._model.createData()
        self._tip = self._model.getFrameId('tool', pin.FrameType.BODY)
        self._ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._xdot = np.zeros(6)

    def step(self, position, twist: Twist, out: np.ndarray) -> None:
        """Write θ̇ = Jᵀ (J Jᵀ + λ²I)⁻¹ ẋ into `out`, at the joint positions `position`."""
        q = np.frombuffer(position, dtype=float)[:self._model.nq]
        J = pin.computeFrameJacobian(self._model, self._data, q, self._tip, self._ref)
        x = self._xdot
        x[0], x[1], x[2] = twist.linear.x, twist.linear.y, twist.linear.z
        x[3], x[4], x[5] = twist.angular.x, twist.angular.y, twist.angular.z
        A = J @ J.T
        A.flat[::7] += DAMPING
        out[:] = J.T @ np.linalg.solve(A, x)


class DlsFloorNode(FloorNode):
    """The floor node whose command is the least damped least-squares step."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._dls = LeastDls()

    def _on_tick(self) -> None:
        if self._joint is not None:
            self._dls.step(self._joint.position, self._twist, self._cmd_view)
        self._cmd_msg.data = self._cmd_buf
        self._cmd_pub.publish(self._cmd_msg)
        self._state_msg.data = self._state_buf
        self._state_pub.publish(self._state_msg)


if __name__ == '__main__':
    sys.exit(spin_floor(node_class=DlsFloorNode))
