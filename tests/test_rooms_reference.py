"""The retrieval-augmented room denoiser: leave-one-out retrieval, the reference channels of
the observation (training and completion), their slots, the zero-padded fine-tune start,
a training run and a completion that tells the network the retrieved layout."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import shapely
import torch

from sgpredict.baselines.retrieval import RetrievalCompleter, RetrievalIndex
from sgpredict.checkpoints import load_checkpoint
from sgpredict.errors import InputError
from sgpredict.io.json import dumps_scene
from sgpredict.rooms.checkpoint import save_room_checkpoint
from sgpredict.rooms.data import (
    MaskingOptions,
    PoolReference,
    attach_pool,
    draw_observation,
    make_conditional_collate,
    reference_slot_assignment,
)
from sgpredict.rooms.encoding import CENTRE_SCALE, encode_scene
from sgpredict.rooms.model import RoomDiffusion, room_model_from_config
from sgpredict.rooms.observation import (
    FREE,
    NUM_FLAGS,
    OBSERVED,
    PARTIAL,
    REFERENCE_FEATURES,
    Observation,
    layout,
    node_features,
    observe_scene,
    scene_origin_of,
)
from sgpredict.rooms.predictor import RoomPredictor
from sgpredict.rooms.train import RoomsTrainConfig, _load_init, train_rooms
from sgpredict.rooms.variants import get_variant
from sgpredict.schema import Room, SceneGraph
from sgpredict.train.config import load_config
from sgpredict.vocab import ROOM_INDEX

from .box_codec import BoxCodec, box_points_to_polygon
from .test_rooms_observation import TINY_NET, D, N, full_scene, partial_scene

F0 = node_features(D)  # the channels before the reference block


def _model(reference: bool, seed: int = 0) -> RoomDiffusion:
    torch.manual_seed(seed)
    return RoomDiffusion(
        get_variant("disc-label-disc-edge"), latent_dim=D, max_rooms=N, num_steps=20,
        net=TINY_NET, x0_loss_weight=0.5, geometry_target="v", pairwise_geometry=True,
        observation=True, reference=reference,
    )  # fmt: skip


def _other_apartment() -> SceneGraph:
    """full_scene's rooms with a bathroom for the bedroom, moved 1 m up."""
    rooms = [
        r.model_copy(update={
            "polygon": [(x, y + 1.0) for x, y in r.polygon],
            "label": "bathroom" if r.label == "bedroom" else r.label,
        })
        for r in full_scene().rooms
    ]  # fmt: skip
    return SceneGraph(rooms=rooms, connections=full_scene().connections)


@dataclass(frozen=True)
class _Layout:
    rooms: tuple
    matches: dict
    footprint: object


def _layout_of(scene: SceneGraph) -> _Layout:
    """A retrieved layout: full_scene's four rooms, 'b' and 'c' matched to the input's."""
    rooms = tuple((r.label, np.asarray(r.polygon, dtype=np.float64)) for r in full_scene().rooms)
    polys = [shapely.Polygon(p) for _, p in rooms]
    polys += [shapely.Polygon(r.polygon) for r in scene.rooms]
    return _Layout(rooms, {"b": 1, "c": 2}, shapely.union_all(polys))


class _Source:
    """A retrieval source that returns :func:`_layout_of` and records what it was asked."""

    def __init__(self) -> None:
        self.asked: list[int | None] = []

    def reference_layout(self, scene: SceneGraph, exclude: int | None = None) -> _Layout:
        self.asked.append(exclude)
        return _layout_of(scene)

    def reference_footprint(self, scene: SceneGraph):
        return _layout_of(scene).footprint


def test_leave_one_out_retrieval_never_returns_the_scene_itself():
    index = RetrievalIndex([full_scene(), _other_apartment()])
    retrieval = RetrievalCompleter(index)
    part = partial_scene()
    assert retrieval.rank(part)[0].entry == 0
    assert retrieval.rank(part, exclude=0)[0].entry == 1
    assert all(h.entry != 0 for h in retrieval.rank(part, top=5, exclude=0))
    lay = retrieval.reference_layout(part)
    assert lay.footprint.equals(retrieval.reference_footprint(part))
    assert [label for label, _ in lay.rooms] == [r.label for r in full_scene().rooms]
    assert lay.matches["b"] == 1  # the hallway matched to the hallway
    moved = retrieval.reference_layout(part, exclude=0)
    assert "bathroom" in [label for label, _ in moved.rooms]
    assert retrieval.reference_layout(SceneGraph(rooms=[])) is None


