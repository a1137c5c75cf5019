"""
Which components of the tip twist are commanded, and in what units.

A task space picks m of the six twist components [vx vy vz wx wy wz] (m <= n joints) and
scales the angular ones by a characteristic length L [m]:

    x = S W [v; w],      J_task = S W J6,      W = diag(1, 1, 1, L, L, L),

with S the (m, 6) row selector. Every task coordinate is then in m/s, and every singular
value of J_task is a length per radian [m/rad], so the paper's damping threshold epsilon
and maximum damping lambda (eqs. 24-28) compare a wrist singularity and an elbow singularity
on one scale.

Choosing L: it is the distance over which a rotation error matters as much as a translation
error — one radian of tool rotation counts like L metres of tool travel. Take the tool length,
or the distance from the wrist centre to the tool point: about 0.1-0.3 m for a 1 m arm.
L = 1 m reproduces the unscaled Jacobian (the paper's choice); a larger L makes the filter
protect orientation more, a smaller one less.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Iterable

import numpy as np
from singular_filter.core.errors import ConfigError, ShapeError

#: The six twist components, in the row order of ``ArmKinematics.jacobian``.
AXES: tuple[str, ...] = ('vx', 'vy', 'vz', 'wx', 'wy', 'wz')


@dataclass(frozen=True)
class TaskSpace:
    """
    Selected twist axes (canonical order) and the characteristic length L [m].

    See the module docstring for the maths and for how to choose L.
    """

    axes: tuple[str, ...] = AXES
    characteristic_length: float = 1.0

    def __post_init__(self) -> None:
        axes = self.axes
        if isinstance(axes, str):
            raise ConfigError(
                f'task axes {axes!r} given as one string: use TaskSpace.parse({axes!r})'
            )
        axes = tuple(str(a).strip() for a in axes)
        unknown = [a for a in axes if a not in AXES]
        if unknown:
            raise ConfigError(
                f'task axes {list(axes)}: unknown {unknown}; choose among {", ".join(AXES)}'
            )
        if not axes:
            raise ConfigError(f'task axes are empty: select at least one of {", ".join(AXES)}')
        dups = sorted({a for a in axes if axes.count(a) > 1})
        if dups:
            raise ConfigError(f'task axes {list(axes)} repeat {dups}: name each axis once')
        L = self.characteristic_length
        try:
            L = float(L)
        except (TypeError, ValueError):
            raise ConfigError(
                f'characteristic_length={L!r} is not a number: give a length in metres, e.g. 0.2'
            ) from None
        if not (math.isfinite(L) and L > 0.0):
            raise ConfigError(
                f'characteristic_length={L!r} m must be finite and > 0, e.g. 0.2 '
                '(tool length) or 1.0 (unscaled)'
            )
        canonical = tuple(a for a in AXES if a in axes)
        object.__setattr__(self, 'axes', canonical)
        object.__setattr__(self, 'characteristic_length', L)
        rows = np.array([AXES.index(a) for a in canonical], dtype=np.intp)
        scale = np.array([1.0 if r < 3 else L for r in rows])
        rows.setflags(write=False)
        scale.setflags(write=False)
        object.__setattr__(self, '_rows', rows)
        object.__setattr__(self, '_scale', scale)

    @classmethod
    def parse(cls, spec: str | Iterable[str], characteristic_length: float = 1.0) -> 'TaskSpace':
        """From "vx,vy" (commas and/or spaces) or a list of axis names."""
        if isinstance(spec, str):
            names = tuple(s for s in spec.replace(',', ' ').split() if s)
        else:
            names = tuple(spec)
        return cls(names, characteristic_length)

    @property
    def m(self) -> int:
        """Return the number of task coordinates."""
        return len(self.axes)

    @property
    def rows(self) -> np.ndarray:
        """Return the indices of the selected rows of the 6-row Jacobian."""
        return self._rows

    def validate_for(self, n: int) -> None:
        """Raise ConfigError unless the task has at most n coordinates (n = number of joints)."""
        if self.m > n:
            raise ConfigError(
                f'task has {self.m} axes but the arm has {n} joints: select task axes '
                "(parameter task_axes), e.g. 'vx,vy' for a planar arm"
            )

    def select(self, J6: np.ndarray) -> np.ndarray:
        """Task Jacobian (m, n) = S W J6 from the (6, n) twist Jacobian."""
        J6 = np.asarray(J6, dtype=float)
        if J6.ndim != 2 or J6.shape[0] != 6:
            raise ShapeError(f'J6 has shape {J6.shape}, expected (6, n): rows [vx vy vz wx wy wz]')
        return J6[self._rows] * self._scale[:, None]

    def twist_to_task(self, v3, w3) -> np.ndarray:
        """Task vector (m,) [m/s] = S W [v; w] from linear v [m/s] and angular w [rad/s]."""
        v3 = np.asarray(v3, dtype=float)
        w3 = np.asarray(w3, dtype=float)
        if v3.shape != (3,) or w3.shape != (3,):
            raise ShapeError(f'v3, w3 have shapes {v3.shape}, {w3.shape}, expected (3,), (3,)')
        return np.concatenate((v3, w3))[self._rows] * self._scale

    def task_to_twist(self, x) -> np.ndarray:
        """Twist (6,) [v m/s; w rad/s] with W^-1 applied and zeros in the unselected axes."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.m,):
            raise ShapeError(
                f'task vector has shape {x.shape}, expected ({self.m},) for {self.axes}'
            )
        out = np.zeros(6)
        out[self._rows] = x / self._scale
        return out
