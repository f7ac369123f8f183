"""Training the room-shape autoencoder (:mod:`sgpredict.models.shape_ae`) with Chamfer loss.

Data: every room polygon of the scene graphs in ``DATA/train.jsonl`` (validation:
``DATA/val.jsonl``), centred at its area centroid, metric. Each step samples, per room, a
random 90-degree rotation (uniform over the four), an optional mirror, ``num_input_points``
boundary points uniformly at random in arc length as the encoder input and another independent
``num_target_points`` as the Chamfer target.

Outputs in ``--out``: ``model.pt`` (a :mod:`sgpredict.checkpoints` file loadable by
:meth:`sgpredict.rooms.shape_codec.ShapeCodec.from_checkpoint`), ``train_state.pt``
(resumable), ``log.jsonl``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from pydantic import Field

from ..checkpoints import save_checkpoint
from ..errors import InputError
from ..geometry.polygons import polygon_centre
from ..models.shape_ae import CHECKPOINT_KIND, ShapeAEConfig, ShapeAutoencoder, chamfer_distance
from .config import LoopConfig, StrictModel
from .loop import seed_everything, setup_distributed, train_loop


class ShapeAEModelSection(StrictModel):
    """``[model]``: see :class:`sgpredict.models.shape_ae.ShapeAEConfig`."""

    latent_dim: int = Field(32, ge=1, le=512)
    num_output_points: int = Field(256, ge=8)
    scale: float = Field(6.0, gt=0)
    point_widths: list[int] = [64, 128, 256]
    encoder_head: int = Field(256, ge=1)
    decoder_widths: list[int] = [256, 512]


class ShapeAEDataSection(StrictModel):
    """``[data]``: sampling and augmentation."""

    num_input_points: int = Field(256, ge=8)
    num_target_points: int = Field(256, ge=8)
    rotate: bool = True
    mirror: bool = True
    max_rooms: int | None = Field(None, ge=1, description="use at most this many train rooms")


class ShapeAETrainConfig(StrictModel):
    """The whole ``configs/shape_ae.toml``: ``[model]``, ``[data]``, ``[train]``."""

    model: ShapeAEModelSection = ShapeAEModelSection()
    data: ShapeAEDataSection = ShapeAEDataSection()
    train: LoopConfig = LoopConfig(steps=6000, batch_size=64, lr=1e-3, lr_decay_every=2500)


def load_room_polygons(path: str | Path, limit_scenes: int | None = None) -> list[np.ndarray]:
    """Room polygons (each (V, 2) float64, world frame) of a scene-graph ``.jsonl`` file.

    Rooms without a usable polygon (fewer than 3 vertices, non-finite) are skipped.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file (expected one scene graph JSON per line)")
    polys: list[np.ndarray] = []
    with open(p, encoding="utf-8") as handle:
        for lineno, line in enumerate(handle, 1):
            if limit_scenes is not None and lineno > limit_scenes:
                break
            if not line.strip():
                continue
            try:
                scene = json.loads(line)
                rooms = scene.get("rooms", [])
            except (ValueError, AttributeError, RecursionError) as exc:
                raise InputError(f"{p}:{lineno}: not a scene graph JSON line ({exc})") from exc
            for room in rooms:
                poly = np.asarray(room.get("polygon") or [], dtype=np.float64)
                if poly.ndim == 2 and poly.shape == (len(poly), 2) and len(poly) >= 3:
                    if np.all(np.isfinite(poly)):
                        polys.append(poly)
    if not polys:
        raise InputError(f"{p}: no room polygons found")
    return polys


def centred(polygons: list[np.ndarray]) -> list[np.ndarray]:
    """Each polygon moved so that its area centroid is the origin."""
    return [p - polygon_centre(p) for p in polygons]


#: The four 90-degree rotation matrices (drawn uniformly, one draw per room).
_ROTATIONS = [
    np.array(m, dtype=np.float64)
    for m in ([[1, 0], [0, 1]], [[0, -1], [1, 0]], [[-1, 0], [0, -1]], [[0, 1], [-1, 0]])
]


