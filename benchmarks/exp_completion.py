"""Experiment: room-layer completion from rectangular patches (the paper's Tables 2 and 3).

Two settings, each comparing diffusion with retrieval and printing the ground-truth row:

* ``synthetic``: the masked synthetic test split (``sgpredict data mask``), in distribution;
* ``real``: out of distribution: the real 3D-FRONT houses and the Matterport3D house in
  ../shared/data, imported, then masked with ``--patches`` random rectangular patches each
  (the same protocol), completed by models trained on synthetic data only.

For every method the completions are written to ``runs/exp_completion/SETTING/METHOD/``
(``--out`` for another folder; ``--checkpoints`` for other models than the bundled ones) and
evaluated with ``sgpredict evaluate REF GEN --partial PARTIAL`` (the library call), REF being
the full scenes the partial inputs were cut from. The script prints one markdown table in the
paper's units plus the completion-consistency figures, and writes the reports as JSON.

Run: .venv/bin/python benchmarks/exp_completion.py synthetic --n 1024
     .venv/bin/python benchmarks/exp_completion.py real --patches 16
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import torch

from sgpredict.io.json import dump_scene, load_scene
from sgpredict.metrics.report import EvaluateOptions, evaluate
from sgpredict.pipeline import Completer
from sgpredict.rooms import cleanup
from sgpredict.rooms import conditioning as rooms_conditioning
from sgpredict.rooms.guidance import COMPLETION_GUIDANCE

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data"
RUNS = REPO / "runs" / "exp_completion"
COLUMNS = [
    ("fid", "FID"),
    ("kid", "KID x0.001"),
    ("degree_mmd", "Degree x0.01"),
    ("clustering_mmd", "Clust. x0.01"),
    ("iou", "IoU %"),
    ("dist_connected", "Dist conn."),
    ("label_kl", "Node KL x0.01"),
    ("edge_l1", "Edge L1"),
    ("edge_l2", "Edge L2"),
    ("room_count_kl", "Count KL x0.01"),
]


def prepare_real(folder: Path, patches: int, seed: int) -> tuple[Path, Path]:
    """Import the real houses, cut ``patches`` partial inputs from each."""
    from sgpredict.data.masking import mask_scene
    from sgpredict.io.front3d import import_front3d
    from sgpredict.io.mp3d import load_mp3d

    full_dir, partial_dir = folder / "full", folder / "partial"
    for d in (full_dir, partial_dir):
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
    houses = []
    kept, dropped = import_front3d(sorted((SHARED / "3dfront").glob("*.json")))
    houses += [(Path(name).stem[:8], scene, True) for name, scene in kept]
    for name, reason in dropped:
        print(f"3D-FRONT {name}: dropped by the paper's filters ({reason})", file=sys.stderr)
    for level, scene in enumerate(load_mp3d(SHARED / "mp3d" / "17DRP5sb8fy.house")):
        if len(scene.rooms) >= 2:
            houses.append((f"mp3d_17DRP5sb8fy_L{level}", scene, False))
    rng = np.random.default_rng(seed)
    manhattan = {}
    for name, scene, is_manhattan in houses:
        for k in range(patches):
            partial = mask_scene(scene, rng)
            key = f"{name}_p{k:02d}"
            dump_scene(scene, full_dir / f"{key}.json")
            dump_scene(partial, partial_dir / f"{key}.json")
            manhattan[key] = is_manhattan
    (folder / "manhattan.json").write_text(json.dumps(manhattan, indent=1))
    print(f"real houses: {len(houses)}, partial inputs: {len(manhattan)}", file=sys.stderr)
    return full_dir, partial_dir


def run_method(
    method: str,
    partial_dir: Path,
    out_dir: Path,
    manhattan: dict[str, bool],
    steps: int | None,
    checkpoints: Path | None = None,
    guidance: bool | None = None,
    candidates: int | None = None,
    conditioning: str | None = None,
    rho_steps: int | None = None,
    pin_partial_centres: bool | None = None,
    full_union_polygon: bool = False,
    sample_seed: int = 0,
    without_steps: tuple[str, ...] = (),
    closed_min_rooms: int | None = None,
    cfg_scale: float = 1.0,
    notch_area: float | None = None,
    selection: str | None = None,
    through_walls: bool = False,
    frame: str | None = None,
    footprint_prior: str | None = None,
) -> dict:
    shutil.rmtree(out_dir, ignore_errors=True)
    out_dir.mkdir(parents=True)
    completers = {
        m: Completer(
            method=method,
            with_objects=False,
            steps=steps,
            manhattan=m,
            checkpoints=checkpoints,
            guidance=guidance if method == "diffusion" else None,
            candidates=candidates if method == "diffusion" else None,
            selection=selection if method == "diffusion" else None,
            conditioning=conditioning if method == "diffusion" else None,
            cfg_scale=cfg_scale if method == "diffusion" else 1.0,
            through_walls=through_walls and method == "diffusion",
            frame=frame if method == "diffusion" else None,
            footprint_prior=footprint_prior if method == "diffusion" else None,
        )
        for m in set(manhattan.values()) or {True}
    }
    if method == "diffusion":  # ablations of the partial-room conditioning
        for completer in completers.values():
            completer.rooms.rho_steps_override = rho_steps
            completer.rooms.pin_partial_centres = pin_partial_centres
            if full_union_polygon:
                completer.rooms.union_polygon = completer.rooms.to_polygon
            kept = completer.rooms.completion_steps
            unknown = set(without_steps) - {step.name for step in kept}
            if unknown:
                raise SystemExit(f"--without: no clean-up step named {sorted(unknown)}")
            kept = tuple(step for step in kept if step.name not in without_steps)
            closed = cleanup.find(kept, cleanup.ClosedInput)
            if closed_min_rooms is not None and closed is not None:
                closed = dataclasses.replace(closed, min_rooms=closed_min_rooms)
                kept = cleanup.replace(kept, closed)
            if notch_area is not None and cleanup.find(kept, cleanup.FillNotches) is not None:
                kept = cleanup.replace(kept, cleanup.FillNotches(max_area=notch_area))
            completer.rooms.completion_steps = kept
    failures, times = [], []
    files = sorted(partial_dir.glob("*.json"))
    if method == "diffusion":
        # batches of 64 scenes per network call (Completer.complete_many), one seed per batch
        groups: dict[bool, list[Path]] = {}
        for f in files:
            groups.setdefault(manhattan.get(f.stem, True), []).append(f)
        for flag, group in sorted(groups.items()):
            for b, start in enumerate(range(0, len(group), 64)):
                chunk = group[start : start + 64]
                scenes = [load_scene(f) for f in chunk]
                t0 = time.perf_counter()
                try:
                    results = completers[flag].complete_many(
                        scenes, seed=100_000 * sample_seed + 1000 * b + int(flag)
                    )
                except Exception as exc:  # noqa: BLE001 - counted and reported, never hidden
                    failures.extend(f"{f.name}: {exc}" for f in chunk)
                    continue
                per = (time.perf_counter() - t0) / len(chunk)
                times.extend([per] * len(chunk))
                for f, result in zip(chunk, results, strict=True):
                    dump_scene(result, out_dir / f.name)
        files = []
    for i, f in enumerate(files):
        scene = load_scene(f)
        completer = completers[manhattan.get(f.stem, True)]
        t0 = time.perf_counter()
        try:
            (result,) = completer.complete(scene, num_samples=1, seed=100_000 * sample_seed + i)
        except Exception as exc:  # noqa: BLE001 - counted and reported, never hidden
            failures.append(f"{f.name}: {exc}")
            continue
        times.append(time.perf_counter() - t0)
        dump_scene(result, out_dir / f.name)
    return {
        "completed": len(times),
        "failed": failures,
        "seconds_per_scene": float(np.median(times)) if times else None,
    }


def table(rows: list[tuple[str, dict]]) -> str:
    head = "| approach | " + " | ".join(c for _, c in COLUMNS) + " |"
    sep = "|---" * (len(COLUMNS) + 1) + "|"
    lines = [head, sep]
    for name, report in rows:
        cells = []
        for key, _ in COLUMNS:
            entry = report["metrics"].get(key, {})
            value = entry.get("table_value")
            cells.append("n/a" if value is None else f"{value:.3f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def consistency(rows: list[tuple[str, dict]]) -> str:
    lines = [
        "| approach | observed rooms preserved | mean partial area covered | "
        "partial rooms >= 99% covered | overlap with observed rooms |",
        "|---|---|---|---|---|",
    ]
    for name, report in rows:
        p = report.get("partial") or {}
        lines.append(f"| {name} | " + " | ".join(_consistency_cells(p)) + " |")
    return "\n".join(lines)


def _consistency_cells(p: dict) -> list[str]:
    def fmt(key: str, pct: bool = True) -> str:
        v = p.get(key)
        if isinstance(v, dict):
            v = v.get("value")
        if v is None:
            return "n/a"
        return f"{100 * v:.2f}%" if pct else f"{v:.4f}"

    return [
        fmt("observed_rooms_preserved"),
        fmt("partial_coverage_mean"),
        fmt("partial_rooms_covered_99"),
        fmt("overlap_with_observed_mean"),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("setting", choices=["synthetic", "real"])
    parser.add_argument("--n", type=int, default=1024, help="synthetic: scenes to complete")
    parser.add_argument("--patches", type=int, default=16, help="real: patches per house")
    parser.add_argument("--methods", default="diffusion,retrieval")
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--no-fid", action="store_true")
    parser.add_argument(
        "--masked", type=Path, default=REPO / "data" / "synth" / "test_masked",
        help="synthetic: the `sgpredict data mask` folder (default: the test split's)",
    )  # fmt: skip
    parser.add_argument(
        "--conditioning",
        default=None,
        help="diffusion: observation or zero-shot (default: the model's)",
    )
    parser.add_argument(
        "--selection",
        default=None,
        choices=["footprint", "count"],
        help="diffusion: which candidate is kept (Completer.selection; default: "
        "footprint with the checkpoint folder's retrieval index)",
    )
    parser.add_argument("--candidates", type=int, default=None,
                        help="diffusion: best-of-K completion (Completer.candidates; default "
                        "the predictor's)")  # fmt: skip
    parser.add_argument("--rho-steps", type=int, default=None,
                        help="diffusion: union steps of the 1,000-step chain (default: the "
                        "conditioning's, 200 observation / 10 zero-shot)")  # fmt: skip
    parser.add_argument("--pin-partial-centres", action="store_true", default=None,
                        help="diffusion: pin partial rooms' centres to their seen part "
                        "(default: only under zero-shot)")  # fmt: skip
    parser.add_argument("--no-partial-shift", action="store_true",
                        help="ablation: a decoded partial room is not shifted onto its seen "
                        "part before the union")  # fmt: skip
    parser.add_argument("--sample-seed", type=int, default=0,
                        help="diffusion: offset of the sampling seeds (another draw of the "
                        "same setting)")  # fmt: skip
    parser.add_argument("--full-union-polygon", action="store_true",
                        help="ablation: the union steps polygonise with the full "
                        "post-processing (TSP), not the quick one")  # fmt: skip
    parser.add_argument("--guide-iterations", type=int, default=None,
                        help="diffusion: gradient steps of layout guidance per reverse step "
                        "(default: COMPLETION_GUIDANCE's)")  # fmt: skip
    parser.add_argument("--guide-gravity", type=float, default=None,
                        help="diffusion: pull of layout guidance towards the layout's mean "
                        "centre, per gradient step (default: COMPLETION_GUIDANCE's)")  # fmt: skip
    parser.add_argument("--guide-inside", type=float, default=None,
                        help="diffusion: pull of layout guidance on new rooms into the "
                        "reference footprint, per gradient step (default: "
                        "COMPLETION_GUIDANCE's)")  # fmt: skip
    parser.add_argument("--seen-snap", type=float, default=None,
                        help="diffusion: metres within which a partly seen room's walls move "
                        "onto its seen part's (default: SEEN_SNAP; 0: off)")  # fmt: skip
    parser.add_argument("--no-seen-fit", action="store_true",
                        help="ablation: a decoded partial room is only shifted onto its seen "
                        "part before the union, not stretched or snapped")  # fmt: skip
    parser.add_argument("--seen-overlap", action="store_true",
                        help="ablation: a decoded partial room is shifted the least onto "
                        "its seen part, not away from the other input rooms")  # fmt: skip
    parser.add_argument("--closed-min-rooms", type=int, default=None,
                        help="diffusion: ClosedInput's min_rooms (inputs of fewer rooms are "
                        "never taken for a whole building; default: the preset's)")  # fmt: skip
    parser.add_argument("--cfg-scale", type=float, default=1.0,
                        help="diffusion: classifier-free guidance scale of observation "
                        "conditioning (1: the conditional output alone)")  # fmt: skip
    parser.add_argument("--notch-area", type=float, default=None,
                        help="diffusion: the largest free region (m^2) the completion clean-up "
                        "fills (default: the preset's, COMPLETION_NOTCH_MAX_AREA)")  # fmt: skip
    parser.add_argument("--footprint-prior", choices=["guide", "bound", "off"], default=None,
                        help="diffusion: how the reference footprint bounds the new rooms "
                        "(Completer.footprint_prior; default guide)")  # fmt: skip
    parser.add_argument("--through-walls", action="store_true",
                        help="diffusion: connections of new rooms through shared walls "
                        "(Completer.through_walls)")  # fmt: skip
    parser.add_argument("--frame", choices=["reference", "seen"], default=None,
                        help="diffusion: frame of an input with a partly seen room "
                        "(Completer.frame)")  # fmt: skip
    parser.add_argument("--without", default="",
                        help="diffusion: comma-separated clean-up steps to leave out of the "
                        "completion preset (e.g. fill-notches)")  # fmt: skip
    guide = parser.add_mutually_exclusive_group()
    guide.add_argument(
        "--guide", dest="guide", action="store_true", default=None,
        help="diffusion with layout guidance (default: Completer's, on for completion)",
    )  # fmt: skip
    guide.add_argument("--no-guide", dest="guide", action="store_false",
                       help="diffusion without layout guidance")  # fmt: skip
    parser.set_defaults(guide=None)
    parser.add_argument(
        "--checkpoints", type=Path, default=None,
        help="folder with rooms.pt and shape_ae.pt (default: the bundled checkpoints/)",
    )  # fmt: skip
    parser.add_argument(
        "--out", type=Path, default=RUNS, help="where the runs go (default runs/exp_completion)"
    )
    parser.add_argument(
        "--print",
        dest="print_only",
        action="store_true",
        help="only print the tables of the last run (OUT/SETTING/reports.json)",
    )
    args = parser.parse_args()
    if args.print_only:
        saved = json.loads((args.out / args.setting / "reports.json").read_text())
        rows = list(saved["reports"].items())
        print(table(rows))
        print()
        print(consistency(rows))
        return
    torch.set_num_threads(args.threads)
    # ablations of module-level settings, read at every call
    if args.no_partial_shift:  # the union operator and the decoder call it through the module
        rooms_conditioning.shift_to_contain = lambda polygon, seen, avoid=None: np.asarray(
            polygon, float
        )
    if args.guide_iterations is not None:  # read by every completion's use_guidance() call
        COMPLETION_GUIDANCE["iterations"] = args.guide_iterations
    if args.no_seen_fit:  # covering_union calls it through the module
        rooms_conditioning.fit_to_seen = lambda polygon, seen, snap=None, avoid=None: (
            rooms_conditioning.shift_to_contain(polygon, seen, avoid)
        )
    if args.seen_overlap:  # read by shift_to_contain at every call
        rooms_conditioning.SHIFT_AVOIDS_OTHERS = False
    if args.seen_snap is not None:  # read by fit_to_seen at every call
        rooms_conditioning.SEEN_SNAP = args.seen_snap
    if args.guide_gravity is not None:
        COMPLETION_GUIDANCE["gravity"] = args.guide_gravity
    if args.guide_inside is not None:
        COMPLETION_GUIDANCE["inside"] = args.guide_inside
    folder = args.out / args.setting
    folder.mkdir(parents=True, exist_ok=True)
    manhattan: dict[str, bool] = {}
    if args.setting == "synthetic":
        source = args.masked
        full_dir, partial_dir = folder / "full", folder / "partial"
        for d, src in ((full_dir, source / "full"), (partial_dir, source / "partial")):
            shutil.rmtree(d, ignore_errors=True)
            d.mkdir(parents=True)
            for f in sorted(src.glob("*.json"))[: args.n]:
                shutil.copyfile(f, d / f.name)
    else:
        if not SHARED.exists():
            raise SystemExit(f"{SHARED} not found: the real-data experiment needs it")
        full_dir, partial_dir = prepare_real(folder, args.patches, args.seed)
        manhattan = json.loads((folder / "manhattan.json").read_text())
    options = EvaluateOptions(fid=not args.no_fid, seed=args.seed)
    rows: list[tuple[str, dict]] = []
    runs: dict[str, dict] = {}
    for method in args.methods.split(","):
        gen_dir = folder / method
        runs[method] = run_method(
            method,
            partial_dir,
            gen_dir,
            manhattan,
            args.steps,
            args.checkpoints,
            args.guide,
            args.candidates,
            args.conditioning,
            args.rho_steps,
            args.pin_partial_centres,
            args.full_union_polygon,
            args.sample_seed,
            tuple(n for n in args.without.split(",") if n),
            args.closed_min_rooms,
            args.cfg_scale,
            args.notch_area,
            args.selection,
            args.through_walls,
            args.frame,
            args.footprint_prior,
        )
        print(
            f"{method}: {runs[method]['completed']} completed, "
            f"{len(runs[method]['failed'])} failed, "
            f"{runs[method]['seconds_per_scene']} s/scene (median)",
            file=sys.stderr,
        )
        report = evaluate(str(full_dir), str(gen_dir), options, partial_path=str(partial_dir))
        rows.append((method, report))
    rows.append(
        ("GT", evaluate(str(full_dir), str(full_dir), options, partial_path=str(partial_dir)))
    )
    (folder / "reports.json").write_text(
        json.dumps({"runs": runs, "reports": dict(rows)}, indent=1) + "\n"
    )
    print(f"\n### {args.setting}: {len(list(partial_dir.glob('*.json')))} partial inputs\n")
    print(table(rows))
    print()
    print(consistency(rows))


if __name__ == "__main__":
    main()
