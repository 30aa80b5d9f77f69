"""Exceptions raised by pfields.

Every error pfields raises for bad input is a subclass of both ``PFieldsError``
and the built-in ``ValueError`` or ``TypeError``, so ordinary
``except ValueError`` handlers keep working.
"""

from __future__ import annotations

__all__ = ["FileFormatError", "InvalidInputError", "InvalidTypeError", "PFieldsError"]


class PFieldsError(Exception):
    """Base class of every exception raised by pfields."""


class InvalidInputError(PFieldsError, ValueError):
    """An argument has the right type but a wrong value or shape."""


class InvalidTypeError(PFieldsError, TypeError):
    """An argument has the wrong type."""


class FileFormatError(PFieldsError, ValueError):
    """A file does not hold what pfields expects (keys, shapes, conventions)."""