class Ring:
    """A closed polygon prepared for fast random boundary sampling (training items)."""

    __slots__ = ("starts", "edges", "cum", "polygon")

    def __init__(self, polygon: np.ndarray) -> None:
        self.polygon = np.asarray(polygon, dtype=np.float64)  # (V, 2)
        self.starts = self.polygon
        self.edges = np.roll(self.polygon, -1, axis=0) - self.polygon  # (V, 2)
        self.cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(self.edges, axis=1))])

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` points (n, 2) uniform in arc length (unordered); same law as
        :func:`sgpredict.geometry.sampling.sample_boundary` with an rng."""
        s = rng.uniform(0.0, self.cum[-1], size=n)  # (n,)
        idx = np.clip(np.searchsorted(self.cum, s, side="right") - 1, 0, len(self.starts) - 1)
        seg = np.maximum(self.cum[idx + 1] - self.cum[idx], 1e-12)
        return self.starts[idx] + ((s - self.cum[idx]) / seg)[:, None] * self.edges[idx]


def make_collate(data: ShapeAEDataSection):
    """The per-step batch builder: augment, sample input and target points.

    Items are :class:`Ring` objects (or raw (V, 2) polygons, converted on the fly).
    """

    def collate(items: list, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        inputs = np.zeros((len(items), data.num_input_points, 2), dtype=np.float32)
        targets = np.zeros((len(items), data.num_target_points, 2), dtype=np.float32)
        for i, item in enumerate(items):
            ring = item if isinstance(item, Ring) else Ring(item)
            m = _ROTATIONS[int(rng.integers(4))] if data.rotate else _ROTATIONS[0]
            if data.mirror and rng.random() < 0.5:
                m = m @ np.array([[-1.0, 0.0], [0.0, 1.0]])
            inputs[i] = ring.sample(data.num_input_points, rng) @ m.T
            targets[i] = ring.sample(data.num_target_points, rng) @ m.T
        return {"points": torch.from_numpy(inputs), "target": torch.from_numpy(targets)}

    return collate


def chamfer_loss(model: torch.nn.Module, batch: dict, generator: torch.Generator) -> torch.Tensor:
    """Mean squared-distance Chamfer (m^2) between reconstruction and target points."""
    return chamfer_distance(model(batch["points"]), batch["target"]).mean()


def model_config(cfg: ShapeAETrainConfig) -> ShapeAEConfig:
    return ShapeAEConfig(**cfg.model.model_dump())


def checkpoint_config(cfg: ShapeAETrainConfig) -> dict[str, Any]:
    """What :meth:`ShapeCodec.from_checkpoint` needs to rebuild the network."""
    return {
        "kind": CHECKPOINT_KIND,
        "model": model_config(cfg).to_dict(),
        "num_input_points": cfg.data.num_input_points,
    }


def train_shape_ae(
    data: str | Path,
    out: str | Path,
    cfg: ShapeAETrainConfig,
    resume: bool = False,
    show_progress: bool = True,
) -> dict[str, Any]:
    """Train on ``data/train.jsonl`` (validate on ``data/val.jsonl``); write ``out/model.pt``.

    Returns a JSON-like summary (steps, wall time, losses, model path and SHA-256).
    """
    data, out = Path(data), Path(out)
    if not data.is_dir():
        raise InputError(f"{data}: no such folder (expected train.jsonl, val.jsonl)")
    t0 = time.time()
    train_polys = [Ring(p) for p in centred(load_room_polygons(data / "train.jsonl"))]
    if cfg.data.max_rooms is not None:
        train_polys = train_polys[: cfg.data.max_rooms]
    val_file = data / "val.jsonl"
    val_polys = None
    if val_file.is_file():
        val_polys = [Ring(p) for p in centred(load_room_polygons(val_file))]
    info = setup_distributed(cfg.train.device)
    seed_everything(cfg.train.seed)
    model = ShapeAutoencoder(model_config(cfg))
    result = train_loop(
        model,
        chamfer_loss,
        train_polys,
        make_collate(cfg.data),
        cfg.train,
        out,
        val_items=val_polys,
        resume=resume,
        description="shape-ae",
        show_progress=show_progress,
        dist_info=info,
    )
    summary: dict[str, Any] = {
        "steps": result.steps,
        "wall_seconds": round(result.wall_seconds, 1),
        "train_loss": result.train_loss,
        "val_loss": result.val_loss,
        "stopped_by_budget": result.stopped_by_budget,
        "train_rooms": len(train_polys),
        "val_rooms": 0 if val_polys is None else len(val_polys),
        "world_size": result.world_size,
        "rank": info.rank,
        "parameters": sum(p.numel() for p in model.parameters()),
        "model": str(out / "model.pt"),
    }
    if info.is_main:
        meta = {
            "data": str(data),
            "steps": result.steps,
            "wall_seconds": summary["wall_seconds"],
            "train_loss": result.train_loss,
            "val_chamfer_m2": result.val_loss,
            "train_rooms": len(train_polys),
            "train_config": cfg.model_dump(mode="json"),
            "setup_seconds": round(time.time() - t0 - result.wall_seconds, 1),
        }
        summary["sha256"] = save_checkpoint(
            out / "model.pt", model.state_dict(), checkpoint_config(cfg), meta
        )
    return summary
