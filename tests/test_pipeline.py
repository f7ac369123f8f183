"""End-to-end completion with the bundled checkpoints (the command users run)."""

from __future__ import annotations

import json

import pytest
from shapely.geometry import Polygon

from sgpredict.checkpoints import bundled_checkpoint_dir
from sgpredict.errors import InputError
from sgpredict.io.json import load_scene
from sgpredict.pipeline import Completer
from sgpredict.rooms.candidates import COMPLETION_CANDIDATES
from sgpredict.rooms.cleanup import PRESETS, without
from sgpredict.schema import Room, SceneGraph, check_scene

from .conftest import EXAMPLES, run_cli

pytestmark = pytest.mark.skipif(
    not (bundled_checkpoint_dir() / "rooms.pt").exists(), reason="bundled checkpoints absent"
)


@pytest.fixture(scope="module")
def completer():
    return Completer(steps=5)


@pytest.fixture(scope="module")
def partial():
    return load_scene(EXAMPLES / "apartment_partial.json")


@pytest.fixture(scope="module")
def samples(completer, partial):
    return completer.complete(partial, num_samples=8, seed=3)


def test_k_samples_are_valid_and_distinct(samples):
    assert len(samples) == 8
    for s in samples:
        assert check_scene(s) == []
    layouts = {json.dumps([r.model_dump(mode="json") for r in s.rooms]) for s in samples}
    assert len(layouts) == 8


def test_observed_part_is_respected(samples, partial):
    observed_rooms = {r.id: r for r in partial.rooms if r.status == "observed"}
    observed_objects = {o.id: o for o in partial.objects}
    for s in samples:
        rooms = {r.id: r for r in s.rooms}
        for rid, room in observed_rooms.items():
            assert rooms[rid] == room
        objects = {o.id: o for o in s.objects}
        for oid, obj in observed_objects.items():
            assert objects[oid] == obj
        for room in partial.rooms:
            if room.status == "partial":
                done = rooms[room.id]
                seen = Polygon(room.polygon)
                assert done.status == "predicted" and done.observed_polygon == room.polygon
                assert done.label is not None
                assert Polygon(done.polygon).intersection(seen).area >= 0.99 * seen.area
        for o in s.objects:
            assert o.room in rooms


def test_completed_rooms_do_not_overlap(samples):
    for s in samples:
        polys = [Polygon(r.polygon) for r in s.rooms]
        for i in range(len(polys)):
            for j in range(i + 1, len(polys)):
                assert polys[i].intersection(polys[j]).area < 1e-6


def test_generated_rooms_do_not_overlap_and_objects_stay_inside(completer):
    import shapely

    from sgpredict.render.room_objects import footprint

    for s in completer.generate(3, seed=5):
        polys = {r.id: Polygon(r.polygon) for r in s.rooms}
        ids = list(polys)
        for i in range(len(ids)):
            for j in range(i + 1, len(ids)):
                assert polys[ids[i]].intersection(polys[ids[j]]).area < 1e-6
        for o in s.objects:
            foot = shapely.Polygon(footprint(o))
            assert foot.difference(polys[o.room]).area <= 0.021 * foot.area


def test_complete_many_batches_scenes_and_keeps_the_observation(completer, partial):
    results = completer.complete_many([partial, partial, partial], seed=2)
    assert len(results) == 3
    observed = {r.id: r for r in partial.rooms if r.status == "observed"}
    for s in results:
        assert check_scene(s) == []
        rooms = s.room_by_id()
        assert all(rooms[k] == v for k, v in observed.items())
        assert {o.id for o in partial.objects} <= {o.id for o in s.objects}
    layouts = {json.dumps([r.model_dump(mode="json") for r in s.rooms]) for s in results}
    assert len(layouts) == 3  # one random stream across the batch: different samples


def test_raw_switches_off_our_clean_up():
    raw = Completer(steps=5, raw=True)
    assert raw.rooms.completion_steps == PRESETS["raw"] and raw.objects.fit_to_room is False
    assert raw.rooms.candidates == 1
    plain = Completer(steps=5)
    assert plain.rooms.completion_steps == PRESETS["completion"]
    assert plain.rooms.generation_steps == PRESETS["generation"]
    assert plain.objects.fit_to_room is True


def test_same_seed_same_result(completer, partial):
    a = completer.complete(partial, num_samples=1, seed=11)[0]
    b = completer.complete(partial, num_samples=1, seed=11)[0]
    assert (a.rooms, a.connections, a.objects) == (b.rooms, b.connections, b.objects)


