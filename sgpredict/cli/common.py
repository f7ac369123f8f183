"""Shared CLI helpers: consoles, JSON output, problem lists, progress bars."""

from __future__ import annotations

import json
import re
import sys
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

# Human messages go to stderr so that stdout stays clean for data (``-o -``, ``--json``);
# lines are never wrapped, so a long path and its status stay on one line for scripts.
err_console = Console(stderr=True, soft_wrap=True)


#: How many problems of one input the commands other than ``validate`` print.
PROBLEM_LIMIT = 5


def problem_lines(exc: BaseException, limit: int | None = PROBLEM_LIMIT) -> list[str]:
    """The lines to print for an error: its problems, the first ``limit`` of them followed by
    ``... and N more (sgpredict validate FILE lists them all)`` when there are more."""
    lines = list(getattr(exc, "problems", None) or [str(exc)])
    if limit is None or len(lines) <= limit:
        return lines
    source = getattr(exc, "source", None) or "FILE"
    if source == "<stdin>":
        source = "-"
    source = re.sub(r"(\.jsonl):\d+$", r"\1", source)  # a JSONL line: validate the file
    more = len(lines) - limit
    return [*lines[:limit], f"... and {more} more (sgpredict validate {source} lists them all)"]


def print_problems(exc: BaseException, limit: int | None = PROBLEM_LIMIT) -> None:
    """Print an error's (capped) problem lines on stderr as ``error: ...``, as written."""
    for line in problem_lines(exc, limit):
        err_console.print(f"error: {line}", markup=False, highlight=False, soft_wrap=True)


def print_json(payload: Any) -> None:
    sys.stdout.write(json.dumps(payload, indent=2, sort_keys=False) + "\n")
    sys.stdout.flush()


def progress(transient: bool = True) -> Progress:
    """A rich progress bar on stderr (hidden when stderr is not a terminal)."""
    return Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err_console,
        transient=transient,
        disable=not err_console.is_terminal,
    )
