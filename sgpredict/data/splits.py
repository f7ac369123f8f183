"""Train / validation / test splits in the paper's proportions (70 / 10 / 20).

The paper splits its 5,107 3D-FRONT scenes 3,572 / 511 / 1,024. ``split_names`` shuffles the
sorted names with the given seed and cuts them at round(0.7 n) and round(0.8 n), so a split
depends only on the set of names and the seed (not on the order they were listed in).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.files import atomic_write_text
from ..io.json import dumps_scene, load_scene

PROPORTIONS: dict[str, float] = {"train": 0.7, "val": 0.1, "test": 0.2}
SPLITS = tuple(PROPORTIONS)


def split_names(names: Iterable[str], seed: int) -> dict[str, list[str]]:
    """Assign each name to train / val / test (70 / 10 / 20), reproducibly for a seed.

    Each list keeps the names in sorted order.
    """
    ordered = sorted(set(names))
    n = len(ordered)
    perm = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5B17])).permutation(n)
    n_train = int(round(PROPORTIONS["train"] * n))
    n_val = int(round((PROPORTIONS["train"] + PROPORTIONS["val"]) * n)) - n_train
    cut = {
        "train": perm[:n_train],
        "val": perm[n_train : n_train + n_val],
        "test": perm[n_train + n_val :],
    }
    return {k: sorted(ordered[i] for i in idx) for k, idx in cut.items()}


class AtomicLineWriter:
    """Write a text file line by line into a temporary file, renamed into place on success."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise InputError(f"{self.path}: is a folder, expected a file path")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd, self.tmp = tempfile.mkstemp(
                prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent
            )
        except OSError as exc:
            raise InputError(f"{self.path}: cannot write ({exc.strerror})") from exc
        self.handle = os.fdopen(fd, "w", encoding="utf-8")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.tmp, 0o666 & ~umask)  # like an ordinary new file, not mkstemp's 0600

    def write(self, text: str) -> None:
        self.handle.write(text)

    def commit(self) -> None:
        """Flush, sync and rename the temporary file onto the target."""
        self.handle.flush()
        os.fsync(self.handle.fileno())
        self.handle.close()
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        """Drop the temporary file; the target is untouched."""
        if not self.handle.closed:
            self.handle.close()
        try:
            os.unlink(self.tmp)
        except FileNotFoundError:
            pass

    def __enter__(self) -> AtomicLineWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()


def scene_files(folder: str | Path) -> list[Path]:
    """The ``*.json`` scene files of a folder, sorted (InputError when none)."""
    p = Path(folder)
    if not p.is_dir():
        raise InputError(f"{p}: not a folder of scene files")
    files = sorted(q for q in p.glob("*.json") if q.is_file() and q.name != "splits.json")
    if not files:
        raise InputError(f"{p}: no *.json scene files")
    return files


def write_splits(
    folder: str | Path, seed: int, out: str | Path | None = None, progress=None
) -> dict[str, list[str]]:
    """Split the scene files of ``folder``; write OUT/{train,val,test}.jsonl and OUT/splits.json.

    Every scene is validated on the way (an invalid file stops the split with its error before
    anything is renamed into place). Returns the split (file names per split).
    """
    files = scene_files(folder)
    out_dir = Path(out) if out is not None else Path(folder)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir}: exists and is not a folder")
    by_name = {f.name: f for f in files}
    split = split_names(by_name, seed)
    writers = {name: AtomicLineWriter(out_dir / f"{name}.jsonl") for name in SPLITS}
    try:
        for name in SPLITS:
            for fname in split[name]:
                scene = load_scene(by_name[fname])
                writers[name].write(dumps_scene(scene, indent=None))
                if progress is not None:
                    progress()
    except BaseException:
        for w in writers.values():
            w.abort()
        raise
    for w in writers.values():  # all three valid: rename them into place together
        w.commit()
    meta = {"seed": int(seed), "proportions": PROPORTIONS, "source": str(folder)}
    meta.update({k: v for k, v in split.items()})
    atomic_write_text(out_dir / "splits.json", json.dumps(meta, indent=1) + "\n")
    return split