def test_too_many_rooms_is_a_clear_error(completer):
    rooms = [
        Room(id=f"R{i}", label="bedroom", polygon=[(i, 0), (i + 1, 0), (i + 1, 1), (i, 1)])
        for i in range(completer.max_rooms + 1)
    ]
    with pytest.raises(InputError, match="at most"):
        completer.complete(SceneGraph(rooms=rooms))


def test_cli_pipeline_import_hydra_complete_render(tmp_path):
    dsg = EXAMPLES.parent / "tests" / "fixtures" / "hydra_apartment_dsg.json"
    if not dsg.exists():
        pytest.skip("Hydra fixture absent")
    imported = run_cli("import", "hydra", str(dsg), "-o", "-", "--labelspace", "uhumans2_apartment")
    assert imported.returncode == 0, imported.stderr
    completed = run_cli(
        "complete", "-", "-o", "-", "--steps", "5", "--no-objects", stdin=imported.stdout
    )
    assert completed.returncode == 0, completed.stderr
    scene = json.loads(completed.stdout)
    assert len(scene["rooms"]) >= 1 and scene["rooms"][0]["status"] == "predicted"
    rendered = run_cli("render", "-", "-o", str(tmp_path / "g.png"), stdin=completed.stdout)
    assert rendered.returncode == 0, rendered.stderr
    assert (tmp_path / "g.png").read_bytes()[:4] == b"\x89PNG"


def _overlap_share(scenes) -> float:
    """Area counted twice over the area covered, over all scenes (0 = no overlaps)."""
    import shapely

    double, covered = 0.0, 0.0
    for s in scenes:
        polys = [Polygon(r.polygon).buffer(0) for r in s.rooms]
        covered += shapely.union_all(polys).area
        double += sum(p.area for p in polys) - shapely.union_all(polys).area
    return double / covered


def test_guidance_makes_raw_layouts_overlap_far_less():
    plain = Completer(steps=20, raw=True, with_objects=False).generate(16, seed=1)
    guided = Completer(steps=20, raw=True, with_objects=False, guidance=True).generate(16, seed=1)
    assert [len(s.rooms) for s in guided] != [] and len(guided) == 16
    # the network alone double-counts 30-50 % of its area; guided, a few per cent at most
    assert _overlap_share(guided) < 0.5 * _overlap_share(plain)
    assert _overlap_share(guided) < 0.08


def test_guided_completion_keeps_the_observation(partial):
    guided = Completer(steps=5, guidance=True, with_objects=False)
    observed = {r.id: r for r in partial.rooms if r.status == "observed"}
    results = guided.complete(partial, num_samples=3, seed=4)
    assert guided.rooms.guidance is not None
    for s in results:
        assert check_scene(s) == []
        rooms = s.room_by_id()
        assert all(rooms[k] == v for k, v in observed.items())
    plain = Completer(steps=5, guidance=False, with_objects=False)
    unguided = plain.complete(partial, num_samples=3, seed=4)
    assert plain.rooms.guidance is None
    assert [s.rooms for s in unguided] != [s.rooms for s in results]


def test_guidance_default_is_on_for_completion_and_off_for_generation(partial):
    completer = Completer(steps=5, with_objects=False)
    completer.generate(1, seed=0)
    assert completer.rooms.guidance is None
    completer.complete(partial, num_samples=1, seed=0)
    assert completer.rooms.guidance is not None
    completer.complete_many([partial], seed=0)
    assert completer.rooms.guidance is not None


def test_unknown_guidance_setting_is_a_clear_error(completer):
    with pytest.raises(InputError, match="unknown guidance"):
        completer.rooms.use_guidance(strength=2.0)
    with pytest.raises(InputError, match="guidance"):
        completer.rooms.use_guidance(overlap=3.0)
    completer.rooms.use_guidance(False)
    assert completer.rooms.guidance is None


def test_cli_guide_switches(tmp_path):
    from .conftest import run_cli_inprocess

    out = tmp_path / "g.jsonl"
    for flag in ("--guide", "--no-guide"):
        res = run_cli_inprocess("generate", "-n", "2", "--steps", "5", "--no-objects", flag,
                                "-o", str(out))  # fmt: skip
        assert res.returncode == 0, res.stderr
        assert len(out.read_text().splitlines()) == 2
    res = run_cli_inprocess("complete", str(EXAMPLES / "apartment_partial.json"), "-o",
                            str(tmp_path / "c.json"), "--steps", "5", "--no-objects",
                            "--no-guide")  # fmt: skip
    assert res.returncode == 0, res.stderr


