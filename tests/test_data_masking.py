"""The partial-observation protocol (``mask_scene`` and ``sgpredict data mask``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon, box

from sgpredict.data.masking import mask_rng, mask_scene, sample_patch
from sgpredict.data.synth import generate_scenes
from sgpredict.io.json import dumps_scene, load_scene
from sgpredict.schema import Room, SceneGraph, check_scene

from .conftest import run_cli_inprocess


@pytest.fixture(scope="module")
def scenes():
    return list(generate_scenes(40, seed=11))


_cli = run_cli_inprocess


def test_mask_invariants(scenes):
    fractions = []
    for k, full in enumerate(scenes):
        part = mask_scene(full, np.random.default_rng(k))
        assert check_scene(part) == []
        patch = box(*part.metadata["mask"]["patch"])
        orig = {r.id: r for r in full.rooms}
        kept = {r.id for r in part.rooms}
        assert kept, "at least one room observed or partial"
        for r in part.rooms:
            o = orig[r.id]
            assert r.label == o.label
            if r.status == "observed":
                assert r.polygon == o.polygon
                assert patch.buffer(1e-6).contains(Polygon(o.polygon))
            else:
                assert r.status == "partial"
                seen = Polygon(r.polygon)
                assert seen.area < Polygon(o.polygon).area
                assert Polygon(o.polygon).buffer(1e-3).contains(seen)
                assert patch.buffer(1e-3).contains(seen)
        for rid, o in orig.items():
            if rid not in kept:
                inter = Polygon(o.polygon).intersection(patch)
                for g in getattr(inter, "geoms", [inter]):  # only slivers may be dropped
                    assert g.area < 0.25 + 1e-6 or g.buffer(-0.1).is_empty
        for c in part.connections:
            assert c.source in kept and c.target in kept
        full_edges = {frozenset((c.source, c.target)) for c in full.connections}
        part_edges = {frozenset((c.source, c.target)) for c in part.connections}
        assert part_edges == {e for e in full_edges if e <= kept}
        x0, y0, x1, y1 = part.metadata["mask"]["patch"]
        expect = [
            o.id
            for o in full.objects
            if o.room in kept and x0 <= o.position[0] <= x1 and y0 <= o.position[1] <= y1
        ]
        assert [o.id for o in part.objects] == expect
        fractions.append(len(kept) / len(full.rooms))
    fractions = np.array(fractions)
    assert np.mean((fractions >= 0.2) & (fractions <= 0.6)) >= 0.9


def test_mask_is_deterministic_and_leaves_the_input_alone(scenes):
    full = scenes[3]
    before = dumps_scene(full)
    a = mask_scene(full, mask_rng(0, "scene_00003"))
    b = mask_scene(full, mask_rng(0, "scene_00003"))
    assert dumps_scene(a) == dumps_scene(b)
    assert dumps_scene(full) == before
    assert sample_patch(full, mask_rng(1, "x")) != sample_patch(full, mask_rng(2, "x"))


def test_partial_room_keeps_the_largest_piece():
    # a U-shaped room whose two arms are cut by a patch covering only the arm tips' row
    u = [(0, 0), (6, 0), (6, 4), (4, 4), (4, 1), (2, 1), (2, 4), (0, 4)]
    scene = SceneGraph(
        rooms=[
            Room(id="R0", label="living_room", polygon=u),
            Room(id="R1", label="kitchen", polygon=[(2, 1), (4, 1), (4, 4), (2, 4)]),
        ]
    )
    part = mask_scene(scene, np.random.default_rng(0), patch=(-1.0, 2.0, 5.0, 5.0))
    r0 = next(r for r in part.rooms if r.id == "R0")
    assert r0.status == "partial"
    # pieces: left arm 2 x 2 = 4 m^2 and right arm 1.0 x 2 = 2 m^2 (x from 4 to 5)
    assert Polygon(r0.polygon).area == pytest.approx(4.0)
    r1 = next(r for r in part.rooms if r.id == "R1")
    assert r1.status == "partial" and Polygon(r1.polygon).area == pytest.approx(4.0)


def test_mask_command_on_jsonl_and_folder(tmp_path: Path):
    src = tmp_path / "s.jsonl"
    assert _cli("data", "synth", "-n", "6", "--jsonl", str(src), "--seed", "2").returncode == 0
    r = _cli("data", "mask", str(src), "-o", str(tmp_path / "m"), "--seed", "0", "--json")
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in (tmp_path / "m" / "partial").glob("*.json"))
    assert names == [f"scene_{i:05d}.json" for i in range(6)]
    assert names == sorted(p.name for p in (tmp_path / "m" / "full").glob("*.json"))
    for n in names:
        part = load_scene(tmp_path / "m" / "partial" / n)
        full = load_scene(tmp_path / "m" / "full" / n)
        assert {r.id for r in part.rooms} <= {r.id for r in full.rooms}
        assert all(r.status in ("observed", "partial") for r in part.rooms)
    # same seed, same output
    r2 = _cli("data", "mask", str(src), "-o", str(tmp_path / "m2"), "--seed", "0")
    assert r2.returncode == 0
    for n in names:
        assert (tmp_path / "m" / "partial" / n).read_text() == (
            tmp_path / "m2" / "partial" / n
        ).read_text()


def test_mask_bad_input(tmp_path: Path):
    r = _cli("data", "mask", str(tmp_path / "missing.jsonl"), "-o", str(tmp_path / "o"))
    assert r.returncode == 2 and "no such file" in r.stderr and "Traceback" not in r.stderr
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"rooms": 3}\n')
    r = _cli("data", "mask", str(bad), "-o", str(tmp_path / "o"))
    assert r.returncode == 2 and "bad.jsonl:1" in r.stderr and "Traceback" not in r.stderr


def test_mask_empty_folder_and_output_that_is_a_file(tmp_path: Path):
    (tmp_path / "empty").mkdir()
    r = _cli("data", "mask", str(tmp_path / "empty"), "-o", str(tmp_path / "o"))
    assert r.returncode == 2 and "no scenes to mask" in r.stderr
    src = tmp_path / "s.jsonl"
    assert _cli("data", "synth", "-n", "2", "--jsonl", str(src)).returncode == 0
    (tmp_path / "afile").write_text("keep me")
    r = _cli("data", "mask", str(src), "-o", str(tmp_path / "afile"))
    assert r.returncode == 2 and "not a folder" in r.stderr
    assert (tmp_path / "afile").read_text() == "keep me"
