"""The one exception type for mistakes in what a user gave kinerr, and the
one warning type for what kinerr tells the user.

A :class:`KinerrError` carries a message meant for the user, in one line. The
command-line interface prints it as ``kinerr: error: <message>`` and exits with
status 2; anything else that escapes is a bug in kinerr, not a user error.
A :class:`KinerrNote` is printed as ``kinerr: note: <message>``.
"""


class KinerrError(ValueError):
    """A user error: bad robot file, bad command-line value, unknown name."""


class KinerrNote(RuntimeWarning):
    """Something kinerr tells the user once and goes on: a slower route taken
    because a fast one is missing. The command-line interface prints it as one
    line, ``kinerr: note: <message>``; in Python it is a warning."""
