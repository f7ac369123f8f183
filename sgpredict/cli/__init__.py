"""The ``sgpredict`` command line. Commands live one group per module; they hold no logic,
only argument parsing, progress display and printing of what the library returns."""

from __future__ import annotations

import importlib
import inspect
import os
import sys

import typer

from ..errors import SgpredictError
from .common import err_console, print_problems

app = typer.Typer(
    name="sgpredict",
    help="Predict the unseen part of a 3D scene graph (building, rooms, objects).\n\n"
    "Example: sgpredict complete examples/apartment_partial.json -o out.json",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

# Each module defines ``register(app)``. A module that is not there yet is skipped, so the
# command groups can be developed independently.
COMMAND_MODULES = (
    "validate_cmd",
    "render_cmd",
    "schema_cmd",
    "examples_cmd",
    "data_cmd",
    "import_cmd",
    "export_cmd",
    "postprocess_cmd",
    "evaluate_cmd",
    "train_cmd",  # defines the `train` sub-app; the two below add commands to it
    "train_rooms_cmd",
    "train_objects_cmd",
    "train_retrieval_cmd",
    "complete_cmd",
    "furnish_cmd",
    "generate_cmd",
    "query_cmd",
)

for _name in COMMAND_MODULES:
    try:
        _module = importlib.import_module(f"{__name__}.{_name}")
    except ModuleNotFoundError as _exc:  # pragma: no cover - only while a group is missing
        if _exc.name != f"{__name__}.{_name}":
            raise
        continue
    _module.register(app)


def _examples_verbatim(typer_app: typer.Typer) -> None:
    """Mark every help paragraph that starts with ``Example:`` as not to be re-wrapped (click's
    ``\\b``), so that a command line in the help stays on one line to copy."""
    for info in typer_app.registered_commands:
        text = info.help if info.help is not None else inspect.getdoc(info.callback)
        if text:
            paragraphs = inspect.cleandoc(text).split("\n\n")
            info.help = "\n\n".join(
                f"\b\n{p}" if p.startswith("Example:") else p for p in paragraphs
            )
    for group in typer_app.registered_groups:
        if group.typer_instance is not None:
            _examples_verbatim(group.typer_instance)


_examples_verbatim(app)


def main() -> None:
    """Console entry point: user errors become one line on stderr and exit code 2."""
    try:
        app()
    except SgpredictError as exc:
        print_problems(exc)
        sys.exit(exc.exit_code)
    except BrokenPipeError:  # pragma: no cover - e.g. piped into head
        sys.exit(1)
    except KeyboardInterrupt:  # pragma: no cover
        err_console.print("interrupted")
        sys.exit(130)


def console() -> None:
    """The ``sgpredict`` executable: :func:`main`, then exit without the interpreter's
    teardown once torch is loaded (freeing torch's modules takes about 0.7 s of CPU at exit,
    a fifth of a one-scene ``complete``). Output files are already closed (written to a temp
    file, renamed into place); stdout and stderr are flushed first. An unexpected exception
    propagates as usual, traceback included."""
    try:
        main()
        code: int | str | None = 0
    except SystemExit as exc:
        code = exc.code
    if "torch" not in sys.modules:
        sys.exit(code)
    if code is not None and not isinstance(code, int):
        print(code, file=sys.stderr)  # what sys.exit(message) prints
        code = 1
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:  # pragma: no cover - e.g. piped into head
        code = code or 1
    os._exit(code or 0)
