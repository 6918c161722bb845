"""Errors raised for bad input.

Every error a user can cause derives from :class:`CablekitError`; its message
names the file or argument and what was expected, on one line. The CLI prints
it to stderr and exits with status 2.
"""


class CablekitError(Exception):
    """Base class of every error caused by bad input or a bad setting."""


class FormatError(CablekitError):
    """A file or folder on disk does not follow the expected format."""


class InputError(CablekitError):
    """An argument (array shape, value, option) is not what was expected."""


class MissingDependencyError(CablekitError):
    """An optional dependency is needed; the message says what to install."""
