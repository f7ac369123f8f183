"""Room polygons <-> latent shape codes, through the bundled shape autoencoder.

This is the API the room predictor uses (all coordinates in metres)::

    codec = ShapeCodec.from_checkpoint()          # bundled checkpoints/shape_ae.pt, verified
    codes, centres = codec.encode_polygons(polys)  # polys: list of (V, 2) arrays, world frame
    # codes: Tensor (R, codec.latent_dim) in [-1, 1]; centres: Tensor (R, 2) polygon centroids
    pts = codec.decode(codes)                      # Tensor (R, P, 2), room-centred
    polys = codec.decode_polygons(codes, centres)  # list of (V, 2) arrays (or None), world frame

Polygons passed to :meth:`ShapeCodec.encode_polygons` may be anywhere: each is centred at its
own area centroid (:func:`polygon_centre`) before encoding and the centre is returned, so the
room model diffuses (centre, code) and :meth:`ShapeCodec.decode_polygons` adds the centre back.
Pass ``centred=True`` when the polygons are already room-centred (centres are then zeros).
Decoding to polygons runs the post-processing
:func:`sgpredict.geometry.postprocess.points_to_polygon` (outliers, tour, RDP, Manhattan).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from ..checkpoints import Checkpoint, bundled_checkpoint, load_checkpoint
from ..errors import InputError
from ..geometry.polygons import polygon_centre
from ..geometry.sampling import sample_boundary
from ..models.shape_ae import CHECKPOINT_KIND, ShapeAEConfig, ShapeAutoencoder

BUNDLED_NAME = "shape_ae.pt"


class ShapeCodec:
    """A trained :class:`ShapeAutoencoder` with polygon-level encode/decode (eval mode, CPU)."""

    def __init__(
        self,
        model: ShapeAutoencoder,
        num_input_points: int = 256,
        checkpoint: Checkpoint | None = None,
    ) -> None:
        self.model = model.eval()
        self.num_input_points = num_input_points
        self.checkpoint = checkpoint

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_checkpoint(
        cls, path: str | Path | None = None, expected_sha256: str | None = None
    ) -> ShapeCodec:
        """Load a shape-AE checkpoint (default: the bundled one), verified by SHA-256."""
        p = bundled_checkpoint(BUNDLED_NAME) if path is None else Path(path)
        ck = load_checkpoint(p, expected_sha256)
        if ck.config.get("kind") != CHECKPOINT_KIND:
            raise InputError(f"{p}: not a shape autoencoder checkpoint")
        cfg = ShapeAEConfig.from_dict(ck.config.get("model", {}))
        model = ShapeAutoencoder(cfg)
        try:
            model.load_state_dict(ck.state_dict)
        except RuntimeError as exc:
            raise InputError(f"{p}: weights do not match the stored config") from exc
        n_in = int(ck.config.get("num_input_points", 256))
        return cls(model, num_input_points=n_in, checkpoint=ck)

    @property
    def latent_dim(self) -> int:
        return self.model.latent_dim

    @property
    def device(self) -> torch.device:
        return next(self.model.parameters()).device

    def to(self, device: str | torch.device) -> ShapeCodec:
        """Move the network (encode returns codes there; decode accepts codes anywhere)."""
        self.model.to(device)
        return self

    @property
    def num_output_points(self) -> int:
        return self.model.cfg.num_output_points

    # ----------------------------------------------------------------- encoding
    @torch.no_grad()
    def encode_points(self, points: Tensor | np.ndarray, mask: Tensor | None = None) -> Tensor:
        """Codes (R, latent_dim) of room-centred boundary point clouds (R, N, 2) in metres."""
        if isinstance(points, Tensor):
            pts = points.to(device=self.device, dtype=torch.float32)
        else:
            pts = torch.as_tensor(np.asarray(points), dtype=torch.float32, device=self.device)
        if mask is not None:
            mask = mask.to(self.device)
        if pts.dim() != 3 or pts.shape[-1] != 2:
            raise ValueError(f"points must have shape (R, N, 2), got {tuple(pts.shape)}")
        if pts.shape[0] == 0:
            return torch.zeros(0, self.latent_dim, device=self.device)
        return self.model.encode(pts, mask)

    def sample_points(self, polygon: np.ndarray, rng: np.random.Generator | None = None):
        """``num_input_points`` boundary points (N, 2) of one polygon (even spacing w/o rng)."""
        return sample_boundary(polygon, self.num_input_points, rng=rng)

    def encode_polygons(
        self,
        polygons: Sequence[np.ndarray],
        centred: bool = False,
    ) -> tuple[Tensor, Tensor]:
        """Codes (R, latent_dim) and centres (R, 2) of room polygons (each (V, 2), metres).

        Boundary points are evenly spaced along each polygon (deterministic).
        """
        centres = np.zeros((len(polygons), 2))
        clouds = np.zeros((len(polygons), self.num_input_points, 2))
        for i, poly in enumerate(polygons):
            p = np.asarray(poly, dtype=np.float64)
            if not centred:
                centres[i] = polygon_centre(p)
            clouds[i] = self.sample_points(p - centres[i])
        codes = self.encode_points(clouds)  # (R, latent_dim) on self.device
        return codes, torch.as_tensor(centres, dtype=torch.float32, device=codes.device)

    # ----------------------------------------------------------------- decoding
    @torch.no_grad()
    def decode(self, codes: Tensor) -> Tensor:
        """Room-centred boundary points (R, P, 2), metres, of codes (R, latent_dim), returned on
        the codes' device."""
        codes = torch.as_tensor(codes)
        if codes.dim() != 2 or codes.shape[1] != self.latent_dim:
            raise ValueError(f"codes must have shape (R, {self.latent_dim})")
        out = self.model.decode(codes.to(device=self.device, dtype=torch.float32))
        return out.to(codes.device)

    def decode_polygons(
        self,
        codes: Tensor,
        centres: Tensor | np.ndarray | None = None,
        manhattan: bool = True,
        settings=None,
    ) -> list[np.ndarray | None]:
        """Polygons (V, 2) in the world frame (centre added), None where post-processing failed.

        Post-processing: :func:`sgpredict.geometry.postprocess.points_to_polygon` with
        ``manhattan`` and optional ``settings`` (a ``PostprocessSettings``).
        """
        from ..geometry.postprocess import points_to_polygon

        pts = self.decode(codes).detach().cpu().double().numpy()  # (R, P, 2)
        if isinstance(centres, Tensor):
            centres = centres.detach().cpu().numpy()
        c = np.zeros((len(pts), 2)) if centres is None else np.asarray(centres, dtype=np.float64)
        out: list[np.ndarray | None] = []
        for i in range(len(pts)):
            res = points_to_polygon(pts[i], manhattan=manhattan, settings=settings)
            out.append(None if not res.ok or res.polygon is None else res.polygon + c[i])
        return out


