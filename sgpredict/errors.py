"""Errors that the CLI reports as one line and exit code 2 (never a traceback)."""

from __future__ import annotations


class SgpredictError(Exception):
    """A user-facing error: bad input, missing file, unusable checkpoint, ..."""

    exit_code = 2


class InputError(SgpredictError):
    """An input file is missing, malformed or invalid. ``problems`` holds each line to print;
    ``source`` names the input they are about (a file, ``<stdin>``, ``FILE:LINE``) when known."""

    def __init__(
        self, message: str, problems: list[str] | None = None, source: str | None = None
    ) -> None:
        super().__init__(message)
        self.problems = problems or [message]
        self.source = source
