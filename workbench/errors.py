"""The workbench's exceptions: one base class, one subclass per kind of failure.

Every error a user can provoke with bad input is a :class:`WorkbenchError`, so
``except WorkbenchError`` catches all of them and nothing else.  The subclasses
that describe bad input also derive from :class:`ValueError`, the Python
convention for "the argument is wrong".
"""

__all__ = [
    "WorkbenchError",
    "InputError",
    "DimensionError",
    "ModelError",
    "MocapError",
    "SolverError",
    "StudyError",
    "OutputFolderError",
]


class WorkbenchError(Exception):
    """Base class of every error raised by the workbench."""


class InputError(WorkbenchError, ValueError):
    """An argument, field or sample is invalid (NaN, out of range, wrong order)."""


class DimensionError(InputError):
    """Two dimensions that must agree do not (system output, reference, Q, ...)."""


class ModelError(WorkbenchError, ValueError):
    """A model file (SDF) is missing, malformed, or not the kind of model asked for."""


class MocapError(WorkbenchError, ValueError):
    """A motion-capture file is truncated, malformed or inconsistent."""


class SolverError(WorkbenchError):
    """A solver is unknown, unavailable, or did not produce a usable result."""


class StudyError(WorkbenchError):
    """A study could not produce its outputs."""


class OutputFolderError(InputError):
    """A study's ``--out`` names a place it must not write to (not its own results folder) or cannot."""
