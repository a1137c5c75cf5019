"""
Exceptions of singular_filter: one base, one subclass per kind of failure.

Every message names the offending quantity, its value or shape, and the fix.
"""


class SingularFilterError(Exception):
    """Base of every error this package raises on purpose."""


class ShapeError(SingularFilterError, ValueError):
    """An array has the wrong shape; the message prints expected and actual shapes."""


class ConfigError(SingularFilterError, ValueError):
    """A configuration value (solver setting, parameter, model choice) is invalid."""


class ModelError(SingularFilterError):
    """A robot model cannot be loaded or used (bad URDF, unknown frame, empty chain)."""


class InputError(SingularFilterError, ValueError):
    """A run-time input (command, joint state) is unusable: non-finite, absurd, inconsistent."""
