"""Pieces shared by the room-layer and object-layer reports: options, metric entries, the
features protocol block and the FID/KID computation over rendered item sets."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import fid as fidlib

#: (key, paper column, table scale, table unit): table_value = value / scale (IoU: * 100).
ROOM_METRICS: tuple[tuple[str, str, float, str], ...] = (
    ("fid", "FID", 1.0, ""),
    ("kid", "KID", 1e-3, "x 0.001"),
    ("degree_mmd", "Degree MMD^2", 1e-2, "x 0.01"),
    ("clustering_mmd", "Clustering MMD^2", 1e-2, "x 0.01"),
    ("iou", "Room IoU", 1e-2, "%"),
    ("dist_connected", "Dist. connected", 1.0, "m"),
    ("label_kl", "Node (label) KL", 1e-2, "x 0.01"),
    ("edge_l1", "Edge diff L1", 1.0, ""),
    ("edge_l2", "Edge diff L2", 1.0, ""),
    ("room_count_kl", "Num nodes KL", 1e-2, "x 0.01"),
)


@dataclass
class EvaluateOptions:
    """Settings of one evaluation (every one of them is written into the protocol)."""

    fid: bool = True  # compute FID/KID (needs Inception weights)
    inception: str | Path | None = None  # local TorchScript weights, else the packaged ones
    cache_dir: Path | None = field(default_factory=fidlib.default_cache_dir)  # None = no cache
    seed: int = 0
    threads: int | None = None  # torch threads for Inception (None = all available cores)
    batch_size: int = 32
    render_size: int = 256
    render_extent: float = 12.0
    kid_subsets: int = fidlib.KID_SUBSETS
    max_rooms: int = 2000  # object layer: rooms per set rendered for object FID/KID (sampled)


ProgressFn = Callable[[str, int, int], None]  # (task, advance, total)


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def metric_entry(
    key: str,
    value: float | None,
    *,
    reference_value: float | None = None,
    reason: str | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """One metric of the report, raw and in the paper's table units."""
    spec = {k: (name, scale, unit) for k, name, scale, unit in ROOM_METRICS}
    name, scale, unit = spec.get(key, (key, 1.0, ""))
    v = _finite(value)
    entry: dict[str, Any] = {
        "name": name,
        "value": v,
        "table_value": None if v is None else v / scale,
        "table_unit": unit,
        "available": v is not None,
        "reason": reason if v is None else None,
    }
    if v is None and entry["reason"] is None:
        entry["reason"] = "undefined for these sets"
    if reference_value is not None or key in ("iou", "dist_connected"):
        r = _finite(reference_value)
        entry["reference_value"] = r
        entry["reference_table_value"] = None if r is None else r / scale
    entry.update(extra)
    return entry


def features_protocol(weights: fidlib.WeightsInfo | None, options: EvaluateOptions) -> dict:
    """The ``protocol.features`` block: extractor, weights hash, pre-processing, KID settings."""
    if not options.fid:
        return {"available": False, "reason": "disabled (--no-fid)"}
    assert weights is not None
    return {
        "available": weights.available,
        "reason": weights.reason,
        "extractor": "FID Inception-v3, 2048-d pool features (TorchScript, torch.jit.load)",
        "weights_source": weights.source,
        "weights_path": None if weights.path is None else str(weights.path),
        "weights_sha256": weights.sha256,
        "weights_are_standard": weights.is_standard,
        "standard_sha256": fidlib.STANDARD_SHA256,
        "preprocessing": fidlib.RESIZE_TEXT,
        "fid": "||mu_r - mu_g||^2 + Tr(S_r + S_g - 2 (S_r S_g)^(1/2)), covariances with N - 1",
        "kid_kernel": fidlib.KID_KERNEL_TEXT,
        "kid_subsets": options.kid_subsets,
        "kid_max_subset_size": fidlib.KID_MAX_SUBSET,
        "cache_dir": None if options.cache_dir is None else str(options.cache_dir),
    }


def fid_kid(
    ref_items: tuple[list[str], Callable[[int], Any]],
    gen_items: tuple[list[str], Callable[[int], Any]],
    protocol: str,
    weights: fidlib.WeightsInfo,
    options: EvaluateOptions,
    progress: ProgressFn | None = None,
    label: str = "Inception features",
) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """(fid entry, kid entry, info) for two item sets given as (content hashes, render(i))."""
    if not weights.available:
        reason = weights.reason or "no Inception weights"
        return (
            metric_entry("fid", None, reason=reason),
            metric_entry("kid", None, reason=reason, std=None, subset_size=None),
            {},
        )
    extractor = fidlib.InceptionExtractor(weights, options.batch_size, options.threads)
    total = len(ref_items[0]) + len(gen_items[0])

    def advance(n: int) -> None:
        if progress is not None:
            progress(label, n, total)

    t0 = time.perf_counter()
    f_ref, ref_cached = fidlib.cached_features(
        extractor, protocol, ref_items[0], ref_items[1], options.cache_dir, advance
    )
    f_gen, gen_cached = fidlib.cached_features(
        extractor, protocol, gen_items[0], gen_items[1], options.cache_dir, advance
    )
    t1 = time.perf_counter()
    fid_value = fidlib.frechet_distance(f_ref, f_gen)
    t2 = time.perf_counter()
    rng = np.random.default_rng(options.seed)
    kid_mean, kid_std, m = fidlib.kernel_inception_distance(
        f_ref, f_gen, rng, subsets=options.kid_subsets
    )
    t3 = time.perf_counter()
    info = {
        "reference_features_cached": ref_cached,
        "generated_features_cached": gen_cached,
        "features_s": t1 - t0,
        "render_s": extractor.render_s,
        "inception_s": extractor.network_s,
        "fid_s": t2 - t1,
        "kid_s": t3 - t2,
    }
    kid_std_table = None if not math.isfinite(kid_std) else kid_std / 1e-3
    return (
        metric_entry("fid", fid_value, reason="fewer than 2 images in a set"),
        metric_entry(
            "kid",
            kid_mean,
            reason="fewer than 2 images in a set",
            std=_finite(kid_std),
            table_std=kid_std_table,
            subset_size=m,
        ),
        info,
    )
