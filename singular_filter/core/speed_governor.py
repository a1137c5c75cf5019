"""
Slow the tip down in time where the filter's solution changes faster than the stream may.

Near a singularity the filtered joint speeds θ̇*(q, ẋ) turn quickly even under a constant
twist: the change per cycle is ∂θ̇*/∂q · θ̇ T. Both factors scale with the twist: for a twist
s ẋ the solution is about s θ̇* and the joints move about s times as fast, so the change per
cycle scales as s². When it exceeds what the stream may change per cycle (the step box B of
core.command_shaper.StreamLimits), the shaper lags and the command leaves the filter's
solution: the tip leaves its line. The governor prevents that by time scaling, the one
uniform slow-down of the order that gives way (hard limits hold; then the non-singular task;
then the singular part, which the filter's damping gives up; then the posture; uniform
slow-down last): it keeps the path and the direction and gives up tip speed only.

Per cycle, with the same operator command as the last cycle (a change of command is the
shaper's ramp, not the pose's doing): the pose-induced change at the current scale is
d = θ̇*_k − (s_k / s_{k−1}) θ̇*_{k−1}, and its demand at full speed is
G = max_i |d_i| / (share · B_i) / s_k² (the s² law). A peak hold H = max(G, (1 − decay) H)
remembers the largest recent demand, and the next scale is 1/√H, at once when that is lower
and by at most a factor ``1 + recovery`` per cycle when higher. ``share`` leaves the rest of
B to the shaper's own ramps; the hold stops the scale from recovering between two cycles of
a passage whose demand comes and goes. On the PUMA's wrist crossing with 10 rad/s² on every
joint the largest angle between the command's tip motion and the filter's solution is 33.8°
(``python -m benchmarks.command_limits``), for about 0.3 s where the damping ends.
"""

from __future__ import annotations

import math

import numpy as np
from singular_filter.core.errors import ConfigError

#: the smallest scale: the tip crawls rather than stops where the pose demands the most
MIN_SCALE = 1e-3


class SpeedGovernor:
    """The time-scaling factor s ∈ [MIN_SCALE, 1] for the operator's twist (module docstring)."""

    __slots__ = ('_B', 'share', 'recovery', 'decay', 'scale', '_last', '_last_scale', '_hold')

    def __init__(self, step_box, share: float = 0.5, recovery: float = 0.02,
                 decay: float = 0.01) -> None:
        if not (0.0 < share <= 1.0):
            raise ConfigError(f'share must lie in (0, 1], got {share}')
        if not (math.isfinite(recovery) and recovery > 0.0):
            raise ConfigError(f'recovery must be a finite factor > 0, got {recovery}')
        if not (0.0 < decay <= 1.0):
            raise ConfigError(f'decay must lie in (0, 1], got {decay}')
        self._B = np.asarray(step_box, dtype=float)
        self.share = float(share)
        self.recovery = float(recovery)
        self.decay = float(decay)
        self.reset()

    def reset(self) -> None:
        """Forget the last solution and the demand; return to full speed (after a stop)."""
        self.scale = 1.0
        self._last = None
        self._last_scale = 1.0
        self._hold = 0.0

    def observe(self, target: np.ndarray, same_command: bool) -> float:
        """
        Take this cycle's filter solution (computed at :attr:`scale`); return the next scale.

        ``same_command``: the operator's command equals the last cycle's, so the change of the
        solution is the pose's doing.
        """
        s = self.scale
        last, self._last = self._last, target
        last_scale, self._last_scale = self._last_scale, s
        if not same_command or last is None:
            return s
        drift = target - (s / last_scale) * last
        demand = float(np.max(np.abs(drift) / (self.share * self._B))) / (s * s)
        self._hold = max(demand, (1.0 - self.decay) * self._hold)
        wanted = 1.0 if self._hold <= 1.0 else 1.0 / math.sqrt(self._hold)
        self.scale = max(MIN_SCALE, min(wanted, s * (1.0 + self.recovery)))
        return self.scale