def test_the_reference_channels_hold_the_retrieved_rooms_in_their_slots():
    scene = partial_scene()  # a, b observed; c partial
    origin = scene_origin_of(scene)
    geometry = torch.zeros(len(scene.rooms), 2 + D)
    plain = observe_scene(scene, geometry, N, origin)
    told = observe_scene(scene, geometry, N, origin, reference=_layout_of(scene),
                         with_reference=True)  # fmt: skip
    empty = observe_scene(scene, geometry, N, origin, with_reference=True)
    assert told.nodes.shape == (1, N, F0 + REFERENCE_FEATURES)
    assert torch.equal(told.nodes[..., :F0], plain.nodes)  # the old channels unchanged
    assert torch.equal(empty.nodes[..., :F0], plain.nodes) and not empty.nodes[..., F0:].any()
    ref = told.nodes[0, :, F0:]
    # the matched rooms in the slots of b (1) and c (2); a (slot 0) is not matched; the
    # two others (living room, bedroom) in the free slots 3 and 4, in retrieval order
    assert ref[:, 0].tolist() == [0, 1, 1, 1, 1, 0]
    living = np.array([2.0, 1.5]) - origin  # full_scene's room 0: box (0, 0)-(4, 3)
    assert np.allclose(ref[3, 1:3].numpy(), living / CENTRE_SCALE, atol=1e-6)
    assert np.allclose(ref[3, 3:5].numpy(), np.array([2.0, 1.5]) / CENTRE_SCALE, atol=1e-6)
    assert int(ref[3, 5:].argmax()) == ROOM_INDEX["living_room"]
    assert int(ref[4, 5:].argmax()) == ROOM_INDEX["bedroom"]
    assert int(ref[2, 5:].argmax()) == ROOM_INDEX["kitchen"]
    assert layout(D, True)["version"] == 2 and layout(D)["version"] == 1
    null = Observation.null(2, N, D, reference=True)
    assert null.nodes.shape == (2, N, F0 + REFERENCE_FEATURES) and not null.nodes.any()


def test_loose_retrieved_rooms_share_the_slot_of_the_nearest_hidden_room():
    flags = np.array([OBSERVED, PARTIAL, FREE, FREE])
    room_boxes = np.array([[0, 0, 4, 3], [4, 0, 8, 3], [8, 0, 12, 3], [12, 0, 16, 3]], float)
    slots = np.array([5, 0, 3, 1])  # room r sits in slot slots[r]
    reference = {
        "boxes": np.array([[4, 0, 8, 3], [12.5, 0, 16.5, 3], [30, 0, 34, 3], [8, 0, 12, 4]], float),
        "labels": np.array([1, 2, 3, 4]),
        "match": np.array([1, -1, -1, -1]),  # retrieved room 0 is the input's room 1
    }
    got = reference_slot_assignment(reference, flags, room_boxes, slots, np.array([2, 4]), 4.0)
    # 0 -> room 1's slot; 1 -> hidden room 3 (0.5 m away); 3 -> hidden room 2; 2 (18 m from
    # any hidden room) -> the first free slot
    assert got.slots.tolist() == [0, 1, 2, 3]
    assert got.labels.tolist() == [1, 2, 3, 4]
    none_free = reference_slot_assignment(reference, flags, room_boxes, slots, np.array([]), 4.0)
    assert none_free.slots.tolist() == [0, 1, 3] and none_free.labels.tolist() == [1, 2, 4]


def _pooled_item(tmp_path, source) -> object:
    scene = full_scene()
    enc = encode_scene(scene, BoxCodec(D), rotations=(0, 1, 2, 3))
    path = tmp_path / "train.jsonl"
    path.write_text(dumps_scene(scene, indent=None) + "\n")
    ref = PoolReference(source, patches=3, walks=3, leave_one_out=True)
    attach_pool(path, [enc], tmp_path, patches=3, walks=3, max_rooms=N, reference=ref)
    return enc


def test_training_examples_are_told_their_pooled_layout_in_its_frame(tmp_path):
    source = _Source()
    item = _pooled_item(tmp_path, source)
    pool = item.extra["pool"]
    assert set(source.asked) == {0}  # scene 0 is left out of its own retrievals
    with_ref = np.flatnonzero(pool["ref_rooms"].numpy() > 0)
    assert len(with_ref) > 0 and all(int(pool["ref_rooms"][m]) == 4 for m in with_ref)
    opts = MaskingOptions(drop=0, patch=1, walk=0, full=0, one_hidden=0, reference=1.0)
    rng = np.random.default_rng(0)
    obs = draw_observation(item, rng, opts)
    assert obs["reference"] is not None
    assert np.allclose(obs["origin"], obs["reference"]["origin"])  # the retrieved footprint's
    plain = draw_observation(item, rng, MaskingOptions(drop=0, patch=1, walk=0, full=0,
                                                       one_hidden=0))  # fmt: skip
    assert plain["reference"] is None
    batch = make_conditional_collate(N, opts, with_reference=True)([item] * 4, rng)
    nodes = batch["obs_nodes"]
    assert nodes.shape == (4, N, F0 + REFERENCE_FEATURES)
    ref_flag = nodes[..., F0] > 0
    assert ref_flag.any(dim=1).all()
    # every retrieved room sits in a slot whose target room (when there is one) is its match
    # or a hidden room near it: the retrieved layout here is the truth itself
    centres = batch["centres"][ref_flag]
    ref_centres = nodes[..., F0 + 1 : F0 + 3][ref_flag]
    occupied = batch["occupied"][ref_flag]
    assert torch.allclose(centres[occupied], ref_centres[occupied], atol=1e-5)
    without = make_conditional_collate(N, opts)([item] * 2, rng)
    assert without["obs_nodes"].shape == (2, N, F0)


