"""Files that ship with sgpredict: the trained checkpoints and the example scene graphs.

In the source tree they are the top-level ``checkpoints/`` and ``examples/`` folders. A built
wheel carries copies of them as package data, ``sgpredict/_bundled/checkpoints/`` and
``sgpredict/_bundled/examples/`` (``setup.py`` copies them in at build time).
:func:`bundled_dir` finds them in either place: the installed package data first, then the
source tree (an editable install or a checkout on ``PYTHONPATH``).
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from .errors import InputError
from .io.files import atomic_write_bytes

#: The bundled folders, by their name in the source tree.
KINDS = ("checkpoints", "examples")

#: Where a wheel puts them inside the package.
PACKAGE_FOLDER = "_bundled"

#: Which files of each folder a wheel carries (``setup.py`` reads this table).
PATTERNS: dict[str, tuple[str, ...]] = {
    "checkpoints": ("*.pt", "*.json", "*.jsonl.gz", "*.md"),
    "examples": ("*.json",),
}

SOURCE_ROOT = Path(__file__).resolve().parent.parent


def bundled_dir(kind: str) -> Path:
    """The folder of bundled ``kind`` files (``"checkpoints"`` or ``"examples"``).

    The installed package data when the package has it, else the source tree's top-level
    folder. The folder returned may be missing (a checkout without checkpoints); callers
    that need a file say which one is absent.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown bundled folder {kind!r}; one of {', '.join(KINDS)}")
    packaged = importlib.resources.files(__package__) / PACKAGE_FOLDER / kind
    if isinstance(packaged, Path) and packaged.is_dir():
        return packaged
    return SOURCE_ROOT / kind


def bundled_examples() -> list[Path]:
    """The bundled example scene graphs (``*.json``), sorted by name."""
    folder = bundled_dir("examples")
    if not folder.is_dir():
        raise InputError(f"{folder}: the bundled examples are missing from this installation")
    return sorted(p for p in folder.glob("*.json") if p.is_file())


def copy_examples(dest: str | Path, force: bool = False) -> list[tuple[Path, str]]:
    """Copy the bundled examples into ``dest`` (created when missing).

    Returns ``(path, status)`` per example, status ``"written"``, ``"unchanged"`` (an
    identical file was there) or ``"kept"`` (a different file was there and ``force`` is
    off). Each file is written atomically.
    """
    out = Path(dest)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: is a file, expected a folder")
    results = []
    for src in bundled_examples():
        data = src.read_bytes()
        target = out / src.name
        if target.is_file():
            if target.read_bytes() == data:
                results.append((target, "unchanged"))
                continue
            if not force:
                results.append((target, "kept"))
                continue
        atomic_write_bytes(target, data)
        results.append((target, "written"))
    return results
