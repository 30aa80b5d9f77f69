"""Exceptions raised by pfields.

Every error pfields raises for bad input is a subclass of both ``PFieldsError``
and the built-in ``ValueError``, ``TypeError`` or ``IndexError``, so ordinary
``except ValueError`` handlers keep working; a missing optional package is a
``MissingDependencyError``, also an ``ImportError``. docs/reliability.md lists what each
public function raises.
"""

from __future__ import annotations

__all__ = [
    "FileFormatError",
    "InvalidIndexError",
    "InvalidInputError",
    "InvalidTypeError",
    "MissingDependencyError",
    "PFieldsError",
    "PFieldsWarning",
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


class MissingDependencyError(PFieldsError, ImportError):
    """An optional package that a feature needs is not installed.

    An ``ImportError`` too, so ``except ImportError`` handlers keep working. The message
    says what to install; the command line prints it as one line with exit status 2.

    Attributes
    ----------
    extra : str
        The pfields extra that installs the package (``"opencv"``:
        ``pip install "pfields[opencv]"``).
    """

    def __init__(self, message: str, *, extra: str) -> None:
        super().__init__(message)
        self.extra = extra


class PFieldsWarning(UserWarning):
    """Something pfields read past without failing (e.g. an EXIF block it cannot trust).

    The message is one line naming the file and what was ignored.
    """
