"""Find the package's configuration files, in a source checkout or an installed share."""

from __future__ import annotations

from pathlib import Path

PACKAGE = 'singular_filter'


def config_file(*parts: str) -> Path | None:
    """
    Return ``config/<parts>`` of a checkout or of an install, or None if neither has it.

    A colcon (or wheel) install puts the files in ``<prefix>/share/singular_filter/config``;
    a source checkout (editable install) has them in ``config/`` beside the package.
    """
    here = Path(__file__).resolve()
    candidates = [here.parents[1] / 'config' / Path(*parts)]
    candidates += [p / 'share' / PACKAGE / 'config' / Path(*parts) for p in here.parents]
    return next((c for c in candidates if c.is_file()), None)