def test_best_of_k_generation_keeps_the_most_compact_candidate():
    from sgpredict.geometry.footprint import footprint_compactness

    completer = Completer(steps=5, with_objects=False)
    scenes = completer.generate(3, seed=2, candidates=3)
    assert len(scenes) == 3
    for s in scenes:
        assert check_scene(s) == []
        info = s.metadata["room_predictor"]["candidates"]
        assert info["count"] == 3 and len(info["compactness"]) == 3
        rank = [(info["score"][j], info["compactness"][j], -j) for j in range(3)]
        assert info["chosen"] == max(range(3), key=rank.__getitem__)
        polys = [r.polygon for r in s.rooms]
        chosen = info["compactness"][info["chosen"]]
        assert footprint_compactness(polys) == pytest.approx(chosen, abs=1e-4)
        # count-rank scores lie in [0, 1]; same-count selection gives -1 to other counts
        assert info["rule"] in ("count_rank", "same_count")
        assert all(c == -1.0 or 0.0 <= c <= 1.0 for c in info["score"])
    single = completer.generate(2, seed=2, candidates=1)
    assert all("candidates" not in s.metadata["room_predictor"] for s in single)
    with pytest.raises(InputError, match="candidates"):
        completer.generate(1, seed=0, candidates=0)


def test_best_of_k_completion_keeps_the_observation_and_the_median_room_count(partial):
    completer = Completer(steps=5, with_objects=False, candidates=3, selection="count")
    for scenes in (completer.complete(partial, num_samples=2, seed=1),
                   completer.complete_many([partial, partial], seed=1)):  # fmt: skip
        assert len(scenes) == 2
        for s in scenes:
            assert check_scene(s) == []
            info = s.metadata["room_predictor"]["candidates"]
            assert info["count"] == 3 and info["rule"] == "median_room_count"
            counts = info["rooms"]
            assert len(counts) == 3 and all(c >= len(partial.rooms) for c in counts)
            assert counts[info["chosen"]] == sorted(counts)[1]
            # the kept sample is the one decoded (decoding may only drop slots, never add)
            assert len(s.rooms) <= counts[info["chosen"]]
            by_id = {r.id: r for r in s.rooms}
            for room in partial.rooms:  # the input is kept whichever candidate wins
                if room.status == "observed":
                    assert by_id[room.id].polygon == room.polygon
    one = Completer(steps=5, with_objects=False, candidates=1).complete(partial, seed=1)[0]
    assert "candidates" not in one.metadata["room_predictor"]
    count = Completer(steps=5, with_objects=False, selection="count").complete(partial, seed=1)
    assert count[0].metadata["room_predictor"]["candidates"]["count"] == COMPLETION_CANDIDATES
    with pytest.raises(InputError, match="candidates"):
        Completer(candidates=0)


def test_default_completion_selects_by_agreement_with_the_retrieved_footprint(partial, tmp_path):
    """With the bundled retrieval index the candidate kept is the one whose footprint agrees
    best with the aligned training layout (read only where something uses it); a folder
    without an index falls back to the count rule, or says so when the footprint rule is asked
    for."""
    bare_chain = dict(steps=5, with_objects=False, candidates=1, frame="seen")
    single = Completer(**bare_chain, guidance=False, raw=True)
    single.complete(partial, seed=1)
    single.generate(1, seed=0)
    assert not single.rooms.reference.loaded  # nothing to choose or bound: never read
    bounded = Completer(**bare_chain)
    bounded.complete(partial, seed=1)
    assert bounded.rooms.reference.loaded  # the guidance's region and the clean-up read it
    framed = Completer(steps=5, with_objects=False, candidates=1, frame="reference")
    framed.generate(1, seed=0)
    assert not framed.rooms.reference.loaded  # generation has no frame to centre
    done = framed.complete(partial, seed=1)[0]
    assert framed.rooms.reference.loaded  # the reference frame reads it
    assert done.metadata["room_predictor"]["frame"] == "reference"
    completer = Completer(steps=5, with_objects=False)
    done = completer.complete(partial, seed=1)[0]
    assert completer.rooms.reference.loaded
    info = done.metadata["room_predictor"]["candidates"]
    assert info["rule"] == "footprint_agreement" and info["count"] == COMPLETION_CANDIDATES
    assert len(info["agreement"]) == COMPLETION_CANDIDATES
    assert all(0.0 <= a <= 1.0 for a in info["agreement"])
    assert check_scene(done) == []
    bare = tmp_path / "ck"
    bare.mkdir()
    for name in ("rooms.pt", "shape_ae.pt", "rooms_candidates.json"):
        (bare / name).symlink_to(bundled_checkpoint_dir() / name)
    fallback = Completer(steps=5, with_objects=False, checkpoints=bare).complete(partial, seed=1)
    assert fallback[0].metadata["room_predictor"]["candidates"]["rule"] == "median_room_count"
    with pytest.raises(InputError, match="no retrieval_index.jsonl.gz .* --selection count"):
        _ = Completer(steps=5, with_objects=False, checkpoints=bare, selection="footprint").rooms
    with pytest.raises(InputError, match="unknown selection 'best'"):
        Completer(selection="best")


