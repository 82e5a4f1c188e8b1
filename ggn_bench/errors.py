"""User-facing errors.

Anything a user can cause (a bad file, an unknown name, a missing dataset) raises a
``GGNError`` whose message names the file or the name and the problem in one line. The CLI
prints that line and exits with code 2; it never shows a traceback for these. What the user
should know but that stops nothing is one ``warning:`` line on stderr (:func:`warn_once`).
"""

from __future__ import annotations

import sys

_warned: set[str] = set()


def warn_once(message: str) -> None:
    """``warning: message`` on stderr, once per process (an object or hand loaded again and
    again is reported the first time only)."""
    if message not in _warned:
        _warned.add(message)
        print(f"warning: {message}", file=sys.stderr)


class GGNError(Exception):
    """An error caused by user input, reported as one line with exit code 2."""

    exit_code = 2


class HandError(GGNError):
    """A hand description or hand name is invalid."""


class URDFError(HandError):
    """A URDF file is malformed or violates an assumption of the kinematic graph."""

    def __init__(self, path: object, problem: str, line: int | None = None) -> None:
        where = f"{path}:{line}" if line else f"{path}"
        super().__init__(f"{where}: {problem}")
        self.path = path
        self.problem = problem
        self.line = line


class ObjectError(GGNError):
    """An object name, file or data directory is invalid."""
