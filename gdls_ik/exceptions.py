"""Exceptions raised by gdls_ik.

Every error the package raises on bad input derives from :class:`GdlsIkError`, and also from
:class:`ValueError`, so callers may catch either.
"""


class GdlsIkError(ValueError):
    """Base class of all gdls_ik errors."""


class RobotModelError(GdlsIkError):
    """A robot model (built-in name, DH YAML or URDF) is unknown or malformed."""


class InvalidInputError(GdlsIkError):
    """An array passed to the kinematics or a resolver has the wrong shape or is not finite."""


class InvalidParameterError(GdlsIkError):
    """A resolver or tuner parameter is out of its domain (e.g. a negative ``lambda_max``)."""