def test_cli_generate_candidates(tmp_path):
    from .conftest import run_cli_inprocess

    out = tmp_path / "g.jsonl"
    r = run_cli_inprocess(
        "generate", "-n", "2", "--steps", "4", "--no-objects", "--candidates", "2", "-o", str(out)
    )
    assert r.returncode == 0, r.stderr
    lines = out.read_text().splitlines()
    assert len(lines) == 2 and all('"candidates"' in line for line in lines)
    bad = run_cli_inprocess("generate", "-n", "1", "--candidates", "0", "-o", str(tmp_path / "x"))
    assert bad.returncode != 0 and "--candidates" in bad.stderr
    assert "Traceback" not in bad.stderr and not (tmp_path / "x").exists()


@pytest.mark.parametrize("threads, expected", [(1, 1), (2, 2), (None, 3)])
def test_threads_set_when_a_predictor_loads(threads, expected):
    import torch

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(3)
        comp = Completer(threads=threads)
        assert torch.get_num_threads() == 3  # nothing changes before a predictor loads
        comp.objects  # noqa: B018
        assert torch.get_num_threads() == expected
    finally:
        torch.set_num_threads(before)


def test_cli_complete_candidates(tmp_path):
    from .conftest import run_cli_inprocess

    out = tmp_path / "c.json"
    partial = str(EXAMPLES / "apartment_partial.json")
    for flags, written in ((["--candidates", "2"], '"candidates"'),
                           (["--selection", "count"], '"median_room_count"'),
                           (["--frame", "seen"], '"frame": "seen"'),
                           (["--frame", "reference"], '"frame": "reference"')):  # fmt: skip
        r = run_cli_inprocess("complete", partial, "-o", str(out), "--steps", "4",
                              "--no-objects", *flags)  # fmt: skip
        assert r.returncode == 0, r.stderr
        assert written in out.read_text()
    for flags, said in ((["--candidates", "0"], "--candidates"),
                        (["--selection", "best"], "unknown selection 'best'"),
                        (["--frame", "middle"], "unknown frame 'middle'")):  # fmt: skip
        bad = run_cli_inprocess("complete", partial, "-o", str(tmp_path / "x.json"), *flags)
        assert bad.returncode != 0 and said in bad.stderr
        assert "Traceback" not in bad.stderr and not (tmp_path / "x.json").exists()


def test_the_bounding_footprint_prior_keeps_new_rooms_inside_the_retrieved_footprint(partial):
    """``footprint_prior="bound"`` (the guidance's region, the clean-up's Confine and the steps
    after it) keeps every new room inside the reference footprint, grown by Confine's margin;
    without it, or without the guidance and Confine, rooms stray outside it."""
    from sgpredict.baselines.retrieval import RetrievalReference
    from sgpredict.pipeline import REFERENCE_RETRIEVAL_CANDIDATES, RETRIEVAL_INDEX
    from sgpredict.rooms.cleanup import CONFINE_MARGIN, Confine

    index = bundled_checkpoint_dir() / RETRIEVAL_INDEX
    reference = RetrievalReference(index, REFERENCE_RETRIEVAL_CANDIDATES)
    allowed = reference.reference_footprint(partial).buffer(CONFINE_MARGIN, join_style="mitre")

    def outside(scenes) -> list[float]:
        ids = {r.id for r in partial.rooms}
        new = [Polygon(r.polygon) for s in scenes for r in s.rooms if r.id not in ids]
        assert new
        return [1.0 - p.intersection(allowed).area / p.area for p in new]

    bounded = Completer(steps=5, with_objects=False, footprint_prior="bound")
    done = bounded.complete(partial, num_samples=8, seed=3)
    assert max(outside(done)) < 0.05
    assert {d.metadata["room_predictor"]["footprint_prior"] for d in done} == {"bound"}
    unbounded = Completer(steps=5, with_objects=False, footprint_prior="off")
    assert max(outside(unbounded.complete(partial, num_samples=8, seed=3))) > 0.2
    loose = Completer(steps=5, with_objects=False, footprint_prior="bound", guidance=False)
    loose.rooms.set_cleanup(without("completion", Confine))
    assert max(outside(loose.complete(partial, num_samples=8, seed=3))) > 0.2
    with pytest.raises(InputError, match="unknown footprint prior 'tight'"):
        Completer(footprint_prior="tight")
