"""Generate the object-layer evaluation sets of docs/results.md ("Object layer").

For each reference set it writes three JSONL files under --out, which
``sgpredict evaluate REF GEN --layer objects`` then compares:

* ``<set>_ref.jsonl``: the rooms with their real objects (the reference);
* ``<set>_model.jsonl``: the same rooms emptied, then furnished by the object model
  (floor plan + room category only, no observed object);
* ``<set>_baseline.jsonl``: the same rooms emptied, then furnished by the frequency baseline
  fitted on the synthetic training split.

Sets: ``synth`` (the first --max-scenes scenes of the synthetic test split), ``synth_oracle``
(as many validation scenes, real objects: a second real sample, the noise floor of the
metrics), ``front3d`` (the labelled rooms of the real 3D-FRONT houses in --front3d that hold
at least one real object, so that "real objects" exist to compare with) and ``front3d_all``
(every labelled room of those houses).

With ``--split val`` the synthetic sets come from the validation split instead (``synth``:
the first --max-scenes validation scenes; ``synth_oracle``: as many training scenes), for
choosing settings without looking at the test split.

``--count-prior {checkpoint,train,off}`` / ``--guidance JSON`` override the checkpoint's
sampling settings (the count prior of :mod:`sgpredict.objects.counts`, the placement guidance of
:mod:`sgpredict.objects.guidance`; ``--guidance off`` switches guidance off). ``--wall-snap
{checkpoint,off,GAP[:SLIDE]}`` overrides the clean-up's wall snapping (snap within GAP metres
of a wall, sliding up to SLIDE metres along it where the spot is taken; the categories that
stand against a wall fitted on the training split by
:func:`sgpredict.objects.placement.wall_snap_settings`). ``--centre-snap {checkpoint,off,DISTANCE}``
likewise overrides centre snapping (the lamp nearest a room's centroid hung at it when within
DISTANCE metres; categories by :func:`sgpredict.objects.placement.centre_snap_settings`).

Run: .venv/bin/python benchmarks/objects_eval.py --checkpoint checkpoints/objects.pt
     --data data/synth --front3d ../shared/data/3dfront --out runs/objects_eval
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from sgpredict.io.json import dumps_scene, load_scenes
from sgpredict.objects.baseline import FrequencyBaseline
from sgpredict.objects.counts import CountPrior
from sgpredict.objects.placement import centre_snap_settings, wall_snap_settings
from sgpredict.objects.predictor import ObjectPredictor
from sgpredict.schema import SceneGraph


def _write(path: Path, scenes: list[SceneGraph]) -> None:
    path.write_text("".join(dumps_scene(s, indent=None) for s in scenes))


def _emptied(scene: SceneGraph) -> SceneGraph:
    return scene.model_copy(update={"objects": []}, deep=True)


def _furnished_rooms_only(scene: SceneGraph) -> SceneGraph:
    """The scene restricted to its labelled rooms that hold at least one object."""
    keep = {o.room for o in scene.objects}
    rooms = [r for r in scene.rooms if r.id in keep and r.label is not None]
    ids = {r.id for r in rooms}
    return scene.model_copy(
        update={
            "rooms": rooms,
            "connections": [c for c in scene.connections if c.source in ids and c.target in ids],
            "objects": [o for o in scene.objects if o.room in ids],
        },
        deep=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default=None, help="default: checkpoints/objects.pt")
    parser.add_argument("--data", default="data/synth")
    parser.add_argument("--front3d", default=None, help="folder of 3D-FRONT house JSON files")
    parser.add_argument("--out", default="runs/objects_eval")
    parser.add_argument("--max-scenes", type=int, default=200)
    parser.add_argument("--steps", type=int, default=None, help="reverse steps (default: ckpt)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--raw", action="store_true", help="no placement clean-up (ObjectPredictor.fit_to_room)"
    )
    parser.add_argument(
        "--completion-scenes", type=int, default=50, help="test scenes for the completion check"
    )
    parser.add_argument("--split", choices=("test", "val"), default="test")
    parser.add_argument(
        "--count-prior",
        choices=("checkpoint", "train", "off"),
        default="checkpoint",
        help="the checkpoint's count prior, one fitted on the training split, or the network's "
        "own count",
    )
    parser.add_argument("--guidance", default=None, help="JSON ObjectGuidance settings, or off")
    parser.add_argument(
        "--wall-snap",
        default="checkpoint",
        help="checkpoint, off, or GAP[:SLIDE]: the largest gap (m) closed and the largest "
        "slide along the wall (m); categories fitted on the training split",
    )
    parser.add_argument(
        "--centre-snap",
        default="checkpoint",
        help="checkpoint, off, or DISTANCE: the largest distance (m) from the room's centroid "
        "that centre snapping closes; categories fitted on the training split",
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    predictor = ObjectPredictor.from_checkpoint(args.checkpoint)
    predictor.fit_to_room = not args.raw
    if args.count_prior == "off":
        predictor.count_prior = None
    if args.guidance is not None:
        predictor.guidance = None if args.guidance == "off" else json.loads(args.guidance)
    data = Path(args.data)
    train = [s for _, s in load_scenes(data / "train.jsonl")]
    baseline = FrequencyBaseline.fit(train)
    if args.count_prior == "train":
        predictor.count_prior = CountPrior.fit(train)
    if args.wall_snap == "off":
        predictor.wall_snap = None
    elif args.wall_snap != "checkpoint":
        parts = args.wall_snap.split(":")
        if len(parts) > 2:
            raise SystemExit(f"--wall-snap: GAP[:SLIDE], got {args.wall_snap!r}")
        gap, slide = (parts + ["0"])[:2]
        predictor.wall_snap = wall_snap_settings(train, max_gap=float(gap), slide=float(slide))
    if args.centre_snap == "off":
        predictor.centre_snap = None
    elif args.centre_snap != "checkpoint":
        predictor.centre_snap = centre_snap_settings(train, max_distance=float(args.centre_snap))
    summary: dict = {
        "checkpoint": args.checkpoint or "checkpoints/objects.pt",
        "checkpoint_sha256": predictor.sha256,
        "steps": args.steps or predictor.model.cfg.sample_steps,
        "seed": args.seed,
        "split": args.split,
        "count_prior": predictor.count_prior is not None,
        "guidance": predictor.guidance,
        "wall_snap": predictor.wall_snap,
        "centre_snap": predictor.centre_snap,
        "raw": args.raw,
        "sets": {},
    }

    def take(path: Path) -> list[SceneGraph]:
        scenes = []
        for _, scene in load_scenes(path):
            scenes.append(scene)
            if len(scenes) >= args.max_scenes:
                break
        return scenes

    ref_split, oracle_split = ("test", "val") if args.split == "test" else ("val", "train")
    sets: dict[str, list[SceneGraph]] = {"synth": take(data / f"{ref_split}.jsonl")}
    _write(out / "synth_oracle.jsonl", take(data / f"{oracle_split}.jsonl"))
    if args.front3d:
        from sgpredict.io.front3d import load_front3d

        houses = [load_front3d(p) for p in sorted(Path(args.front3d).glob("*.json"))]
        sets["front3d_all"] = houses
        sets["front3d"] = [_furnished_rooms_only(h) for h in houses if h.objects]

    for name, ref in sets.items():
        empty = [_emptied(s) for s in ref]
        t = time.perf_counter()
        gen = predictor.furnish_many(empty, seed=args.seed, steps=args.steps)
        t_model = time.perf_counter() - t
        t = time.perf_counter()
        base = [baseline.furnish(s, seed=args.seed + i) for i, s in enumerate(empty)]
        t_base = time.perf_counter() - t
        _write(out / f"{name}_ref.jsonl", ref)
        _write(out / f"{name}_model.jsonl", gen)
        _write(out / f"{name}_baseline.jsonl", base)
        rooms = sum(1 for s in ref for r in s.rooms if r.label is not None)
        summary["sets"][name] = {
            "scenes": len(ref),
            "rooms": rooms,
            "objects_ref": sum(len(s.objects) for s in ref),
            "objects_model": sum(len(s.objects) for s in gen),
            "objects_baseline": sum(len(s.objects) for s in base),
            "model_seconds": round(t_model, 1),
            "baseline_seconds": round(t_base, 2),
        }
        print(f"{name}: {json.dumps(summary['sets'][name])}", flush=True)
    summary["completion"] = completion_check(
        predictor, sets["synth"][: args.completion_scenes], args.seed, args.steps
    )
    print(f"completion: {json.dumps(summary['completion'])}", flush=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")


def completion_check(predictor, scenes: list[SceneGraph], seed: int, steps) -> dict:
    """Observe a random half of each room's objects, furnish, and count the rooms whose
    observed objects come back unchanged (field by field) and in front of the new ones."""
    rng = np.random.default_rng(seed)
    partial = []
    for scene in scenes:
        keep = [o for o in scene.objects if rng.random() < 0.5]
        partial.append(scene.model_copy(update={"objects": keep}, deep=True))
    outs = predictor.furnish_many(partial, seed=seed, steps=steps)
    rooms = unchanged = observed = added = 0
    for inp, out in zip(partial, outs, strict=True):
        for room in inp.rooms:
            if room.label is None:
                continue
            before = [o.model_dump() for o in inp.objects_in(room.id)]
            after = [o.model_dump() for o in out.objects_in(room.id)]
            rooms += 1
            observed += len(before)
            added += len(after) - len(before)
            unchanged += after[: len(before)] == before
    return {
        "rooms": rooms,
        "observed_objects": observed,
        "predicted_objects": added,
        "rooms_with_observed_unchanged": unchanged,
        "share_unchanged": unchanged / rooms if rooms else None,
    }


if __name__ == "__main__":
    main()
