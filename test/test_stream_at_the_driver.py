"""
The command stream through each interface's encoder into the strict driver model, in step.

No transport: every message reaches the driver at its send time, and the driver samples at
its own rate (core.driver_model, strict: the first sample over a limit faults it). Random
key sequences on the PUMA with its limits file, singular poses included, for the velocity,
position and trajectory interfaces and driver rates of 250 Hz and 1 kHz: the driver never
faults, and the arm ends at rest.
"""

from pathlib import Path

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
from singular_filter.core.command_output import (
    OutputLimits,
    OutputSettings,
    PositionCommand,
    TrajectoryCommand,
)
from singular_filter.core.command_stream import CommandStream
from singular_filter.core.driver_limits import resolve_driver_limits
from singular_filter.core.driver_model import DriverModel
from singular_filter.core.joint_trajectory import TrajectoryPoints
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.ros import filter_config
from test_command_stream import KEYS, POSES

PUMA = ArmKinematics.from_builtin('puma560')
LIMITS = str(Path(__file__).resolve().parents[1] / 'config' / 'limits' / 'puma560.yaml')
RATE = 250.0
T = 1.0 / RATE


def setup(interface: str, driver_rate: float, q0):
    values = {'rate_hz': RATE, 'driver_rate_hz': driver_rate, 'command_interface': interface,
              'joint_limits_file': LIMITS}
    c = filter_config.build_configs(values, PUMA)
    stream = CommandStream(PUMA, c.controller, c.stream, T)
    limits, file = c.limits, c.file
    own = resolve_driver_limits(PUMA.velocity_limits, file).limits  # the driver's own copy
    driver = DriverModel(PUMA.lower, PUMA.upper, q0, own, driver_rate, interface, 'strict',
                         command_timeout=1.0)
    return stream, driver, OutputLimits(limits.acceleration, limits.jerk)


def run(interface, driver_rate, pose, plan):
    q = POSES[pose].copy()
    stream, driver, out_limits = setup(interface, driver_rate, q)
    encoder = {'position': PositionCommand, 'trajectory': TrajectoryCommand}.get(interface)
    encoder = encoder(OutputSettings(), PUMA.n) if encoder else None
    sent = np.zeros(PUMA.n)
    k = 0
    steps = [(key, cycles) for key, cycles in plan] + [(0, 400)]
    for key, cycles in steps:
        for _ in range(cycles):
            t = k * T  # sent on the driver's grid (a late one is the transport's doing)
            k += 1
            out = stream.update(q, KEYS[key], 'base', 0.0)
            v = out.qdot
            if interface == 'velocity':
                driver.set_velocity(v, t)
            elif interface == 'position':
                driver.set_position(encoder.update(v, q, T), t)
            else:
                pts = encoder.update(v, (v - sent) / T, q, T, out_limits)
                driver.set_trajectory(TrajectoryPoints(pts.times, pts.positions, pts.velocities,
                                                       pts.accelerations), t)
            sent = v
            sample = driver.advance(t + 1e-9)  # the samples up to now, this message's included
            assert not driver.faulted, driver.first_violation
            q = sample.q
    return stream, driver


plans = st.lists(st.tuples(st.integers(0, len(KEYS) - 1), st.integers(1, 60)),
                 min_size=1, max_size=4)


# a position controller must be fed at its own rate: the node refuses a faster driver
@pytest.mark.parametrize('interface,driver_rate', [
    ('velocity', 250.0), ('velocity', 1000.0), ('position', 250.0),
    ('trajectory', 250.0), ('trajectory', 1000.0),
])
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(pose=st.sampled_from(sorted(POSES)), plan=plans)
def test_the_strict_driver_never_faults(interface, driver_rate, pose, plan):
    stream, driver = run(interface, driver_rate, pose, plan)
    assert driver.faults == 0
    assert stream.at_rest
