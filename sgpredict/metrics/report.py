"""``sgpredict evaluate``: the paper's room-layer metrics (and the object layer) as a report.

The report is a JSON-able dict with stable keys:

* ``protocol``: everything needed to reproduce the numbers (set sizes, render settings,
  feature extractor and its weights' SHA-256, pre-processing, kernels, KL convention, seed);
* ``metrics``: one entry per metric, in the paper's column order, each with ``value`` (raw),
  ``table_value`` (in the paper's table units), ``table_unit``, ``available`` and ``reason``
  (why a metric could not be computed), and for single-set metrics ``reference_value``;
* ``partial`` (with ``--partial``): completion-consistency figures;
* ``timings_s``: seconds spent per metric group.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..io.json import dumps_scene, load_scenes
from ..schema import SceneGraph
from . import fid as fidlib
from . import geometry, graph, labels
from .common import (
    ROOM_METRICS,
    EvaluateOptions,
    ProgressFn,
    _finite,
    features_protocol,
    fid_kid,
    metric_entry,
)
from .objects import evaluate_objects

REPORT_VERSION = "1"

__all__ = [
    "REPORT_VERSION",
    "ROOM_METRICS",
    "EvaluateOptions",
    "ProgressFn",
    "evaluate",
    "evaluate_objects",
    "evaluate_rooms",
    "evaluate_scenes",
    "features_protocol",
    "fid_kid",
    "load_scene_set",
    "metric_entry",
    "table_values",
]


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("sgpredict")
    except Exception:  # not installed (run from a source tree)
        return "unknown"


def load_scene_set(path: str | Path, what: str) -> list[tuple[str, SceneGraph]]:
    """All (name, scene) of a folder of scene files or a JSONL file; InputError when empty."""
    scenes = list(load_scenes(path))
    if not scenes:
        raise InputError(f"{path}: no scene graphs found ({what})")
    return scenes


def scene_hash(scene: SceneGraph) -> str:
    """SHA-256 of the scene's canonical JSON (the cache key of its render)."""
    return hashlib.sha256(dumps_scene(scene, indent=None).encode()).hexdigest()


def set_summary(path: str | Path | None, scenes: Sequence[SceneGraph]) -> dict[str, Any]:
    return {
        "path": None if path is None else str(path),
        "scenes": len(scenes),
        "rooms": sum(len(s.rooms) for s in scenes),
        "connections": sum(len(s.connections) for s in scenes),
        "objects": sum(len(s.objects) for s in scenes),
    }


def layout_protocol(options: EvaluateOptions) -> str:
    """The render/feature protocol string that keys the layout feature cache."""
    return (
        f"layout|size={options.render_size}|extent={options.render_extent}|"
        f"centre=bbox|{fidlib.RESIZE_TEXT}"
    )


