"""Exceptions raised by pfields.

Every error pfields raises for bad input is a subclass of both ``PFieldsError``
and the built-in ``ValueError``, ``TypeError`` or ``IndexError``, so ordinary
``except ValueError`` handlers keep working. docs/reliability.md lists what each public
function raises.
"""

from __future__ import annotations

__all__ = [
    "FileFormatError",
    "InvalidIndexError",
    "InvalidInputError",
    "InvalidTypeError",
    "PFieldsError",
]


class PFieldsError(Exception):
    """Base class of every exception raised by pfields."""


class InvalidInputError(PFieldsError, ValueError):
    """An argument has the right type but a wrong value or shape."""


class InvalidTypeError(PFieldsError, TypeError):
    """An argument has the wrong type."""


class FileFormatError(PFieldsError, ValueError):
    """A file does not hold what pfields expects (keys, shapes, conventions)."""


class InvalidIndexError(PFieldsError, IndexError):
    """An index of a field is out of range or not an index.

    Raised by [`PerspectiveField`][pfields.PerspectiveField]'s indexing; an ``IndexError``,
    so iteration over a field's rows stops where it should.
    """