def test_a_reference_model_starts_from_a_conditional_checkpoint_reading_seen_rooms(tmp_path):
    base = _model(False)
    with torch.no_grad():
        for p in base.net.cond_x.parameters():
            p.normal_(0, 0.5)
    path = tmp_path / "cond.pt"
    save_room_checkpoint(path, base, default_steps=4)
    model = _model(True, seed=1)
    _load_init(model, path)
    base.eval()
    model.eval()
    old = Observation(torch.rand(2, N, F0), torch.rand(2, N * (N - 1) // 2, 3))
    zeros = torch.zeros(2, N, REFERENCE_FEATURES)
    untold = Observation(torch.cat([old.nodes, zeros], -1), old.edges)

    def run(m, obs):
        return m.sample(2, steps=4, generator=torch.Generator().manual_seed(0), observation=obs)

    a, b = run(base, old), run(model, untold)
    # without a retrieved layout the model is the checkpoint's
    assert torch.allclose(a.geometry, b.geometry) and torch.equal(a.labels, b.labels)
    # a retrieved room reads as a seen room's box and label do
    W = model.net.cond_x[0].weight
    box = slice(NUM_FLAGS, NUM_FLAGS + 4)
    label0 = NUM_FLAGS + 4 + 2 + D
    assert torch.equal(W[:, F0 + 1 : F0 + 5], W[:, box]) and not W[:, F0].any()
    assert torch.equal(W[:, F0 + 5 :], W[:, label0 : label0 + 17])
    told = untold.nodes.clone()
    told[:, 3, F0 : F0 + 5] = torch.tensor([1.0, 0.5, 0.5, 0.3, 0.3])
    assert not torch.allclose(run(model, Observation(told, old.edges)).geometry, a.geometry)


TINY = [
    "model.num_steps=20", "model.max_rooms=6", "model.net.num_layers=1", "model.net.dx=16",
    "model.net.heads=2", "model.net.ffn_x=16", "model.net.dy=8", "model.net.ffn_y=8",
    "train.batch_size=4", "train.val_every=0", "train.log_every=1", "train.checkpoint_every=0",
    "masking.reference_patches=2", "masking.reference_walks=2",
]  # fmt: skip


def test_a_reference_model_trains_and_completion_tells_it_the_layout(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    (data / "train.jsonl").write_text((dumps_scene(full_scene(), indent=None) + "\n") * 4)
    (data / "val.jsonl").write_text(dumps_scene(full_scene(), indent=None) + "\n")
    sets = [*TINY, "model.conditional=true", "model.reference=true", "masking.reference=1.0",
            "train.steps=2"]  # fmt: skip
    cfg = load_config(None, RoomsTrainConfig, sets)
    source = _Source()
    out = tmp_path / "ref"
    summary = train_rooms(data, out, cfg, shape_ae=BoxCodec(D), show_progress=False,
                          reference_source=source)  # fmt: skip
    assert summary["steps"] == 2
    assert {0, 1, 2, 3} <= set(source.asked) and None in source.asked  # train and val
    ckpt = load_checkpoint(out / "model.pt")
    assert room_model_from_config(ckpt.config).reference
    pred = RoomPredictor.from_checkpoint(out / "model.pt", shape_ae=BoxCodec(D))
    pred.to_polygon = pred.union_polygon = box_points_to_polygon
    pred.reference = source
    assert pred.model.reference
    sample = pred.model.sample
    told: list = []

    def spy(*args, **kw):
        told.append(kw["observation"])
        return sample(*args, **kw)

    pred.model.sample = spy  # type: ignore[method-assign]
    scene = partial_scene()
    done = pred.complete(scene, seed=0)[0]
    assert done.metadata["room_predictor"]["frame"] == "reference"
    assert told[-1].nodes[0, :, F0].sum() == 4  # the four retrieved rooms reach the network
    pred.complete_many([scene], seed=0)
    assert told[-1].nodes[:, :, F0].sum(dim=1).eq(4).all()
    closed = SceneGraph(rooms=[Room(**{**r.model_dump(), "status": "observed"})
                               for r in scene.rooms])  # fmt: skip
    pred.complete(closed, seed=0)
    assert not told[-1].nodes[..., F0:].any()  # no frontier: nothing retrieved is told
    pred.set_conditioning("zero-shot")
    pred.complete(scene, seed=0)
    assert told[-1] is None


def test_reference_inputs_need_a_conditional_model():
    with pytest.raises(InputError, match="reference = true needs conditional = true"):
        load_config(None, RoomsTrainConfig, ["model.reference=true"])
    with pytest.raises(ValueError, match="conditional model"):
        RoomDiffusion(get_variant("disc-label-disc-edge"), latent_dim=D, max_rooms=N,
                      num_steps=20, net=TINY_NET, reference=True)  # fmt: skip