def evaluate_rooms(
    ref: Sequence[SceneGraph],
    gen: Sequence[SceneGraph],
    options: EvaluateOptions | None = None,
    progress: ProgressFn | None = None,
) -> tuple[dict[str, Any], dict[str, Any], dict[str, float]]:
    """(protocol additions, metrics, timings) of the room layer: the paper's ten metrics."""
    from ..render.layout import render_layout

    options = options or EvaluateOptions()
    timings: dict[str, float] = {}
    metrics: dict[str, Any] = {}

    t = time.perf_counter()
    weights = fidlib.locate_weights(options.inception) if options.fid else None
    if options.fid and weights is not None:

        def items(scenes: Sequence[SceneGraph]):
            def render(i: int):
                return render_layout(
                    scenes[i], size=options.render_size, extent=options.render_extent
                )

            return [scene_hash(s) for s in scenes], render

        fid_e, kid_e, info = fid_kid(
            items(ref),
            items(gen),
            layout_protocol(options),
            weights,
            options,
            progress,
            "Inception features (layouts)",
        )
        timings.update({f"fid_kid.{k}": v for k, v in info.items() if k.endswith("_s")})
        cache_info = {k: v for k, v in info.items() if k.endswith("_cached")}
    else:
        fid_e = metric_entry("fid", None, reason="disabled (--no-fid)")
        kid_e = metric_entry("kid", None, reason="disabled (--no-fid)", std=None)
        cache_info = {}
    metrics["fid"], metrics["kid"] = fid_e, kid_e
    timings["fid_kid"] = time.perf_counter() - t

    t = time.perf_counter()
    adj_ref = [graph.adjacency(s) for s in ref]
    adj_gen = [graph.adjacency(s) for s in gen]
    metrics["degree_mmd"] = metric_entry(
        "degree_mmd", graph.degree_mmd(adj_ref, adj_gen), reason="a set has no non-empty graph"
    )
    timings["degree_mmd"] = time.perf_counter() - t
    t = time.perf_counter()
    metrics["clustering_mmd"] = metric_entry(
        "clustering_mmd",
        graph.clustering_mmd(adj_ref, adj_gen),
        reason="a set has no non-empty graph",
    )
    timings["clustering_mmd"] = time.perf_counter() - t

    t = time.perf_counter()
    g_ref, g_gen = geometry.geometry_stats(ref), geometry.geometry_stats(gen)
    metrics["iou"] = metric_entry(
        "iou",
        g_gen.iou,
        reference_value=g_ref.iou,
        reason="no scene with two or more rooms",
        scenes=g_gen.scenes_with_pairs,
    )
    metrics["dist_connected"] = metric_entry(
        "dist_connected",
        g_gen.dist_connected,
        reference_value=g_ref.dist_connected,
        reason="no scene with a connection",
        scenes=g_gen.scenes_with_connections,
        centroid_value=_finite(g_gen.dist_connected_centroid),
        reference_centroid_value=_finite(g_ref.dist_connected_centroid),
    )
    timings["iou_dist_connected"] = time.perf_counter() - t

    t = time.perf_counter()
    lc_ref, lc_gen = labels.label_counts(ref), labels.label_counts(gen)
    no_labels = lc_ref.sum() == 0 or lc_gen.sum() == 0
    metrics["label_kl"] = metric_entry(
        "label_kl",
        float("nan") if no_labels else labels.kl_divergence(lc_ref, lc_gen),
        reason="a set has no labelled room",
    )
    timings["label_kl"] = time.perf_counter() - t
    t = time.perf_counter()
    e_ref, e_gen = labels.edge_matrix(ref), labels.edge_matrix(gen)
    l1, l2 = labels.edge_differences(e_ref, e_gen)
    c1, c2 = labels.edge_differences(
        labels.edge_matrix(ref, "conditional"), labels.edge_matrix(gen, "conditional")
    )
    metrics["edge_l1"] = metric_entry("edge_l1", l1, conditional_value=c1)
    metrics["edge_l2"] = metric_entry("edge_l2", l2, conditional_value=c2)
    timings["edge_l1_l2"] = time.perf_counter() - t
    t = time.perf_counter()
    nc_ref, nc_gen = labels.room_count_histograms(ref, gen)
    metrics["room_count_kl"] = metric_entry("room_count_kl", labels.kl_divergence(nc_ref, nc_gen))
    timings["room_count_kl"] = time.perf_counter() - t

    protocol = {
        "render": {
            "style": "layout",
            "size_px": options.render_size,
            "extent_m": options.render_extent,
            "centre": "centre of the bounding box of all room polygons",
            "background": "white",
            "rooms": "filled with sgpredict.vocab.ROOM_COLOURS, file order, no anti-aliasing",
        },
        "features": {**features_protocol(weights, options), **cache_info},
        "graph": {
            "kernel": graph.KERNEL_NAME,
            "kernel_text": graph.KERNEL_TEXT,
            "estimator": "biased V-statistic MMD^2 (diagonal terms included)",
            "degree_sigma": graph.DEGREE_SIGMA,
            "clustering_sigma": graph.CLUSTERING_SIGMA,
            "clustering_bins": graph.CLUSTERING_BINS,
            "reference_graphs": sum(1 for a in adj_ref if len(a)),
            "generated_graphs": sum(1 for a in adj_gen if len(a)),
        },
        "geometry": {
            "iou": "per scene: mean IoU over all room pairs; then mean over scenes with >= 2 "
            "rooms; raw = fraction, table = %",
            "dist_connected": "per scene: mean polygon-to-polygon gap (m, 0 when touching) "
            "over connections; then mean over scenes with >= 1 connection",
        },
        "labels": {
            "kl": "KL(P_ref || P_gen), natural log, both smoothed p = (f + eps) / sum(f + eps)",
            "eps": labels.KL_EPS,
            "edge_matrix": "E[a,b] = connections joining categories {a,b} / all connections "
            "(joint, all scenes pooled); L1 = sum |E_ref - E_gen|, L2 = sqrt(sum (E_ref - "
            "E_gen)^2) over the 153 unordered category pairs",
            "edge_matrix_conditional": "conditional_value: same with E[a,b] = connected room "
            "pairs / room pairs of categories {a,b} in one scene",
            "unlabelled_rooms": {
                "reference": sum(1 for s in ref for r in s.rooms if r.label is None),
                "generated": sum(1 for s in gen for r in s.rooms if r.label is None),
            },
        },
    }
    return protocol, metrics, timings


