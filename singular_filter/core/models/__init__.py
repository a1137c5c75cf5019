"""
Built-in robot models shipped as package data (URDF files beside this module).

``BUILTIN_MODELS`` names them; ``builtin_urdf_path(name)`` returns the file path. The files
are found through ``Path(__file__).parent``, which works from the source tree and from an
installed (non-zipped) package alike.
"""

from __future__ import annotations

import math
from pathlib import Path

from singular_filter.core.errors import ModelError

_HERE = Path(__file__).resolve().parent
_DEG = math.pi / 180.0

#: name -> URDF file name; every model has base frame "base_link" and tip frame "tool".
BUILTIN_MODELS: dict[str, str] = {
    'planar_2link': 'planar_2link.urdf',
    'puma560': 'puma560.urdf',
}

#: Initial joint positions [rad] of the simulator for each built-in model (away from any
#: singularity, inside every position limit). The PUMA's is central: a twist along or about
#: any base axis, either sign, runs 20 cm (0.6 rad) before the damping zone of the default
#: settings and of the paper's (test_demo_scenario checks 10 cm and 0.3 rad; the demo starts
#: from a pose of its own, near the wrist singularity it crosses).
HOME_POSES: dict[str, tuple[float, ...]] = {
    'puma560': tuple(a * _DEG for a in (0.0, -30.0, 195.0, 0.0, 60.0, 0.0)),
    'planar_2link': tuple(a * _DEG for a in (30.0, 90.0)),
}


def builtin_urdf_path(name: str) -> Path:
    """Path of the URDF of built-in model ``name`` (one of ``BUILTIN_MODELS``)."""
    try:
        filename = BUILTIN_MODELS[name]
    except KeyError:
        raise ModelError(
            f'unknown built-in model {name!r}: choose one of {sorted(BUILTIN_MODELS)}'
        ) from None
    path = _HERE / filename
    if not path.is_file():
        raise ModelError(
            f'built-in model {name!r}: file {path} is missing; the package data was not '
            'installed (install singular_filter/core/models/*.urdf with the package)'
        )
    return path
