"""Exceptions and warnings of the ICR core.

Every user error raised by :mod:`icr` is an :class:`IcrError`; those caused by a bad argument are
also :class:`ValueError`. The command line turns each into one line and a non-zero exit code.
"""

from __future__ import annotations


class IcrError(Exception):
    """Base class of the errors raised by :mod:`icr`."""


class MeshError(IcrError, ValueError):
    """The mesh cannot be used: missing or unreadable file, no triangles, NaN coordinates, ..."""


class UnsuitableObjectError(MeshError):
    """The mesh is readable but not one object a hand can grasp: an implausible size (wrong
    units?) or several disjoint bodies."""


class ParameterError(IcrError, ValueError):
    """A parameter is out of its range; the message names it, the range and the value received."""


class NoForceClosureError(IcrError):
    """No frictionless force-closure grasp was found (or none exists) on the object."""


class NearSymmetryError(NoForceClosureError):
    """The object is (nearly) rotationally symmetric: any force-closure grasp would owe its
    quality to the faceting of the mesh only, so none is presented as meaningful."""


class RegionError(IcrError):
    """The requested regions cannot carry their guarantee (e.g. a grasp face outside its zone)."""


class ResultFileError(IcrError, ValueError):
    """A result file is missing, is not JSON, or follows neither ``icr-result/2`` nor the older
    ``icr-result/1``."""


class MeshWarning(UserWarning):
    """The mesh is usable but some answers are estimates (not watertight, winding repaired)."""


def _bound(x) -> str:
    """A range's end as printed: floats to 6 significant digits (0.157639, not
    0.15763882770434445)."""
    return f"{x:.6g}" if isinstance(x, float) else f"{x}"


def check_range(name: str, value, *, low=None, high=None, low_open=False, high_open=False):
    """Raise :class:`ParameterError` unless ``low <= value <= high`` (open ends where asked).

    The message names the argument, the expected range and the value received.
    """
    try:
        ok = value == value  # NaN fails here
        if low is not None:
            ok = ok and (value > low if low_open else value >= low)
        if high is not None:
            ok = ok and (value < high if high_open else value <= high)
    except TypeError:
        ok = False
    if not ok:
        lo = "-inf" if low is None else _bound(low)
        hi = "inf" if high is None else _bound(high)
        left = "(" if low_open or low is None else "["
        right = ")" if high_open or high is None else "]"
        raise ParameterError(f"{name} must be in {left}{lo}, {hi}{right}; got {value!r}")
    return value
