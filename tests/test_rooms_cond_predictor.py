"""Completion with a conditional room model: loading, observation vs zero-shot conditioning,
the CLI flags, and the error for an unconditional model asked for observation conditioning."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from shapely.geometry import Polygon

from sgpredict.checkpoints import bundled_checkpoint_dir
from sgpredict.errors import InputError
from sgpredict.geometry.sampling import sample_boundary
from sgpredict.io.files import sha256_file
from sgpredict.pipeline import Completer
from sgpredict.rooms.candidates import COMPLETION_CANDIDATES
from sgpredict.rooms.checkpoint import save_room_checkpoint
from sgpredict.rooms.cleanup import ClosedInput, Reroute, find
from sgpredict.rooms.conditioning import OBSERVATION_STEPS, Condition, resolve_conditioning
from sgpredict.rooms.encoding import CENTRE_SCALE
from sgpredict.rooms.model import RoomDiffusion
from sgpredict.rooms.predictor import RoomPredictor
from sgpredict.rooms.variants import get_variant

from .box_codec import BoxCodec, box_points_to_polygon
from .conftest import EXAMPLES, run_cli_inprocess
from .test_rooms_observation import TINY_NET, partial_scene


def _model(
    observation: bool, latent_dim: int = 4, max_rooms: int = 6, num_steps: int = 20
) -> RoomDiffusion:
    torch.manual_seed(0)
    model = RoomDiffusion(
        get_variant("disc-label-disc-edge"), latent_dim=latent_dim, max_rooms=max_rooms,
        num_steps=num_steps, net=TINY_NET, x0_loss_weight=0.5, geometry_target="v",
        pairwise_geometry=True, observation=observation,
    )  # fmt: skip
    if observation:  # untrained conditional inputs start at zero: make them matter
        with torch.no_grad():
            for p in model.net.cond_x.parameters():
                p.normal_(0, 0.5)
    return model


def _predictor(tmp_path, observation: bool, **kwargs) -> RoomPredictor:
    path = tmp_path / ("cond.pt" if observation else "uncond.pt")
    save_room_checkpoint(path, _model(observation), default_steps=4)
    pred = RoomPredictor.from_checkpoint(path, shape_ae=BoxCodec(4), **kwargs)
    pred.to_polygon = pred.union_polygon = box_points_to_polygon
    return pred


def _kept(source, completed) -> None:
    out = {r.id: r for r in completed.rooms}
    for room in source.rooms:
        if room.status == "observed":
            assert out[room.id].polygon == room.polygon
            assert out[room.id].status == "observed"


def test_conditional_checkpoint_completes_both_ways_and_keeps_observed_rooms(tmp_path):
    pred = _predictor(tmp_path, observation=True)
    assert pred.model.observation and pred.conditioning == "observation"
    scene = partial_scene()
    seen: list = []
    sample = pred.model.sample

    def spy(*args, **kw):
        seen.append(kw.get("observation"))
        return sample(*args, **kw)

    pred.model.sample = spy  # type: ignore[method-assign]
    outputs = {}
    for how in ("observation", "zero-shot"):
        pred.set_conditioning(how, cfg_scale=2.0)
        done = pred.complete(scene, num_samples=2, seed=3)
        many = pred.complete_many([scene, scene], seed=3)
        for c in [*done, *many]:
            _kept(scene, c)
            meta = c.metadata["room_predictor"]
            assert meta["conditioning"] == how
            assert ("cfg_scale" in meta) == (how == "observation")
        outputs[how] = [r.polygon for r in done[0].rooms]
    # observation runs were told the scene (one row per sample and candidate), zero-shot
    # runs nothing
    k = pred._completion_k(None)  # the default K
    assert k == COMPLETION_CANDIDATES
    assert [o is not None for o in seen] == [True, True, False, False]
    assert seen[0].batch_size == 2 * k and seen[1].batch_size == 2 * k
    assert seen[0].nodes.abs().sum() > 0
    assert outputs["observation"] != outputs["zero-shot"]  # the observation changes the sample


def test_partial_centres_are_pinned_under_zero_shot_only(tmp_path):
    pred = _predictor(tmp_path, observation=True)
    prep = pred._prepare(partial_scene())
    partial = torch.tensor([s == "partial" for s in prep.status])
    for how, pinned, rho in (("zero-shot", True, 10), ("observation", False, 200)):
        pred.set_conditioning(how)
        cond = pred.condition_of(prep, 2)
        assert cond.pin_partial_centres is pinned and pred.rho_steps == rho
        state = pred.model.prior(2, torch.Generator().manual_seed(0), "cpu")
        state.geometry = torch.full_like(state.geometry, 7.0)
        mixed = cond.mix(pred.model, state, -1, pred.model.processes(4), None, final_steps=False)
        centres = mixed.geometry[:, partial, :2]
        want = cond.geometry0[:, partial, :2] if pinned else torch.full_like(centres, 7.0)
        assert torch.equal(centres, want)  # -1: the clean level, no noise
        assert (mixed.geometry[:, partial, 2:] == 7.0).all()  # shape codes: never pinned
    assert Condition.concat([cond, cond]).pin_partial_centres is False
    override = RoomPredictor(pred.model, pred.codec, rho_steps=30)
    assert override.rho_steps == 30


def test_observation_completion_runs_at_most_observation_steps():
    """Completion under observation conditioning defaults to OBSERVATION_STEPS (at most the
    model's default); zero-shot completion and generation keep the model's default."""
    pred = RoomPredictor(_model(True, num_steps=100), BoxCodec(4), default_steps=50,
                         to_polygon=box_points_to_polygon)  # fmt: skip
    assert pred.sampling_steps(completion=True) == OBSERVATION_STEPS < 50
    assert pred.sampling_steps() == 50  # generation
    assert pred.sampling_steps(7, completion=True) == 7  # asked for
    pred.default_steps = 4
    assert pred.sampling_steps(completion=True) == 4
    pred.set_conditioning("zero-shot")
    pred.default_steps = 50
    assert pred.sampling_steps(completion=True) == 50
    pred.set_conditioning("observation")
    pred.default_steps = 12
    (done,) = pred.complete(partial_scene(), seed=1)
    assert done.metadata["room_predictor"]["steps"] == 12


def test_set_manhattan_switches_both_polygonisations():
    """Non-Manhattan data (real scans) keep diagonal walls in the returned rooms and in the
    union steps alike."""
    diamond = np.array([[0.0, -3.0], [3.0, 0.0], [0.0, 3.0], [-3.0, 0.0]])
    points = sample_boundary(diamond, 256, rng=np.random.default_rng(0))
    pred = RoomPredictor(_model(True), BoxCodec(4), manhattan=True)

    def axis_aligned(poly) -> bool:
        edges = np.diff(np.vstack([poly, poly[:1]]), axis=0)
        return bool(np.all(np.min(np.abs(edges), axis=1) < 1e-6))

    assert axis_aligned(pred.to_polygon(points)) and axis_aligned(pred.union_polygon(points))
    pred.set_manhattan(False)
    assert not pred.manhattan
    for convert in (pred.to_polygon, pred.union_polygon):
        poly = convert(points)
        assert not axis_aligned(poly) and Polygon(poly).area == pytest.approx(18.0, rel=0.1)


def test_unconditional_checkpoint_defaults_to_zero_shot_and_refuses_observation(tmp_path):
    pred = _predictor(tmp_path, observation=False)
    assert pred.conditioning == "zero-shot"
    _kept(partial_scene(), pred.complete(partial_scene(), seed=0)[0])
    with pytest.raises(InputError, match="needs a conditional room model"):
        pred.set_conditioning("observation")
    with pytest.raises(InputError, match="unknown conditioning"):
        resolve_conditioning("both", True)
    with pytest.raises(InputError, match="cfg_scale"):
        _predictor(tmp_path, observation=True, cfg_scale=-1.0)


needs_bundled = pytest.mark.skipif(
    not (bundled_checkpoint_dir() / "shape_ae.pt").exists(), reason="bundled checkpoints absent"
)


def _folder(tmp_path, observation: bool):
    """A checkpoint folder: a tiny room model for the bundled shape autoencoder."""
    folder = tmp_path / ("cond" if observation else "uncond")
    folder.mkdir()
    ae = bundled_checkpoint_dir() / "shape_ae.pt"
    (folder / "shape_ae.pt").symlink_to(ae)
    save_room_checkpoint(
        folder / "rooms.pt", _model(observation, latent_dim=32, max_rooms=8),
        default_steps=3, shape_ae_sha256=sha256_file(ae),
    )  # fmt: skip
    return folder


def _complete(folder, out, *flags: str):
    return run_cli_inprocess(
        "complete", str(EXAMPLES / "apartment_partial.json"), "-o", str(out),
        "--no-objects", "--checkpoints", str(folder), *flags,
    )  # fmt: skip


@needs_bundled
def test_cli_flags_reach_the_predictor(tmp_path):
    folder = _folder(tmp_path, observation=True)
    for flags, how, cfg in (((), "observation", 1.0),
                            (("--conditioning", "zero-shot"), "zero-shot", None),
                            (("--cfg-scale", "2.5"), "observation", 2.5)):  # fmt: skip
        out = tmp_path / "out.json"
        res = _complete(folder, out, *flags)
        assert res.returncode == 0, res.stderr
        meta = json.loads(out.read_text())["metadata"]["room_predictor"]
        assert meta["conditioning"] == how and meta.get("cfg_scale") == cfg


@needs_bundled
def test_cli_observation_with_an_unconditional_model_is_a_one_line_error(tmp_path):
    folder = _folder(tmp_path, observation=False)
    out = tmp_path / "out.json"
    res = _complete(folder, out, "--conditioning", "observation")
    assert res.returncode == 2
    assert "needs a conditional room model" in res.stderr
    assert "Traceback" not in res.stderr and not out.exists()
    res = _complete(folder, out, "--conditioning", "both")
    assert res.returncode == 2 and "unknown conditioning" in res.stderr
    res = _complete(folder, out)  # default: zero-shot for an unconditional model
    assert res.returncode == 0, res.stderr
    # an unconditional model completes zero-shot, and its metadata stays as it was
    assert "conditioning" not in json.loads(out.read_text())["metadata"]["room_predictor"]


@needs_bundled
def test_grow_closed_lets_a_fully_observed_input_grow(tmp_path):
    folder = _folder(tmp_path, observation=True)
    scene = json.loads((EXAMPLES / "apartment_partial.json").read_text())
    for room in scene["rooms"]:
        room["status"] = "observed"
        room.pop("observed_polygon", None)
    closed = tmp_path / "closed.json"
    closed.write_text(json.dumps(scene))
    reasons = {}
    for flags in ((), ("--grow-closed",)):
        out = tmp_path / "out.json"
        res = run_cli_inprocess(
            "complete", str(closed), "-o", str(out), "--no-objects", "--checkpoints", str(folder),
            "--seed", "0", *flags,
        )  # fmt: skip
        assert res.returncode == 0, res.stderr
        dropped = json.loads(out.read_text())["metadata"]["room_predictor"]["dropped"]
        reasons[flags] = [d["reason"] for d in dropped]
    assert "closed input" in reasons[()]
    assert "closed input" not in reasons[("--grow-closed",)]
    steps = Completer(
        grow_closed=True, with_objects=False, checkpoints=folder
    ).rooms.completion_steps
    assert find(steps, ClosedInput) is None
    assert find(Completer(checkpoints=folder).rooms.completion_steps, ClosedInput) is not None


@needs_bundled
def test_through_walls_runs_the_connections_of_new_rooms_through_shared_walls(tmp_path):
    from sgpredict.rooms.connectivity import touching_pairs

    folder = _folder(tmp_path, observation=True)  # an untrained model: rooms all over the place
    far = {}
    for flags in ((), ("--through-walls",)):
        far[flags] = []
        for seed in range(3):
            out = tmp_path / "out.json"
            res = _complete(folder, out, "--seed", str(seed), *flags)
            assert res.returncode == 0, res.stderr
            scene = json.loads(out.read_text())
            ids = [r["id"] for r in scene["rooms"]]
            geoms = [Polygon(r["polygon"]).buffer(0) for r in scene["rooms"]]
            touching = touching_pairs(geoms, 0.9)
            for c in scene["connections"]:
                i, j = ids.index(c["source"]), ids.index(c["target"])
                if c["status"] == "predicted" and geoms[i].distance(geoms[j]) > 0.3:
                    # a far connection stays only where its new room has no wall to go through
                    new = [k for k in (i, j) if ids[k].startswith("pred_")]
                    far[flags].append(any(touching[k].any() for k in new))
    assert any(far[()]), "the untrained model should leave some connected rooms apart"
    assert not any(far[("--through-walls",)])
    rooms = Completer(through_walls=True, with_objects=False, checkpoints=folder).rooms
    assert find(rooms.completion_steps, Reroute) is not None
    assert find(Completer(checkpoints=folder).rooms.completion_steps, Reroute) is None


class _Reference:
    """A fixed reference footprint (or none), counting its calls."""

    def __init__(self, footprint) -> None:
        self.footprint = footprint
        self.calls = 0

    def reference_footprint(self, scene):
        self.calls += 1
        return self.footprint


def test_footprint_selection_keeps_the_candidate_that_agrees_with_the_reference(tmp_path):
    import shapely

    pred = _predictor(tmp_path, observation=True)
    scene = partial_scene()
    seen = shapely.union_all([Polygon(r.polygon) for r in scene.rooms])
    assert pred.completion_rule == "count"  # no reference: the median room count
    pred.reference = _Reference(shapely.box(*seen.bounds).buffer(3.0))
    assert pred.completion_rule == "footprint"
    for done in (pred.complete(scene, num_samples=2, seed=4),
                 pred.complete_many([scene, scene], seed=4)):  # fmt: skip
        for c in done:
            _kept(scene, c)
            info = c.metadata["room_predictor"]["candidates"]
            assert info["rule"] == "footprint_agreement"
            assert info["count"] == COMPLETION_CANDIDATES
            agreement = info["agreement"]
            assert len(agreement) == COMPLETION_CANDIDATES
            assert len(set(agreement)) > 1  # the candidates differ
            counts = info["rooms"]
            median = sorted(counts)[(len(counts) - 1) // 2]
            kept = [a for a, c in zip(agreement, counts, strict=True) if abs(c - median) <= 1]
            assert agreement[info["chosen"]] == max(kept)
    assert pred.reference.calls == 3  # once per input scene
    # the estimates cover the input's rooms
    prep = pred._prepare(scene)
    out = pred.model.sample(2, steps=4, generator=torch.Generator().manual_seed(0),
                            condition=pred.condition_of(prep, 2),
                            observation=pred._observe([scene], [prep]).repeat(2))  # fmt: skip
    for est in pred.decoder().footprint_estimates(scene, prep, out, [0, 1]):
        assert est.intersection(seen).area == pytest.approx(seen.area)
    # no reference for this scene, or the count rule asked for: the median room count
    pred.reference = _Reference(None)
    info = pred.complete(scene, seed=4)[0].metadata["room_predictor"]["candidates"]
    assert info["rule"] == "median_room_count" and info["count"] == COMPLETION_CANDIDATES
    pred.selection = "count"
    info = pred.complete(scene, seed=4)[0].metadata["room_predictor"]["candidates"]
    assert info["rule"] == "median_room_count" and info["count"] == COMPLETION_CANDIDATES
    assert pred.reference.calls == 1  # the count rule reads no footprint ...
    pred.footprint_prior = "bound"
    pred.complete(scene, seed=4)
    assert pred.reference.calls == 2  # ... the bounding clean-up does ...
    pred.footprint_prior = "guide"
    pred.frame = "reference"
    pred.complete(scene, seed=4)
    assert pred.reference.calls == 3  # ... and so does the reference frame
    pred.selection = "best"
    with pytest.raises(InputError, match="unknown selection 'best'"):
        pred.complete(scene)


def test_an_input_with_a_frontier_is_centred_on_its_reference_footprint(tmp_path):
    import shapely

    from sgpredict.schema import SceneGraph

    pred = _predictor(tmp_path, observation=True)
    scene = partial_scene()  # seen outlines 0..9 x 0..3: centre (4.5, 1.5)
    reference = _Reference(shapely.box(0.0, -5.0, 9.0, 3.0))  # the building goes on below
    pred.reference = reference
    assert pred.frame == "seen"  # the frame this model was trained in
    pred.frame = "reference"
    sample = pred.model.sample
    told: list = []

    def spy(*args, **kw):
        told.append(kw["observation"])
        return sample(*args, **kw)

    pred.model.sample = spy  # type: ignore[method-assign]
    prep = pred._prepare(scene, reference.footprint)
    assert prep.frame == "reference" and np.allclose(prep.origin, [4.5, -1.0])
    seen = pred._prepare(scene)
    assert seen.frame == "seen" and np.allclose(seen.origin, [4.5, 1.5])
    # the slots and the observation hold the rooms in the frame's coordinates
    assert torch.allclose(
        prep.geometry0[:3, :2] - seen.geometry0[:3, :2],
        torch.tensor([0.0, 2.5]) / CENTRE_SCALE,
        atol=1e-5,
    )
    for done in (pred.complete(scene, seed=1), pred.complete_many([scene], seed=1)):
        assert done[0].metadata["room_predictor"]["frame"] == "reference"
        _kept(scene, done[0])
    pred.frame = "seen"
    assert pred.complete(scene, seed=1)[0].metadata["room_predictor"]["frame"] == "seen"
    assert not torch.equal(told[0].nodes, told[2].nodes)  # the frame reaches the network
    # a closed input (no partly seen room) keeps its seen frame
    pred.frame = "reference"
    closed = SceneGraph(rooms=[r.model_copy(update={"status": "observed"}) for r in scene.rooms])
    assert pred.complete(closed, seed=1)[0].metadata["room_predictor"]["frame"] == "seen"
    pred.frame = "centre"
    with pytest.raises(InputError, match="unknown frame 'centre'"):
        pred.complete(scene)


def test_frame_origin_is_the_reference_box_centre_of_an_input_with_a_partial_room():
    import shapely

    from sgpredict.rooms.conditioning import frame_origin
    from sgpredict.schema import SceneGraph

    scene = partial_scene()
    box = shapely.box(-2.0, 0.0, 10.0, 6.0)
    assert np.allclose(frame_origin(scene, box), [4.0, 3.0])
    assert frame_origin(scene, None) is None
    assert frame_origin(scene, shapely.Polygon()) is None
    closed = SceneGraph(rooms=[r.model_copy(update={"status": "observed"}) for r in scene.rooms])
    assert frame_origin(closed, box) is None


def test_completer_rejects_an_unknown_frame():
    with pytest.raises(InputError, match="unknown frame 'middle'"):
        Completer(frame="middle")


def test_a_model_trained_on_building_centre_estimates_completes_in_the_reference_frame(tmp_path):
    from sgpredict.rooms.predictor import trained_frame

    assert trained_frame({}) == "seen"
    assert trained_frame({"config": {"masking": {"frame": "seen"}}}) == "seen"
    path = tmp_path / "frame.pt"
    meta = {"config": {"masking": {"frame": "estimate", "frame_error": 2.0}}}
    save_room_checkpoint(path, _model(True), default_steps=4, meta=meta)
    pred = RoomPredictor.from_checkpoint(path, shape_ae=BoxCodec(4))
    assert pred.frame == "reference"


def test_region_guidance_pulls_towards_the_reference_footprint_in_the_sampling_frame(tmp_path):
    import shapely

    pred = _predictor(tmp_path, observation=True)
    scene = partial_scene()
    reference = _Reference(shapely.box(0.0, -5.0, 9.0, 3.0))
    pred.reference = reference
    pred.frame = "reference"  # origin (4.5, -1.0): the box's centre
    sample = pred.model.sample
    given: list = []

    def spy(*args, **kw):
        given.append((args[0], kw["guidance"]))
        return sample(*args, **kw)

    pred.model.sample = spy  # type: ignore[method-assign]
    pred.use_guidance(True)  # no region term: nothing to pull towards
    pred.complete(scene, seed=1)
    assert given[-1][1].region is None
    pred.use_guidance(True, inside=1.0)
    for done in (pred.complete(scene, num_samples=2, seed=1), pred.complete_many([scene] * 2)):
        rows, guide = given[-1]
        assert guide.region.values.shape[0] == rows == 2 * COMPLETION_CANDIDATES
        # the footprint in the frame: x in [-4.5, 4.5], y in [-4, 4]
        dist, _ = guide.region.sample(torch.tensor([[[0.0, 0.0], [6.5, 0.0]]]).expand(rows, 2, 2))
        assert dist[:, 0].tolist() == pytest.approx([-4.0] * rows, abs=0.05)
        assert dist[:, 1].tolist() == pytest.approx([2.0] * rows, abs=0.05)
        for c in done:
            _kept(scene, c)
    assert pred.guidance.region is None  # the predictor's own guidance is left as it was
    pred.footprint_prior = "off"  # the reference frames the input but bounds nothing
    pred.complete(scene, seed=1)
    assert given[-1][1].region is None
    pred.footprint_prior = "loose"
    with pytest.raises(InputError, match="unknown footprint prior 'loose'"):
        pred.complete(scene, seed=1)
    pred.footprint_prior = "guide"
    pred.reference = _Reference(None)  # no reference: no region
    pred.complete(scene, seed=1)
    assert given[-1][1].region is None