def evaluate_reconstruction(
    codec: ShapeCodec,
    polygons: Sequence[np.ndarray],
    manhattan: bool = True,
    settings=None,
    batch_size: int = 256,
) -> dict:
    """Round-trip room polygons through encode -> decode -> post-processing; compare by IoU.

    Returns a JSON-like report: ``rooms``, ``ok`` (fraction post-processed successfully),
    ``iou_median``, ``iou_mean``, ``iou_p10``, ``frac_iou_ge_0.9`` (failures count as IoU 0),
    ``chamfer_m`` (mean symmetric Chamfer, metres, between decoded points and evenly spaced
    true boundary points), ``code_std`` (min / median / max over the code dimensions of the
    per-dimension standard deviation) and ``code_abs_max``, ``by_vertices`` (the same IoU
    figures per true vertex count), and ``ious`` (one per room, in input order).
    """
    from ..geometry.polygons import iou as polygon_iou
    from ..models.shape_ae import chamfer_distance

    ious: list[float] = []
    chamfers: list[float] = []
    oks: list[bool] = []
    all_codes: list[Tensor] = []
    for start in range(0, len(polygons), batch_size):
        chunk = [np.asarray(p, dtype=np.float64) for p in polygons[start : start + batch_size]]
        codes, centres = codec.encode_polygons(chunk)
        all_codes.append(codes.cpu())
        truth = np.stack(
            [
                sample_boundary(p - c, codec.num_output_points)
                for p, c in zip(chunk, centres.cpu().double().numpy(), strict=True)
            ]
        )  # (R, P, 2) room-centred, evenly spaced
        decoded = codec.decode(codes)  # (R, P, 2)
        chamfers.extend(
            chamfer_distance(
                decoded.cpu(), torch.as_tensor(truth, dtype=torch.float32), squared=False
            )
            .div(2.0)
            .tolist()
        )
        polys = codec.decode_polygons(codes, centres, manhattan=manhattan, settings=settings)
        for true, pred in zip(chunk, polys, strict=True):
            oks.append(pred is not None)
            ious.append(0.0 if pred is None else float(polygon_iou(true, pred)))
    arr = np.asarray(ious)
    verts = np.asarray([len(p) for p in polygons])

    def stats(values: np.ndarray) -> dict:
        return {
            "rooms": int(len(values)),
            "iou_median": float(np.median(values)),
            "iou_mean": float(values.mean()),
            "iou_p10": float(np.percentile(values, 10)),
            "frac_iou_ge_0.9": float((values >= 0.9).mean()),
        }

    report = stats(arr)
    report["ok"] = float(np.mean(oks))
    report["chamfer_m"] = float(np.mean(chamfers))
    codes_all = torch.cat(all_codes)  # (R, latent_dim)
    std = codes_all.std(dim=0) if len(codes_all) > 1 else torch.zeros(codec.latent_dim)
    report["code_std"] = {"min": float(std.min()), "median": float(std.median()),
                          "max": float(std.max())}  # fmt: skip
    report["code_abs_max"] = float(codes_all.abs().max())
    report["by_vertices"] = {str(int(v)): stats(arr[verts == v]) for v in np.unique(verts)}
    report["ious"] = [round(x, 5) for x in ious]
    return report