def table_values(report: dict[str, Any]) -> dict[str, Any]:
    """Each metric of an :func:`evaluate` report in the paper's table units (None where the
    metric was not available); entries that are not metrics are passed through."""
    return {
        k: (v.get("table_value") if isinstance(v, dict) else v)
        for k, v in report["metrics"].items()
    }


def evaluate(
    ref_path: str | Path,
    gen_path: str | Path,
    options: EvaluateOptions | None = None,
    layer: str = "rooms",
    partial_path: str | Path | None = None,
    progress: ProgressFn | None = None,
    truth_path: str | Path | None = None,
) -> dict[str, Any]:
    """Load both sets (and the partial inputs, and their full scenes) and return the full
    evaluation report (``accuracy`` against ``truth_path``: :mod:`sgpredict.metrics.accuracy`)."""
    options = options or EvaluateOptions()
    if truth_path is not None and partial_path is None:
        raise InputError("--truth needs --partial (the inputs the truth scenes belong to)")
    if layer not in ("rooms", "objects"):
        raise InputError(f"unknown layer {layer!r}; choose rooms or objects")
    t = time.perf_counter()
    ref_named = load_scene_set(ref_path, "reference set")
    gen_named = load_scene_set(gen_path, "generated set")
    ref = [s for _, s in ref_named]
    gen = [s for _, s in gen_named]
    # the truth is read before any metric runs, so that a bad --truth fails at once
    truth_named = None if truth_path is None else load_scene_set(truth_path, "truth scenes")
    timings = {"load": time.perf_counter() - t}

    report: dict[str, Any] = {
        "report_version": REPORT_VERSION,
        "sgpredict_version": _version(),
        "layer": layer,
        "protocol": {
            "reference": set_summary(ref_path, ref),
            "generated": set_summary(gen_path, gen),
            "seed": options.seed,
        },
    }
    if layer == "rooms":
        protocol, metrics, t_metrics = evaluate_rooms(ref, gen, options, progress)
    else:
        protocol, metrics, t_metrics = evaluate_objects(ref, gen, options, progress)
    report["protocol"].update(protocol)
    report["metrics"] = metrics
    timings.update(t_metrics)

    if partial_path is not None:
        from .partial import evaluate_partial

        t = time.perf_counter()
        partial_named = load_scene_set(partial_path, "partial inputs")
        report["partial"] = evaluate_partial(partial_named, gen_named)
        timings["partial"] = time.perf_counter() - t
        if truth_named is not None:
            from .accuracy import evaluate_accuracy

            t = time.perf_counter()
            acc = evaluate_accuracy(partial_named, gen_named, truth_named)
            report["accuracy"] = {"truth": set_summary(truth_path, [s for _, s in truth_named])}
            report["accuracy"].update(acc)
            timings["accuracy"] = time.perf_counter() - t
    timings["total"] = sum(v for k, v in timings.items() if "." not in k)
    report["timings_s"] = {k: round(v, 4) for k, v in timings.items()}
    return report


def evaluate_scenes(
    ref_path: str | Path, scenes: Sequence[SceneGraph], options: EvaluateOptions | None = None
) -> dict[str, Any]:
    """:func:`evaluate` of in-memory ``scenes`` (room layer) against the set at ``ref_path``,
    through a temporary JSON-lines file (for scripts that decode scenes and score them)."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="sgpredict-eval-") as tmp:
        path = Path(tmp) / "generated.jsonl"
        path.write_text("".join(dumps_scene(s, indent=None) for s in scenes))
        return evaluate(ref_path, path, options)
