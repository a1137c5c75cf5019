"""
The simulated driver: what one driver sample costs, and what strict mode says of today's output.

    .venv/bin/python -m benchmarks.driver_model

Prints, per command interface, the wall time of one driver sample of
:class:`~singular_filter.core.driver_model.DriverModel` on the PUMA (median of 5 runs of 2000
samples; the share of a core a simulator at 1 kHz spends on it follows), then the first
violation strict mode finds in the filter's unshaped output for a 5 cm/s key press along x at
the home pose (the core TeleopController, as the node computes it), held from rest and
sent at 250 Hz, read by a driver at 250 Hz and at 1 kHz with config/limits/puma560.yaml.
"""

from __future__ import annotations

from pathlib import Path
import statistics
import time

import numpy as np
from singular_filter.core.controller import TeleopController
from singular_filter.core.driver_limits import resolve_driver_limits
from singular_filter.core.driver_model import DriverModel
from singular_filter.core.joint_limits_file import read_joint_limits
from singular_filter.core.joint_trajectory import TrajectoryPoints
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import HOME_POSES
from singular_filter.ros import filter_config

PUMA_LIMITS = Path(__file__).resolve().parents[1] / 'config' / 'limits' / 'puma560.yaml'


def _model(kin, limits, rate, interface='velocity'):
    model = DriverModel(kin.lower, kin.upper, HOME_POSES['puma560'], limits, rate, interface,
                        command_timeout=10.0)  # fmt: skip
    model.advance(0.0)
    return model


def sample_cost(kin, limits, interface: str, samples: int = 2000) -> float:
    """Return the median wall time [s] of one driver sample, a command every fourth one."""
    home = np.array(HOME_POSES['puma560'])
    runs = []
    for _ in range(5):
        model = _model(kin, limits, 1000.0, interface)
        start = time.perf_counter()
        for k in range(1, samples + 1):
            t = k * 1e-3
            if k % 4 == 1:
                if interface == 'velocity':
                    model.set_velocity(np.full(kin.n, 1e-3 * min(k, 100) / 100), t - 5e-4)
                elif interface == 'position':
                    model.set_position(home + 1e-7 * k, t - 5e-4)
                else:
                    points = TrajectoryPoints([0.02, 0.2], [home + 1e-7 * k, home + 2e-7 * k],
                                              np.zeros((2, kin.n)), np.zeros((2, kin.n)))
                    model.set_trajectory(points, t - 5e-4)
            model.advance(t)
        runs.append((time.perf_counter() - start) / samples)
    return statistics.median(runs)


def key_press_fault(kin, limits, rate: float):
    """Return the first violation of today's key-press step stream read at ``rate`` Hz."""
    config = filter_config.build_config({'robot_model': 'puma560'}, kin)
    q0 = np.array(HOME_POSES['puma560'])
    qdot = TeleopController(kin, config).update(q0, [0.05, 0, 0, 0, 0, 0], 'base').qdot
    model = _model(kin, limits, rate)
    for k in range(1, int(rate) + 1):
        t = k / rate
        if (k - 1) % int(rate / 250) == 0:
            model.set_velocity(qdot, t - 0.5 / rate)
        model.advance(t)
        if model.faulted:
            return model.fault
    return None


def main() -> None:
    kin = ArmKinematics.from_builtin('puma560')
    file = read_joint_limits(str(PUMA_LIMITS), kin.joint_names)
    limits = resolve_driver_limits(kin.velocity_limits, file).limits
    for interface in ('velocity', 'position', 'trajectory'):
        cost = sample_cost(kin, limits, interface)
        print(f'{interface:10s} {cost * 1e6:7.1f} us per driver sample '
              f'({cost * 1e3 * 100:.1f} % of a core at 1 kHz)')  # fmt: skip
    for rate in (250.0, 1000.0):
        fault = key_press_fault(kin, limits, rate)
        print(f'key press 5 cm/s, driver at {rate:g} Hz: '
              f'{fault.describe(kin.joint_names) if fault else "no fault"}')  # fmt: skip


if __name__ == '__main__':
    main()
