"""File helpers: ``-`` for stdin/stdout, and writes that never leave a half-written file."""

from __future__ import annotations

import hashlib
import os
import stat
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from ..errors import InputError

STDIO = "-"


def missing_file_hint(path: str | Path) -> str:
    """`` (...)`` advice for a missing input, or ``""``: a missing ``examples/...`` file is
    most likely one of the bundled examples, which ``sgpredict examples`` copies out."""
    parts = Path(path).parts
    if len(parts) == 2 and parts[0] == "examples" and not Path("examples").is_dir():
        return " (`sgpredict examples` copies the bundled examples into ./examples)"
    return ""


def read_bytes(path: str | Path) -> bytes:
    """Bytes of ``path``, or of standard input when ``path`` is ``-``."""
    if str(path) == STDIO:
        return sys.stdin.buffer.read()
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such file{missing_file_hint(p)}")
    if p.is_dir():
        raise InputError(f"{p}: is a folder, expected a file")
    try:
        return p.read_bytes()
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror})") from exc


def sha256_file(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def current_umask() -> int:
    """The process's file-mode creation mask (read without changing it where the OS allows)."""
    try:
        with open("/proc/self/status", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # elsewhere: set and restore
    os.umask(mask)
    return mask


def _final_mode(target: Path) -> int:
    """Mode for a file written to ``target``: that of the file it replaces, else what a plain
    ``open(target, "w")`` would give (0666 less the umask)."""
    try:
        return stat.S_IMODE(target.stat().st_mode)
    except OSError:
        return 0o666 & ~current_umask()


def atomic_write_with(
    path: str | Path, write: Callable[[Path], None], suffix: str = ".tmp"
) -> None:
    """Call ``write(tmp)`` on a temporary path beside ``path``, then rename it into place.

    The parent folder is created when missing. The file gets the mode of the file it replaces,
    or for a new file 0666 less the umask (as ``open`` gives). On any failure the temporary
    file is removed and the previous content of ``path`` (if any) is untouched.
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{target}: cannot create folder ({exc.strerror})") from exc
    if target.is_dir():
        raise InputError(f"{target}: is a folder, expected a file path")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=target.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, _final_mode(target))
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file renamed into place.

    ``-`` writes to standard output. The parent folder is created when missing. On any failure
    the previous content of ``path`` (if any) is untouched.
    """
    if str(path) == STDIO:
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
        return

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())

    atomic_write_with(path, write)


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))
