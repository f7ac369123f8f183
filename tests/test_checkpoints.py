"""Checkpoints: round trip, weights_only loading, SHA-256 checks, manifest, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from sgpredict.checkpoints import (
    bundled_checkpoint_dir,
    load_checkpoint,
    save_checkpoint,
    sha256_file,
    write_manifest,
)
from sgpredict.errors import InputError


def _state() -> dict[str, torch.Tensor]:
    return {"w": torch.arange(6.0).view(2, 3), "b": torch.ones(3)}


def test_round_trip_and_weights_only(tmp_path: Path) -> None:
    path = tmp_path / "m.pt"
    digest = save_checkpoint(path, _state(), {"dim": 4, "widths": (8, 16)}, {"steps": 10})
    assert digest == sha256_file(path)
    raw = torch.load(path, weights_only=True)  # loads without unpickling code
    assert raw["format"] == "sgpredict.checkpoint" and raw["version"] == 1
    ck = load_checkpoint(path, expected_sha256=digest)
    assert torch.equal(ck.state_dict["w"], _state()["w"])
    assert ck.config == {"dim": 4, "widths": [8, 16]} and ck.meta == {"steps": 10}
    assert ck.sha256 == digest


def test_rejects_non_json_config(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="config.obj"):
        save_checkpoint(tmp_path / "m.pt", _state(), {"obj": object()}, {})
    assert not (tmp_path / "m.pt").exists()


def test_expected_hash_mismatch(tmp_path: Path) -> None:
    path = tmp_path / "m.pt"
    save_checkpoint(path, _state(), {}, {})
    with pytest.raises(InputError, match="SHA-256 mismatch"):
        load_checkpoint(path, expected_sha256="0" * 64)


def test_manifest_verification(tmp_path: Path) -> None:
    path = tmp_path / "m.pt"
    save_checkpoint(path, _state(), {"a": 1}, {})
    manifest = write_manifest(tmp_path)
    assert manifest["files"]["m.pt"]["bytes"] == path.stat().st_size
    assert json.loads((tmp_path / "manifest.json").read_text())["files"]["m.pt"]["sha256"]
    load_checkpoint(path)  # verified against the manifest
    save_checkpoint(path, _state(), {"a": 2}, {})  # replaced behind the manifest's back
    with pytest.raises(InputError, match="manifest.json"):
        load_checkpoint(path)


def test_manifest_keeps_other_registered_files(tmp_path: Path) -> None:
    save_checkpoint(tmp_path / "a.pt", _state(), {}, {})
    (tmp_path / "index.jsonl.gz").write_bytes(b"data")
    (tmp_path / "manifest.json").write_text(
        json.dumps({"files": {"index.jsonl.gz": {"sha256": "x", "bytes": 4}, "gone.pt": {}}})
    )
    files = write_manifest(tmp_path)["files"]
    assert set(files) == {"a.pt", "index.jsonl.gz"}  # kept, added, stale entry dropped
    assert files["index.jsonl.gz"]["sha256"] == sha256_file(tmp_path / "index.jsonl.gz")


def test_missing_and_corrupt_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        load_checkpoint(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a zip file at all")
    with pytest.raises(InputError, match="not a loadable checkpoint"):
        load_checkpoint(bad)
    other = tmp_path / "other.pt"
    torch.save({"hello": torch.zeros(1)}, other)
    with pytest.raises(InputError, match="not an sgpredict checkpoint"):
        load_checkpoint(other)


def test_bundled_dir_env_override(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("SGPREDICT_CHECKPOINTS", raising=False)
    assert bundled_checkpoint_dir().name == "checkpoints"
    monkeypatch.setenv("SGPREDICT_CHECKPOINTS", str(tmp_path))
    assert bundled_checkpoint_dir() == tmp_path


def test_find_by_sha256_uses_the_manifest(tmp_path):
    from sgpredict.checkpoints import find_by_sha256, sha256_file, write_manifest

    (tmp_path / "a.pt").write_bytes(b"first")
    (tmp_path / "b.pt").write_bytes(b"second")
    assert find_by_sha256(tmp_path, sha256_file(tmp_path / "b.pt")) is None  # no manifest yet
    write_manifest(tmp_path)
    assert find_by_sha256(tmp_path, sha256_file(tmp_path / "b.pt")) == tmp_path / "b.pt"
    assert find_by_sha256(tmp_path, "0" * 64) is None
    (tmp_path / "b.pt").unlink()  # listed but gone: not returned
    assert find_by_sha256(tmp_path, sha256_file(tmp_path / "a.pt")) == tmp_path / "a.pt"
