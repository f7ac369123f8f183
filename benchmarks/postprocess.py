"""Benchmark of the room-boundary post-processing: recovery rate and time per stage.

Generated truth: random Manhattan polygons (rectangles, L, U, T, combs; 4-16 corners; 2-12 m
bounding-box sides; walls >= 1 m), boundary points sampled at 128 and 256 with 3 cm Gaussian
noise and 5% outliers (uniform in the bounding box grown by 1 m). A case passes when the
recovered polygon has IoU >= 0.95 with the truth; every result must be a valid simple polygon
or an explicit failure.

Prints the recovery figures, the median / p95 / p99 time per stage (wall clock and the
calling thread's CPU time, milliseconds) for 128 and 256 points, and the Manhattan stage per solver
(exact DP vs the paper's MIQP with GSCIP) on the first ``--miqp-cases`` cases.

    .venv/bin/python benchmarks/postprocess.py --cases 1000
    .venv/bin/python benchmarks/postprocess.py --cases 1000 --sampling iid
    .venv/bin/python benchmarks/postprocess.py --cases 1000 --preset quick   # or paper
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, replace

import numpy as np

from sgpredict.geometry.polygons import iou, is_valid_polygon
from sgpredict.geometry.postprocess import PostprocessSettings, points_to_polygon
from sgpredict.geometry.shapes import SHAPE_KINDS, noisy_boundary_points, random_manhattan_polygon

STAGES = ("outliers", "order", "spikes", "simplify", "manhattan", "refit", "total")


def _pct(values: list[float]) -> tuple[float, float, float]:
    v = np.asarray(values, dtype=np.float64)
    return tuple(float(x) for x in np.percentile(v, [50, 95, 99])) if len(v) else (np.nan,) * 3


def run(
    cases: int, seed: int, stratified: bool, miqp_cases: int, settings: PostprocessSettings
) -> dict:
    """Run the benchmark; returns all figures as a dict (also printed by main)."""
    rng = np.random.default_rng(seed)
    dp_settings = settings
    miqp_settings = replace(settings, manhattan_solver="miqp")
    # Warm up (imports, OR-Tools and SCIP initialisation) outside the timings.
    warm = random_manhattan_polygon(np.random.default_rng(999), "L")
    wpts, _ = noisy_boundary_points(warm, 128, np.random.default_rng(999))
    points_to_polygon(wpts)
    points_to_polygon(wpts, settings=miqp_settings)

    records = []
    solver_rows = []
    t0 = time.perf_counter()
    for i in range(cases):
        kind = SHAPE_KINDS[i % len(SHAPE_KINDS)]
        n = (128, 256)[(i // len(SHAPE_KINDS)) % 2]
        truth = random_manhattan_polygon(rng, kind)
        pts, _ = noisy_boundary_points(truth, n, rng, stratified=stratified)
        res = points_to_polygon(pts, settings=dp_settings)
        valid = res.ok and is_valid_polygon(res.polygon)
        score = iou(res.polygon, truth) if res.ok else 0.0
        records.append(
            dict(
                kind=kind,
                n=n,
                corners_true=len(truth),
                ok=res.ok,
                valid=valid,
                iou=score,
                reason=res.reason,
                wall=dict(res.diagnostics["time_ms"]),
                cpu=dict(res.diagnostics["cpu_ms"]),
                vertices=res.diagnostics.get("simplified_vertices", 0),
            )
        )
        if i < miqp_cases and res.ok:
            other = points_to_polygon(pts, settings=miqp_settings)
            if other.ok:
                a, b = res.diagnostics["objective"], other.diagnostics["objective"]
                solver_rows.append(
                    dict(
                        m=res.diagnostics["simplified_vertices"],
                        dp_wall=res.diagnostics["time_ms"]["manhattan"],
                        dp_cpu=res.diagnostics["cpu_ms"]["manhattan"],
                        miqp_wall=other.diagnostics["time_ms"]["manhattan"],
                        miqp_cpu=other.diagnostics["cpu_ms"]["manhattan"],
                        rel_diff=abs(a - b) / max(1.0, abs(a)),
                    )
                )
    elapsed = time.perf_counter() - t0

    ious = np.array([r["iou"] for r in records])
    out: dict = {
        "cases": cases,
        "seed": seed,
        "sampling": "stratified" if stratified else "iid",
        "settings": asdict(settings),
        "elapsed_s": elapsed,
        "pass_rate": float(np.mean(ious >= 0.95)),
        "failures": int(sum(not r["ok"] for r in records)),
        "invalid": int(sum(r["ok"] and not r["valid"] for r in records)),
        "iou_median": float(np.median(ious)),
        "iou_p1": float(np.percentile(ious, 1)),
        "iou_min": float(ious.min()),
        "failure_reasons": sorted({r["reason"] for r in records if not r["ok"]}),
        "per_kind": {},
        "timing": {},
        "solvers": {},
    }
    for kind in SHAPE_KINDS:
        for n in (128, 256):
            sel = [r for r in records if r["kind"] == kind and r["n"] == n]
            if sel:
                out["per_kind"][f"{kind}/{n}"] = {
                    "cases": len(sel),
                    "pass_rate": float(np.mean([r["iou"] >= 0.95 for r in sel])),
                    "iou_min": float(min(r["iou"] for r in sel)),
                }
    for n in (128, 256):
        sel = [r for r in records if r["n"] == n]
        out["timing"][str(n)] = {
            clock: {st: _pct([r[clock].get(st, 0.0) for r in sel]) for st in STAGES}
            for clock in ("wall", "cpu")
        }
    if solver_rows:
        for name in ("dp", "miqp"):
            out["solvers"][name] = {
                "wall": _pct([r[f"{name}_wall"] for r in solver_rows]),
                "cpu": _pct([r[f"{name}_cpu"] for r in solver_rows]),
            }
        out["solvers"]["instances"] = len(solver_rows)
        out["solvers"]["vertices_median"] = float(np.median([r["m"] for r in solver_rows]))
        out["solvers"]["vertices_max"] = int(max(r["m"] for r in solver_rows))
        out["solvers"]["max_rel_objective_diff"] = float(max(r["rel_diff"] for r in solver_rows))
    return out


def equivalence(instances: int, seed: int) -> dict:
    """DP vs MIQP optimum on random small instances (5-9 vertices): the largest relative
    objective difference and the time per instance of each solver (ms, median / p95 / p99)."""
    from sgpredict.geometry.manhattan import solve_dp, solve_miqp

    rng = np.random.default_rng(seed)
    worst, t_dp, t_miqp = 0.0, [], []
    solve_miqp(rng.uniform(0, 3, (5, 2)), 0.05)  # warm-up
    for _ in range(instances):
        m = int(rng.integers(5, 10))
        p = rng.uniform(-3, 3, (m, 2)) if rng.random() < 0.5 else _noisy_ring(rng, m)
        t = time.thread_time()
        a = solve_dp(p, 0.05)[0].objective
        t_dp.append((time.thread_time() - t) * 1e3)
        t = time.thread_time()
        b = solve_miqp(p, 0.05)[0].objective
        t_miqp.append((time.thread_time() - t) * 1e3)
        worst = max(worst, abs(a - b) / max(1.0, abs(a)))
    return {
        "instances": instances,
        "max_rel_diff": worst,
        "dp_cpu": _pct(t_dp),
        "miqp_cpu": _pct(t_miqp),
    }


def _noisy_ring(rng: np.random.Generator, m: int) -> np.ndarray:
    t = np.sort(rng.uniform(0, 2 * np.pi, size=m))
    ring = np.stack([3 * np.sign(np.cos(t)) * np.abs(np.cos(t)) ** 0.3, 2 * np.sin(t)], axis=1)
    return ring + rng.normal(0, 0.2, size=ring.shape)


def _print(out: dict) -> None:
    print(
        f"post-processing benchmark: {out['cases']} cases, seed {out['seed']}, "
        f"{out['sampling']} boundary sampling, {out['elapsed_s']:.1f} s"
    )
    print("settings: " + ", ".join(f"{k}={v}" for k, v in out["settings"].items()))
    print(
        f"recovery: IoU >= 0.95 in {100 * out['pass_rate']:.1f}% of cases; "
        f"explicit failures {out['failures']}; invalid polygons {out['invalid']}; "
        f"IoU median {out['iou_median']:.4f}, p1 {out['iou_p1']:.4f}, min {out['iou_min']:.4f}"
    )
    for reason in out["failure_reasons"]:
        print(f"  failure: {reason}")
    print("per kind / points: pass rate (min IoU)")
    print(
        "  "
        + "  ".join(
            f"{k} {100 * v['pass_rate']:.1f}% ({v['iou_min']:.3f})"
            for k, v in out["per_kind"].items()
        )
    )
    for n, clocks in out["timing"].items():
        for clock, stages in clocks.items():
            print(f"time per stage, {n} points, {clock} ms (median / p95 / p99):")
            for st, (a, b, c) in stages.items():
                print(f"  {st:10s} {a:8.2f} {b:8.2f} {c:8.2f}")
    if out["solvers"]:
        s = out["solvers"]
        print(
            f"Manhattan stage per solver on {s['instances']} cases "
            f"(vertices median {s['vertices_median']:.0f}, max {s['vertices_max']}), "
            f"ms median / p95 / p99:"
        )
        for name in ("dp", "miqp"):
            w, c = s[name]["wall"], s[name]["cpu"]
            print(
                f"  {name:5s} wall {w[0]:8.2f} {w[1]:8.2f} {w[2]:8.2f}   "
                f"cpu {c[0]:8.2f} {c[1]:8.2f} {c[2]:8.2f}"
            )
        print(f"  max relative objective difference dp vs miqp: {s['max_rel_objective_diff']:.2e}")
    if "equivalence" in out:
        e = out["equivalence"]
        print(
            f"equivalence on {e['instances']} random 5-9 vertex instances: max relative "
            f"objective difference {e['max_rel_diff']:.2e}; cpu ms per instance (median / p95 "
            f"/ p99): dp {e['dp_cpu'][0]:.2f} {e['dp_cpu'][1]:.2f} {e['dp_cpu'][2]:.2f}, "
            f"miqp {e['miqp_cpu'][0]:.2f} {e['miqp_cpu'][1]:.2f} {e['miqp_cpu'][2]:.2f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--sampling",
        choices=("stratified", "iid"),
        default="stratified",
        help="boundary sampling: one point per equal perimeter piece, or independent uniform",
    )
    ap.add_argument("--miqp-cases", type=int, default=100, help="cases also solved by MIQP")
    ap.add_argument(
        "--equivalence", type=int, default=0, help="random instances for the DP = MIQP check"
    )
    ap.add_argument(
        "--rdp-tolerance", type=float, default=None, help="override (the paper uses 0.5 m)"
    )
    ap.add_argument(
        "--preset",
        choices=("default", "quick", "paper"),
        default="default",
        help="sgpredict's settings, the quick ones of completion's union steps (no TSP, no "
        "spike pruning), or the paper's pipeline as written",
    )
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args()
    settings = {
        "default": PostprocessSettings,
        "quick": PostprocessSettings.quick,
        "paper": PostprocessSettings.paper,
    }[args.preset]()
    if args.rdp_tolerance is not None:
        settings = replace(settings, rdp_tolerance=args.rdp_tolerance)
    out = run(args.cases, args.seed, args.sampling == "stratified", args.miqp_cases, settings)
    if args.equivalence:
        out["equivalence"] = equivalence(args.equivalence, args.seed)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        _print(out)


if __name__ == "__main__":
    main()
