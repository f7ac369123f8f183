"""Dataset statistics used to calibrate the generator (``sgpredict data stats``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sgpredict.data.stats import comparison_table, dataset_stats
from sgpredict.data.synth import generate_scenes
from sgpredict.schema import Connection, Room, SceneGraph, SceneObject

from .conftest import run_cli_inprocess

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"


_cli = run_cli_inprocess


def test_stats_of_a_hand_made_scene():
    sq = [(0, 0), (4, 0), (4, 3), (0, 3)]
    ell = [(4, 0), (8, 0), (8, 3), (6, 3), (6, 2), (4, 2)]
    scene = SceneGraph(
        rooms=[
            Room(id="R0", label="living_room", polygon=sq),
            Room(id="R1", label="kitchen", polygon=ell),
            Room(id="R2", label="bathroom", polygon=[(6, 2), (8, 2), (8, 3), (6, 3)]),
        ],
        connections=[Connection(source="R0", target="R1"), Connection(source="R1", target="R2")],
        objects=[
            SceneObject(id="O0", room="R0", label="sofa", position=(1, 1, 0.4), size=(2, 1, 0.8))
        ],
    )
    st = dataset_stats([scene])
    assert st["rooms_per_scene"]["mean"] == 3
    assert st["area_mean"]["living_room"] == pytest.approx(12.0)
    assert st["area_mean"]["kitchen"] == pytest.approx(10.0)
    assert st["degree_hist"]["1"] == pytest.approx(2 / 3)
    assert st["degree_hist"]["2"] == pytest.approx(1 / 3)
    assert st["objects_per_room"] == pytest.approx(1 / 3)
    assert st["shape_vertices"]["6"] == pytest.approx(1 / 3)


def test_stats_of_synthetic_scenes_are_consistent():
    scenes = list(generate_scenes(20, seed=2))
    st = dataset_stats(scenes)
    assert st["scenes"] == 20 and st["rooms"] == sum(len(s.rooms) for s in scenes)
    assert sum(st["label_frequency"].values()) == pytest.approx(1.0)
    assert sum(st["degree_hist"].values()) == pytest.approx(1.0)
    assert st["degree_hist"]["0"] == 0.0  # every room reachable
    table = comparison_table(st, st)
    assert table.count("\n") > 40 and "| rooms per scene: mean |" in table


def test_stats_command(tmp_path: Path):
    src = tmp_path / "s.jsonl"
    assert _cli("data", "synth", "-n", "5", "--jsonl", str(src)).returncode == 0
    r = _cli("data", "stats", str(src))
    assert r.returncode == 0, r.stderr
    assert "| scenes | 5 |" in r.stdout
    r = _cli("data", "stats", str(tmp_path / "nope"))
    assert r.returncode == 2 and "no such file" in r.stderr and "Traceback" not in r.stderr


def test_stats_against_real_3dfront(tmp_path: Path):
    houses = SHARED / "3dfront"
    if not houses.is_dir():
        pytest.skip("shared 3D-FRONT data not available")
    src = tmp_path / "s.jsonl"
    assert _cli("data", "synth", "-n", "5", "--jsonl", str(src)).returncode == 0
    r = _cli("data", "stats", str(src), "--front3d", str(houses))
    assert r.returncode == 0, r.stderr
    assert "3D-FRONT (7 houses)" in r.stdout
