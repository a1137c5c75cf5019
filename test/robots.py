"""
The arms the benchmarks run on: the built-in PUMA 560 and example-robot-data's UR5 and Panda.

A test helper the benchmarks share (``benchmarks.harness.test_helper('robots')``), so that no
test imports ``benchmarks``.

example-robot-data's Python module is not importable here; its URDFs are package data under
``<site-packages>/cmeel.prefix/share/example-robot-data/robots/``. The Panda's tip is
``panda_link8`` (MoveIt Servo's ``ee_frame_name`` for it); its finger joints do not support
that frame, so the chain has the 7 arm joints.

Home poses [rad] are away from every singularity and inside the joint limits.
"""

from __future__ import annotations

from functools import lru_cache
import math
from pathlib import Path
import sysconfig
from typing import NamedTuple

import numpy as np
from singular_filter.core.errors import ModelError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import HOME_POSES


class RobotSpec(NamedTuple):
    """Where a benchmark arm comes from: built-in name or URDF path below the data root."""

    name: str
    builtin: str | None
    urdf: str | None
    base: str | None
    tip: str | None
    home: tuple[float, ...]


ROBOTS: dict[str, RobotSpec] = {
    'puma560': RobotSpec('puma560', 'puma560', None, None, None, HOME_POSES['puma560']),
    'ur5': RobotSpec(
        'ur5',
        None,
        'ur_description/urdf/ur5_robot.urdf',
        'base_link',
        'tool0',
        (0.3, -1.2, 1.5, -1.8, -1.5, 0.4),
    ),
    'panda': RobotSpec(
        'panda',
        None,
        'panda_description/urdf/panda.urdf',
        'panda_link0',
        'panda_link8',
        (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4),
    ),
}


def example_robot_data_root() -> Path:
    """Folder of example-robot-data's robots in this interpreter's site-packages."""
    root = (
        Path(sysconfig.get_paths()['purelib'])
        / 'cmeel.prefix'
        / 'share'
        / 'example-robot-data'
        / 'robots'
    )
    if not root.is_dir():
        raise ModelError(
            f'example-robot-data URDFs not found under {root}: pip install example-robot-data'
        )
    return root


@lru_cache(maxsize=None)
def load(name: str) -> ArmKinematics:
    """Return the ArmKinematics of benchmark arm `name` (one of ROBOTS)."""
    spec = ROBOTS[name]
    if spec.builtin is not None:
        return ArmKinematics.from_builtin(spec.builtin)
    return ArmKinematics.from_urdf_file(
        example_robot_data_root() / spec.urdf, base_frame=spec.base, tip_frame=spec.tip
    )


def home(name: str) -> np.ndarray:
    return np.array(ROBOTS[name].home, dtype=float)
