"""Model checkpoints: safe to load, verified by SHA-256, written atomically.

A checkpoint file is a ``torch.save`` of a plain dictionary::

    {"format": "sgpredict.checkpoint", "version": 1,
     "state_dict": {name: Tensor}, "config": {...}, "meta": {...}}

holding only tensors and JSON-like values (str, int, float, bool, None, lists, dicts), so that
``torch.load(weights_only=True)`` reads it without executing any pickled code. ``config`` is
what is needed to rebuild the network; ``meta`` records how it was made (data, steps, time,
metrics).

A folder of bundled checkpoints has a ``manifest.json``::

    {"files": {"shape_ae.pt": {"sha256": "...", "bytes": 12345}}}

and :func:`load_checkpoint` checks every file that is listed there.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

from .errors import InputError
from .io.files import atomic_write_bytes, atomic_write_text, sha256_file
from .resources import bundled_dir

FORMAT = "sgpredict.checkpoint"
VERSION = 1
MANIFEST = "manifest.json"
ENV_CHECKPOINTS = "SGPREDICT_CHECKPOINTS"


@dataclass
class Checkpoint:
    """A loaded checkpoint: network weights, the config to rebuild it, provenance, hash."""

    state_dict: dict[str, Tensor]
    config: dict[str, Any]
    meta: dict[str, Any] = field(default_factory=dict)
    sha256: str = ""
    path: Path | None = None


def _check_plain(value: Any, where: str) -> None:
    """Raise ValueError unless ``value`` is JSON-like (what weights_only loading accepts)."""
    if value is None or isinstance(value, (str, bool, int)):
        return
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{where}: non-finite float {value!r}")
        return
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_plain(v, f"{where}[{i}]")
        return
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                raise ValueError(f"{where}: key {k!r} is not a string")
            _check_plain(v, f"{where}.{k}")
        return
    raise ValueError(f"{where}: {type(value).__name__} is not a JSON-like value")


def save_checkpoint(
    path: str | Path,
    state_dict: dict[str, Tensor],
    config: dict[str, Any],
    meta: dict[str, Any] | None = None,
) -> str:
    """Write a checkpoint atomically and return its SHA-256 (hex).

    Tensors are detached, moved to the CPU and made contiguous; ``config`` and ``meta`` must be
    JSON-like (checked: a ValueError names the offending key).
    """
    _check_plain(config, "config")
    _check_plain(meta or {}, "meta")
    tensors = {}
    for name, value in state_dict.items():
        if not isinstance(value, Tensor):
            raise ValueError(f"state_dict[{name!r}] is {type(value).__name__}, not a Tensor")
        tensors[name] = value.detach().to("cpu").contiguous().clone()
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "state_dict": tensors,
        "config": json.loads(json.dumps(config)),  # tuples -> lists, a private copy
        "meta": json.loads(json.dumps(meta or {})),
    }
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    data = buffer.getvalue()
    atomic_write_bytes(path, data)
    return hashlib.sha256(data).hexdigest()


def _manifest_files(folder: Path) -> dict[str, Any]:
    """The ``files`` table of ``folder``'s manifest ({} when there is none)."""
    manifest = folder / MANIFEST
    if not manifest.is_file():
        return {}
    try:
        files = json.loads(manifest.read_text(encoding="utf-8")).get("files", {})
    except (OSError, ValueError, AttributeError) as exc:
        raise InputError(f"{manifest}: unreadable checkpoint manifest ({exc})") from exc
    return files if isinstance(files, dict) else {}


def _manifest_entry(path: Path) -> dict[str, Any] | None:
    entry = _manifest_files(path.parent).get(path.name)
    return entry if isinstance(entry, dict) else None


def verify_file(path: str | Path, expected_sha256: str | None = None) -> str:
    """SHA-256 of a bundled file, checked against ``expected_sha256`` or the ``manifest.json``
    next to it (when it lists the file). Raises :class:`InputError` on a mismatch."""
    p = Path(path)
    digest = sha256_file(p)
    expected, source = expected_sha256, "expected"
    if expected is None:
        entry = _manifest_entry(p)
        if entry is not None and "sha256" in entry:
            expected, source = str(entry["sha256"]), MANIFEST
    if expected is not None and digest.lower() != expected.lower():
        raise InputError(
            f"{p}: SHA-256 mismatch (file {digest[:12]}..., {source} {expected[:12]}...): "
            "the file is corrupt or was replaced"
        )
    return digest


