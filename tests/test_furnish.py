"""``Completer.furnish`` and ``sgpredict furnish``: rooms kept exactly, observed objects kept
byte for byte, nothing placed on top of them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import shapely
import torch

from sgpredict.io.json import dumps_scene
from sgpredict.objects.encoding import ObjectBounds
from sgpredict.objects.model import ObjectLayoutDiffusion
from sgpredict.objects.predictor import OBSERVED_OVERLAP, ObjectPredictor
from sgpredict.objects.toy import toy_scenes
from sgpredict.pipeline import Completer, furnish_report
from sgpredict.render.room_objects import footprint
from sgpredict.schema import SceneGraph
from tests.conftest import REPO, run_cli
from tests.test_objects_predictor import TINY

EXAMPLE = REPO / "examples" / "apartment_full.json"


@pytest.fixture(scope="module")
def tiny_completer() -> Completer:
    torch.manual_seed(0)
    model = ObjectLayoutDiffusion(TINY)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.05 * torch.randn_like(p))
    predictor = ObjectPredictor(model, ObjectBounds.fit(toy_scenes(4)))
    return Completer(_objects=predictor)


def _check_furnished(source: SceneGraph, out: SceneGraph) -> None:
    src, res = json.loads(dumps_scene(source)), json.loads(dumps_scene(out))
    assert res["rooms"] == src["rooms"]  # kept exactly, none added
    assert res["connections"] == src["connections"]
    assert res["building"] == src["building"]
    observed = {o["id"]: o for o in src["objects"]}
    kept = [o for o in res["objects"] if o["id"] in observed]
    assert [json.dumps(o) for o in kept] == [json.dumps(observed[o["id"]]) for o in kept]
    assert len(kept) == len(observed)
    new = [o for o in out.objects if o.id not in observed]
    assert all(o.status == "predicted" for o in new)
    by_room: dict[str, list] = {}
    for o in source.objects:
        by_room.setdefault(o.room, []).append(shapely.Polygon(footprint(o)))
    for o in new:
        f = shapely.Polygon(footprint(o))
        for g in by_room.get(o.room, []):
            share = f.intersection(g).area / min(f.area, g.area)
            assert share <= OBSERVED_OVERLAP + 1e-9, (o.id, share)


def test_furnish_keeps_rooms_and_observed_objects(tiny_completer):
    scenes = toy_scenes(6, seed=3)
    furnished_some = 0
    for k, scene in enumerate(scenes):
        partial = scene.model_copy(update={"objects": scene.objects[::2]}, deep=True)
        out = tiny_completer.furnish(partial, seed=k)
        _check_furnished(partial, out)
        furnished_some += len(out.objects) > len(partial.objects)
        assert out.metadata["furnish"]["seed"] == k
    assert furnished_some > 0  # something was predicted


def test_furnish_is_seeded_and_report_counts(tiny_completer):
    scene = toy_scenes(1, seed=5)[0].model_copy(update={"objects": []}, deep=True)
    a, b = tiny_completer.furnish(scene, seed=1), tiny_completer.furnish(scene, seed=1)
    assert dumps_scene(a) == dumps_scene(b)
    report = furnish_report(scene, a)
    assert report["rooms"] == len(scene.rooms) and report["observed_objects"] == 0
    assert report["predicted_objects"] == len(a.objects)
    assert sum(r["predicted"] for r in report["per_room"].values()) == len(a.objects)


def test_furnish_without_rooms_is_an_input_error(tiny_completer):
    from sgpredict.errors import InputError

    with pytest.raises(InputError, match="no rooms"):
        tiny_completer.furnish(SceneGraph(), seed=0)


def test_object_steps_set_the_object_layer_alone_and_are_checked(tiny_completer, monkeypatch):
    from sgpredict.errors import InputError

    scene = toy_scenes(1, seed=5)[0].model_copy(update={"objects": []}, deep=True)
    seen: list[int | None] = []
    sample = tiny_completer.objects.model.sample
    monkeypatch.setattr(
        tiny_completer.objects.model,
        "sample",
        lambda *a, steps=None, **k: seen.append(steps) or sample(*a, steps=steps, **k),
    )
    both = Completer(_objects=tiny_completer.objects, steps=4)
    alone = Completer(_objects=tiny_completer.objects, steps=4, object_steps=2)
    both.furnish(scene, seed=0)
    alone.furnish(scene, seed=0)
    assert seen == [4, 2]
    with pytest.raises(InputError, match="--object-steps must be at least 1"):
        Completer(object_steps=0)
    with pytest.raises(InputError, match=r"steps must be in 1\.\.100, got 0"):
        tiny_completer.objects.furnish(scene, seed=0, steps=0)  # 0 is not "the default"


def test_cli_furnish_bundled_model_stdin_stdout_and_json(tmp_path: Path):
    source = SceneGraph.model_validate_json(EXAMPLE.read_text())
    res = run_cli("furnish", "-", "-o", "-", "--seed", "2", stdin=EXAMPLE.read_bytes())
    assert res.returncode == 0, res.stderr.decode()
    out = SceneGraph.model_validate_json(res.stdout)
    _check_furnished(source, out)
    assert len(out.objects) > len(source.objects)
    target = tmp_path / "f.json"
    res = run_cli("furnish", str(EXAMPLE), "-o", str(target), "--seed", "2", "--json")
    assert res.returncode == 0, res.stderr.decode()
    report = json.loads(res.stdout)
    again = SceneGraph.model_validate_json(target.read_text())
    assert dumps_scene(again) == dumps_scene(out)  # same seed, same result
    assert report["rooms"] == len(source.rooms)
    assert report["predicted_objects"] == len(out.objects) - len(source.objects)
    bad = run_cli("furnish", str(tmp_path / "missing.json"), "-o", str(target))
    assert bad.returncode == 2 and "Traceback" not in bad.stderr.decode()
    assert SceneGraph.model_validate_json(target.read_text()) == again  # untouched
