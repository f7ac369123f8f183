"""Room-model checkpoints: the config that rebuilds a :class:`RoomDiffusion`, writing and loading.

A room checkpoint (:func:`sgpredict.checkpoints.save_checkpoint`) holds the weights, the
:func:`model_config` (``kind: rooms``, the variant, the network sizes) plus what the trainer
adds (``manhattan``, ``default_steps``, the SHA-256 of the shape autoencoder it was trained
with, the code statistics), and provenance. :func:`load_room_model` rebuilds and verifies it;
:func:`load_shape_codec` finds its shape autoencoder.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..checkpoints import (
    Checkpoint,
    bundled_checkpoint,
    bundled_checkpoint_dir,
    find_by_sha256,
    load_checkpoint,
    save_checkpoint,
)
from ..errors import InputError
from .encoding import NormalisedCodec, ShapeCodecLike
from .model import RoomDiffusion, room_model_config, room_model_from_config

CHECKPOINT_KIND = "rooms"
#: Reverse steps used when ``steps`` is not given (respaced from the 1,000 training steps).
DEFAULT_SAMPLING_STEPS = 100


def model_config(model: RoomDiffusion, **extra: Any) -> dict[str, Any]:
    """The JSON-like config that rebuilds ``model`` (stored in checkpoints; a conditional
    model's records its observation layout)."""
    return room_model_config(model, kind=CHECKPOINT_KIND, **extra)


def model_from_config(cfg: dict[str, Any]) -> RoomDiffusion:
    """A freshly initialised :class:`RoomDiffusion` from :func:`model_config` output
    (conditional when the config records an observation layout)."""
    return room_model_from_config(cfg)


def save_room_checkpoint(
    path: str | Path, model: RoomDiffusion, meta: dict | None = None, **extra: Any
) -> str:
    """Write a room-model checkpoint (weights + config + provenance); returns its SHA-256."""
    return save_checkpoint(path, model.state_dict(), model_config(model, **extra), meta)


def load_shape_codec(shape_ae: Any = None, device: str = "cpu") -> ShapeCodecLike:
    """A shape codec from an object (returned as is), a checkpoint path, or None (bundled)."""
    if shape_ae is not None and hasattr(shape_ae, "encode_polygons"):
        return shape_ae
    from .shape_codec import ShapeCodec

    path = Path(shape_ae) if shape_ae is not None else bundled_checkpoint("shape_ae.pt")
    return ShapeCodec.from_checkpoint(path)


@dataclass
class LoadedRoomModel:
    """A room checkpoint rebuilt: the model (weights loaded), its shape codec (standardised
    when the model was trained on standardised codes), the checkpoint and its path."""

    model: RoomDiffusion
    codec: ShapeCodecLike
    checkpoint: Checkpoint
    path: Path

    @property
    def config(self) -> dict[str, Any]:
        return self.checkpoint.config


def load_room_model(
    path: str | Path | None = None, shape_ae: Any = None, device: str = "cpu"
) -> LoadedRoomModel:
    """Load a room checkpoint (default: the bundled ``checkpoints/rooms.pt``) and its shape
    autoencoder (a path, a codec object, or None: the one it was trained with, by SHA-256 from
    the manifest next to it or the bundled one, else ``shape_ae.pt`` next to it, else the
    bundled ``shape_ae.pt``)."""
    p = Path(path) if path is not None else bundled_checkpoint("rooms.pt")
    ckpt = load_checkpoint(p)
    cfg = ckpt.config
    if cfg.get("kind") != CHECKPOINT_KIND:
        raise InputError(f"{p}: not a room-layer checkpoint (kind {cfg.get('kind')!r})")
    model = model_from_config(cfg)
    try:
        model.load_state_dict(ckpt.state_dict)
    except RuntimeError as exc:
        raise InputError(f"{p}: weights do not fit the recorded configuration") from exc
    trained_with = cfg.get("shape_ae_sha256")
    if shape_ae is None:
        for folder in (p.parent, bundled_checkpoint_dir()) if trained_with else ():
            found = find_by_sha256(folder, str(trained_with))
            if found is not None:
                shape_ae = found
                break
        if shape_ae is None and (p.parent / "shape_ae.pt").is_file():
            shape_ae = p.parent / "shape_ae.pt"
    codec = load_shape_codec(shape_ae, device=device)
    ckpt_ae = getattr(getattr(codec, "checkpoint", None), "sha256", None)
    if trained_with and ckpt_ae and trained_with != ckpt_ae:
        raise InputError(
            f"{p}: the room model was trained with shape autoencoder {trained_with[:12]}..., "
            f"not {ckpt_ae[:12]}... (pass the matching --shape-ae)"
        )
    if cfg.get("code_mean") is not None:  # trained on standardised codes
        codec = NormalisedCodec(codec, cfg["code_mean"], float(cfg["code_scale"]))
    return LoadedRoomModel(model=model, codec=codec, checkpoint=ckpt, path=p)