def load_checkpoint(path: str | Path, expected_sha256: str | None = None) -> Checkpoint:
    """Load and verify a checkpoint written by :func:`save_checkpoint` (on the CPU).

    The file's SHA-256 must equal ``expected_sha256`` when given, else the value recorded for
    it in a ``manifest.json`` next to it (if the file is listed there). Any problem (missing
    file, hash mismatch, not a checkpoint, corrupt data) raises :class:`InputError` with one
    line naming the file.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: checkpoint not found")
    digest = sha256_file(p)
    expected = expected_sha256
    source = "expected"
    if expected is None:
        entry = _manifest_entry(p)
        if entry is not None and "sha256" in entry:
            expected, source = str(entry["sha256"]), f"{MANIFEST}"
    if expected is not None and digest.lower() != expected.lower():
        raise InputError(
            f"{p}: SHA-256 mismatch (file {digest[:12]}..., {source} {expected[:12]}...): "
            "the checkpoint is corrupt or was replaced"
        )
    try:
        payload = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # corrupt zip, foreign pickle, truncated file ...
        raise InputError(f"{p}: not a loadable checkpoint ({type(exc).__name__})") from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise InputError(f"{p}: not an sgpredict checkpoint")
    if int(payload.get("version", -1)) > VERSION:
        raise InputError(
            f"{p}: checkpoint version {payload.get('version')} is newer than supported ({VERSION})"
        )
    state = payload.get("state_dict")
    if not isinstance(state, dict):
        raise InputError(f"{p}: checkpoint has no state_dict")
    return Checkpoint(
        state_dict=state,
        config=dict(payload.get("config") or {}),
        meta=dict(payload.get("meta") or {}),
        sha256=digest,
        path=p,
    )


def write_manifest(folder: str | Path, pattern: str = "*.pt") -> dict[str, Any]:
    """(Re)write ``folder/manifest.json`` with the SHA-256 and size of its checkpoint files.

    Listed: every ``pattern`` file, plus every file already in the manifest that still exists
    (so other artefacts registered there, e.g. an index file, keep their entry); all hashes are
    recomputed. Entries of files that no longer exist are dropped. Returns the manifest.
    """
    root = Path(folder)
    if not root.is_dir():
        raise InputError(f"{root}: no such folder")
    names = {f.name for f in root.glob(pattern) if f.is_file()}
    manifest_path = root / MANIFEST
    if manifest_path.is_file():
        try:
            old = json.loads(manifest_path.read_text(encoding="utf-8")).get("files", {})
        except (OSError, ValueError, AttributeError) as exc:
            raise InputError(f"{manifest_path}: unreadable checkpoint manifest ({exc})") from exc
        if isinstance(old, dict):
            names |= {n for n in old if isinstance(n, str) and (root / n).is_file()}
    files = {
        n: {"sha256": sha256_file(root / n), "bytes": (root / n).stat().st_size}
        for n in sorted(names)
    }
    manifest = {"files": files}
    atomic_write_text(manifest_path, json.dumps(manifest, indent=2) + "\n")
    return manifest


def bundled_checkpoint_dir() -> Path:
    """The folder of bundled checkpoints: ``$SGPREDICT_CHECKPOINTS`` when set, else the
    checkpoints that ship with the package (:func:`sgpredict.resources.bundled_dir`)."""
    env = os.environ.get(ENV_CHECKPOINTS)
    if env:
        return Path(env)
    return bundled_dir("checkpoints")


def bundled_checkpoint(name: str) -> Path:
    """Path of a bundled checkpoint by file name (e.g. ``"shape_ae.pt"``); InputError if absent."""
    p = bundled_checkpoint_dir() / name
    if not p.is_file():
        raise InputError(
            f"{p}: bundled checkpoint missing (set {ENV_CHECKPOINTS} or pass a checkpoint path)"
        )
    return p


def find_by_sha256(folder: str | Path, sha256: str) -> Path | None:
    """The file of ``folder`` whose manifest entry has this SHA-256 (None if there is none)."""
    for name, entry in sorted(_manifest_files(Path(folder)).items()):
        if isinstance(entry, dict) and entry.get("sha256") == sha256:
            path = Path(folder) / name
            if path.is_file():
                return path
    return None
