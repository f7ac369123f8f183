"""Retrieval completion baseline and the K-sample query statistics."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from sgpredict.baselines.retrieval import RetrievalCompleter, RetrievalIndex, _rotate
from sgpredict.errors import InputError
from sgpredict.io.json import load_scene
from sgpredict.pipeline import sample_paths
from sgpredict.query import query
from sgpredict.schema import check_scene

from .conftest import EXAMPLES, run_cli


@pytest.fixture(scope="module")
def apartment():
    return load_scene(EXAMPLES / "apartment_full.json")


@pytest.fixture(scope="module")
def partial():
    return load_scene(EXAMPLES / "apartment_partial.json")


def moved(scene, k: int, offset):
    out = scene.model_copy(deep=True)
    for room in out.rooms:
        room.polygon = [tuple(p) for p in (_rotate(np.array(room.polygon), k) + offset).tolist()]
    return out


def test_retrieval_recovers_rotated_and_shifted_truth(apartment, partial):
    office = load_scene(EXAMPLES / "office_floor.json")
    index = RetrievalIndex([office, moved(apartment, 1, [3.0, -2.0])])
    (result,) = RetrievalCompleter(index).complete(partial)
    assert check_scene(result) == []
    info = result.metadata["completion"]
    assert info["retrieved_entry"] == 1 and info["rotation_deg"] == 270
    assert info["score"] == pytest.approx(1.0)
    truth = {r.label: Polygon(r.polygon) for r in apartment.rooms}
    got = {r.label: Polygon(r.polygon) for r in result.rooms}
    assert set(got) == set(truth)
    for label, poly in truth.items():
        assert got[label].symmetric_difference(poly).area < 1e-6, label
    # The unknown-label partial room took its label from the match.
    assert next(r for r in result.rooms if r.id == "R4").label == "bathroom"


def test_retrieval_keeps_observed_rooms_and_never_overlaps_them(apartment, partial):
    office = load_scene(EXAMPLES / "office_floor.json")
    index = RetrievalIndex([office, apartment])
    results = RetrievalCompleter(index).complete(partial, num_samples=2)
    assert len(results) == 2
    observed = {r.id: r for r in partial.rooms if r.status == "observed"}
    for result in results:
        assert check_scene(result) == []
        by_id = {r.id: r for r in result.rooms}
        for rid, room in observed.items():
            assert by_id[rid] == room
        observed_union = Polygon()
        for room in observed.values():
            observed_union = observed_union.union(Polygon(room.polygon))
        for room in result.rooms:
            if room.id not in observed:
                assert Polygon(room.polygon).intersection(observed_union).area < 1e-6, room.id
        for room in partial.rooms:
            if room.status == "partial":
                seen = Polygon(room.polygon)
                done = Polygon(by_id[room.id].polygon)
                assert done.intersection(seen).area >= 0.99 * seen.area


def test_retrieval_index_round_trip(tmp_path, apartment):
    index = RetrievalIndex([apartment])
    path = tmp_path / "index.jsonl.gz"
    index.save(path)
    again = RetrievalIndex.load(path)
    assert len(again) == 1
    assert np.allclose(again.entries[0].rooms[0][2], index.entries[0].rooms[0][2])
    (tmp_path / "bad.gz").write_bytes(b"not gzip")
    with pytest.raises(InputError, match="not a gzipped retrieval index"):
        RetrievalIndex.load(tmp_path / "bad.gz")


def test_retrieval_index_names_the_bad_entry(tmp_path):
    import gzip

    good = '{"rooms":[["a","kitchen",[[0,0],[2,0],[2,2],[0,2]]]],"edges":[]}'
    for line, why in (
        ('{"rooms":[["a","kitchen",[[0,0],[2,0]]]],"edges":[]}', "at least 3"),
        ('{"rooms":[["a","hangar",[[0,0],[2,0],[2,2]]]],"edges":[]}', "unknown room label"),
        ('{"rooms":[["a","kitchen",[[0,0],[2,0],[2,1e999]]]],"edges":[]}', "finite"),
        ('{"edges":[]}', "bad retrieval index entry"),
    ):
        path = tmp_path / "index.jsonl.gz"
        path.write_bytes(gzip.compress(f"{good}\n{line}\n".encode()))
        with pytest.raises(InputError, match=rf"index.jsonl.gz:2: .*{why}"):
            RetrievalIndex.load(path)


def test_reference_footprint_is_the_aligned_training_scene_with_the_input(apartment, partial):
    shift = np.array([3.0, -2.0])
    index = RetrievalIndex([moved(apartment, 1, shift)])
    footprint = RetrievalCompleter(index).reference_footprint(partial)
    truth = shapely.union_all([Polygon(r.polygon) for r in apartment.rooms])
    seen = shapely.union_all([Polygon(r.polygon) for r in partial.rooms])
    assert footprint.intersection(seen).area == pytest.approx(seen.area)
    # the retrieved scene, rotated and shifted back onto the input, is the true building
    assert footprint.intersection(truth).area / footprint.union(truth).area > 0.95
    nothing_seen = partial.model_copy(
        update={"rooms": [r.model_copy(update={"status": "predicted"}) for r in partial.rooms]}
    )
    assert RetrievalCompleter(index).reference_footprint(nothing_seen) is None


def test_sample_paths():
    assert sample_paths("out.json", 1) == ["out.json"]
    assert sample_paths("dir/out.json", 3) == [
        "dir/out_000.json",
        "dir/out_001.json",
        "dir/out_002.json",
    ]
    assert sample_paths("out.jsonl", 5) == ["out.jsonl"]
    assert sample_paths("-", 5) == ["-"]


def test_query_probabilities(apartment, partial):
    office = load_scene(EXAMPLES / "office_floor.json")
    samples = RetrievalCompleter(RetrievalIndex([office, apartment])).complete(partial, 2)
    result = query(samples, object_label="sofa", cell=0.5, include_observed=True)
    # The apartment sample adds a kitchen beyond the frontier; so does the office sample.
    assert result.room_probability["kitchen"] == 1.0
    assert result.room_probability["master_bedroom"] == 0.5
    assert result.room_probability["bedroom"] == 1.0  # observed: counted with include_observed
    beyond = query(samples, object_label="sofa", cell=0.5)
    assert beyond.room_probability["kitchen"] == 1.0
    assert beyond.room_probability["bedroom"] == 0.0  # observed, not beyond the frontier
    assert 0.0 < result.occupancy.mean() < 1.0 and result.occupancy.max() == 1.0
    # The observed sofa is in both samples: certainty at its cell (when observed ones count).
    report = result.to_json()
    cell = report["object"]["most_likely_cell"]
    assert cell["probability"] == 1.0
    assert abs(cell["x"] - 2.0) <= 1.2 and abs(cell["y"] - 0.6) <= 0.5
    assert report["object"]["rooms"] == {"R0": 1.0}


def test_query_rejects_unknown_object():
    with pytest.raises(InputError, match="did you mean"):
        query([load_scene(EXAMPLES / "apartment_full.json")], object_label="fridge")


def test_cli_complete_retrieval_and_query(tmp_path, apartment):
    ckpt = tmp_path / "ckpt"
    RetrievalIndex([apartment, load_scene(EXAMPLES / "office_floor.json")]).save(
        ckpt / "retrieval_index.jsonl.gz"
    )
    out = tmp_path / "out.json"
    result = run_cli(
        "complete",
        str(EXAMPLES / "apartment_partial.json"),
        "-o",
        str(out),
        "--method",
        "retrieval",
        "--no-objects",
        "--checkpoints",
        str(ckpt),
        "--samples",
        "2",
        "--render",
        str(tmp_path / "o.png"),
    )
    assert result.returncode == 0, result.stderr
    files = sorted(p.name for p in tmp_path.glob("out_*.json"))
    assert files == ["out_000.json", "out_001.json"]
    assert (tmp_path / "o.png").read_bytes()[:4] == b"\x89PNG"
    q = run_cli(
        "query",
        str(tmp_path / "out_000.json"),
        str(tmp_path / "out_001.json"),
        "--object",
        "double_bed",
        "--json",
        "-o",
        str(tmp_path / "heat.png"),
    )
    assert q.returncode == 0, q.stderr
    report = json.loads(q.stdout)
    assert report["samples"] == 2 and report["object"]["label"] == "double_bed"
    assert (tmp_path / "heat.png").exists()


def test_cli_complete_stdin_to_jsonl_stdout(tmp_path, apartment):
    ckpt = tmp_path / "ckpt"
    RetrievalIndex([apartment]).save(ckpt / "retrieval_index.jsonl.gz")
    data = (EXAMPLES / "apartment_partial.json").read_bytes()
    result = run_cli(
        "complete",
        "-",
        "-o",
        "-",
        "--method",
        "retrieval",
        "--no-objects",
        "--checkpoints",
        str(ckpt),
        stdin=data,
    )
    assert result.returncode == 0, result.stderr
    scene = json.loads(result.stdout)
    assert len(scene["rooms"]) == 8


def test_retrieval_index_is_verified_against_the_manifest(tmp_path, apartment):
    from sgpredict.checkpoints import write_manifest

    path = tmp_path / "retrieval_index.jsonl.gz"
    RetrievalIndex([apartment]).save(path)
    write_manifest(tmp_path, pattern="*.jsonl.gz")
    assert len(RetrievalIndex.load(path)) == 1
    RetrievalIndex([apartment, apartment]).save(path)  # replaced after the manifest was written
    with pytest.raises(InputError, match="SHA-256 mismatch"):
        RetrievalIndex.load(path)


def test_hole_free_piece_never_covers_an_enclosed_room():
    from shapely.geometry import box

    from sgpredict.geometry.polygons import hole_free_piece

    outer, inner = box(0, 0, 10, 10), box(4, 4, 6, 6)
    piece = hole_free_piece(outer.difference(inner))
    assert not piece.interiors
    assert piece.intersection(inner).area < 1e-9
    assert piece.area >= 0.5 * (100 - 4) - 1e-9  # the larger side of the cut
    assert hole_free_piece(box(0, 0, 1, 1).difference(box(0, 0, 1, 1))).is_empty


def test_both_room_completers_provide_the_room_completer_interface():
    from sgpredict.baselines.retrieval import RetrievalCompleter, RetrievalIndex
    from sgpredict.rooms.completer import RoomCompleter
    from sgpredict.rooms.predictor import RoomPredictor

    from .box_codec import BoxCodec, box_points_to_polygon
    from .test_rooms_model import tiny_model

    diffusion = RoomPredictor(tiny_model("disc-label-disc-edge"), BoxCodec(4),
                              to_polygon=box_points_to_polygon, default_steps=4)  # fmt: skip
    retrieval = RetrievalCompleter(RetrievalIndex([load_scene(EXAMPLES / "office_floor.json")]))
    assert isinstance(diffusion, RoomCompleter) and isinstance(retrieval, RoomCompleter)
    assert retrieval.max_rooms is None and diffusion.max_rooms == 22
