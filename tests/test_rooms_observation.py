"""The conditional room denoiser: observation tensors, masks drawn for training, the
zero-initialised inputs, training and sampling with an observation, checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sgpredict.checkpoints import load_checkpoint
from sgpredict.data.masking import patch_room_mask, walk_room_mask
from sgpredict.io.json import dumps_scene
from sgpredict.rooms.data import (
    MaskingOptions,
    attach_pool,
    batch_from_dict,
    draw_observation,
    make_conditional_collate,
    observation_from_dict,
)
from sgpredict.rooms.encoding import CENTRE_SCALE, encode_scene
from sgpredict.rooms.model import RoomDiffusion, room_model_config, room_model_from_config
from sgpredict.rooms.observation import (
    EDGE_ABSENT,
    EDGE_PRESENT,
    EDGE_UNKNOWN,
    FREE,
    LABEL_FEATURES,
    NUM_FLAGS,
    OBSERVED,
    PARTIAL,
    UNKNOWN_TOKEN,
    UNSEEN,
    Observation,
    node_features,
    observe_scene,
    scene_origin_of,
)
from sgpredict.rooms.train import RoomsTrainConfig, train_rooms
from sgpredict.rooms.variants import get_variant
from sgpredict.schema import Connection, Room, SceneGraph, SceneObject
from sgpredict.train.config import load_config
from sgpredict.vocab import OBJECT_INDEX, ROOM_INDEX

from .box_codec import BoxCodec

D = 4
N = 6
TINY_NET = {"num_layers": 1, "dx": 16, "heads": 2, "ffn_x": 16, "dy": 8, "ffn_y": 8}


def _model(observation: bool, seed: int = 0) -> RoomDiffusion:
    torch.manual_seed(seed)
    return RoomDiffusion(
        get_variant("disc-label-disc-edge"), latent_dim=D, max_rooms=N, num_steps=20,
        net=TINY_NET, x0_loss_weight=0.5, geometry_target="v", pairwise_geometry=True,
        observation=observation,
    )  # fmt: skip


def _obj(i: int, room: str, label: str, x: float, y: float) -> SceneObject:
    return SceneObject(id=f"o{i}", room=room, label=label, position=(x, y, 0.4),
                       size=(0.5, 0.5, 0.5))  # fmt: skip


def full_scene() -> SceneGraph:
    """Four rooms in a row (a-b-c-d connected in a chain), objects in a and c."""
    rooms = [
        Room(id=k, label=lab, polygon=[(4 * i, 0), (4 * i + 4, 0), (4 * i + 4, 3), (4 * i, 3)])
        for i, (k, lab) in enumerate(
            [("a", "living_room"), ("b", "hallway"), ("c", "kitchen"), ("d", "bedroom")]
        )
    ]
    conns = [Connection(source=s, target=t) for s, t in (("a", "b"), ("b", "c"), ("c", "d"))]
    objects = [_obj(0, "a", "sofa", 1, 1), _obj(1, "a", "tv_stand", 2, 2),
               _obj(2, "a", "sofa", 3, 1), _obj(3, "c", "stove", 9, 1)]  # fmt: skip
    return SceneGraph(rooms=rooms, connections=conns, objects=objects)


def partial_scene() -> SceneGraph:
    """a observed (unknown label, a sofa and a TV stand), b observed (hallway), c partial."""
    rooms = [
        Room(id="a", label=None, polygon=[(0, 0), (4, 0), (4, 3), (0, 3)]),
        Room(id="b", label="hallway", polygon=[(4, 0), (8, 0), (8, 3), (4, 3)]),
        Room(id="c", label="kitchen", polygon=[(8, 0), (9, 0), (9, 3), (8, 3)], status="partial"),
    ]
    conns = [Connection(source="a", target="b"), Connection(source="b", target="c")]
    objects = [_obj(0, "a", "sofa", 1, 1), _obj(1, "a", "tv_stand", 2, 2)]
    return SceneGraph(rooms=rooms, connections=conns, objects=objects)


def _cols():
    flag = slice(0, NUM_FLAGS)
    box = slice(NUM_FLAGS, NUM_FLAGS + 4)
    geom = slice(box.stop, box.stop + 2 + D)
    lab = slice(geom.stop, geom.stop + LABEL_FEATURES)
    obj = slice(lab.stop, None)
    return flag, box, geom, lab, obj


def test_observation_tensors_of_a_hand_made_partial_scene():
    scene = partial_scene()
    geometry = torch.arange(3 * (2 + D), dtype=torch.float32).reshape(3, 2 + D) / 10
    obs = observe_scene(scene, geometry, max_rooms=N)
    assert obs.nodes.shape == (1, N, node_features(D)) and obs.edges.shape == (1, 15, 3)
    flag, box, geom, lab, obj = _cols()
    nodes = obs.nodes[0]
    assert nodes[:, flag].argmax(dim=1).tolist() == [OBSERVED, OBSERVED, PARTIAL, FREE, FREE, FREE]
    assert torch.all(nodes[:, flag].sum(dim=1) == 1)
    # frame: centred on the seen outlines (0..9 x 0..3 -> centre (4.5, 1.5))
    assert torch.allclose(nodes[2, box], torch.tensor([4.0, 0.0, 0.5, 1.5]) / CENTRE_SCALE)
    assert torch.allclose(nodes[0, box], torch.tensor([-2.5, 0.0, 2.0, 1.5]) / CENTRE_SCALE)
    # geometry of observed rooms only
    assert torch.allclose(nodes[0, geom], geometry[0]) and torch.all(nodes[2, geom] == 0)
    # labels: unknown token for a, hallway for b, kitchen for c, nothing for free slots
    assert nodes[0, lab].argmax() == UNKNOWN_TOKEN and nodes[0, lab].sum() == 1
    assert nodes[1, lab].argmax() == ROOM_INDEX["hallway"]
    assert nodes[2, lab].argmax() == ROOM_INDEX["kitchen"]
    assert torch.all(nodes[3:, lab] == 0)
    # object bag: a holds a sofa and a TV stand (half each), objects known everywhere
    bag = nodes[0, obj]
    assert bag[OBJECT_INDEX["sofa"]] == pytest.approx(0.5)
    assert bag[OBJECT_INDEX["tv_stand"]] == pytest.approx(0.5)
    assert bag[-2] == 1.0 and bag[-1] > 0
    assert nodes[1, obj][:-2].sum() == 0 and nodes[1, obj][-2] == 1.0
    # edges: (a, b) known present, (a, c) unknown (c partial, not connected), (b, c) present
    # (an observed connection with a partial room); a free slot's pairs unknown
    rows, cols = torch.triu_indices(N, N, offset=1)
    state = {(int(i), int(j)): int(obs.edges[0, p].argmax()) for p, (i, j) in
             enumerate(zip(rows, cols, strict=True))}  # fmt: skip
    assert state[(0, 1)] == EDGE_PRESENT and state[(1, 2)] == EDGE_PRESENT
    assert state[(0, 2)] == EDGE_UNKNOWN and state[(0, 3)] == EDGE_UNKNOWN
    assert torch.all(obs.edges.sum(dim=-1) == 1)
    # two observed unconnected rooms: a known non-edge
    scene.connections = [Connection(source="b", target="c")]
    obs2 = observe_scene(scene, geometry, max_rooms=N)
    assert int(obs2.edges[0, 0].argmax()) == EDGE_ABSENT
    # no object in the scene: objects unknown
    scene.objects = []
    assert torch.all(observe_scene(scene, geometry, max_rooms=N).nodes[0, :, obj] == 0)


def _item(scene: SceneGraph, tmp_path) -> object:
    enc = encode_scene(scene, BoxCodec(D), rotations=(0, 1, 2, 3))
    path = tmp_path / "train.jsonl"
    path.write_text(dumps_scene(scene, indent=None) + "\n")
    attach_pool(path, [enc], tmp_path, patches=3, walks=3, max_rooms=N)
    return enc


@pytest.mark.parametrize("pattern", ["patch", "walk", "full", "one_hidden"])
def test_every_masking_pattern_gives_a_valid_observation(pattern, tmp_path):
    item = _item(full_scene(), tmp_path)
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs = draw_observation(item, rng, MaskingOptions(), pattern=pattern)
        flags = obs["flags"]
        seen = (flags == OBSERVED) | (flags == PARTIAL)
        assert seen.any()  # every pattern leaves something seen
        known = obs["labels"] >= 0
        assert np.all(obs["labels"][known] == item.labels[known]) and not known[flags == FREE].any()
        assert not obs["objects_known"][~seen].any()
        if pattern == "full":
            assert np.all(flags == OBSERVED)
        if pattern == "one_hidden":
            assert int(np.sum(flags == OBSERVED)) == item.num_rooms - 1
            assert int(np.sum((flags == FREE) | (flags == UNSEEN))) == 1
        if pattern == "walk":
            assert np.any(flags == OBSERVED)
        # frame: centred on the bounding box of the seen boxes
        b = obs["boxes"][seen]
        centre = 0.5 * (b[:, :2].min(axis=0) + b[:, 2:].max(axis=0))
        assert np.allclose(obs["origin"], centre)
    assert draw_observation(item, rng, MaskingOptions(), pattern="drop") is None


def test_fully_observed_batch_has_only_free_slots_besides_its_rooms(tmp_path):
    item = _item(full_scene(), tmp_path)
    opts = MaskingOptions(drop=0, patch=0, walk=0, full=1, one_hidden=0)
    batch = make_conditional_collate(N, opts)([item, item], np.random.default_rng(1))
    flags = batch["obs_nodes"][..., :NUM_FLAGS].argmax(dim=-1)  # (B, N)
    occupied = batch["occupied"]
    assert torch.all(flags[occupied] == OBSERVED) and torch.all(flags[~occupied] == FREE)
    # the observed geometry channels hold the (moved) clean geometry of every room
    flag, box, geom, lab, obj = _cols()
    clean = torch.cat([batch["centres"], batch["codes"]], dim=-1)
    assert torch.allclose(batch["obs_nodes"][..., geom][occupied], clean[occupied], atol=1e-6)


def test_conditional_examples_move_to_the_frame_of_their_seen_part(tmp_path):
    item = _item(full_scene(), tmp_path)
    opts = MaskingOptions(drop=0, patch=0, walk=0, full=0, one_hidden=1, hidden_known=0)
    rng = np.random.default_rng(3)
    batch = make_conditional_collate(N, opts, augment=False)([item], rng)
    flags = batch["obs_nodes"][0, :, :NUM_FLAGS].argmax(dim=-1)
    seen = flags == OBSERVED
    # in the example's frame the seen rooms' bounding box is centred on 0
    flag, box, geom, lab, obj = _cols()
    b = batch["obs_nodes"][0, seen][:, box]
    lo, hi = (b[:, :2] - b[:, 2:]).min(dim=0).values, (b[:, :2] + b[:, 2:]).max(dim=0).values
    assert torch.allclose(lo + hi, torch.zeros(2), atol=1e-6)
    assert not torch.allclose(lo + hi, torch.zeros(2) + 1)  # sanity of the check itself
    # dropped examples: zero observation, the building frame
    drop = MaskingOptions(drop=1, patch=0, walk=0, full=0, one_hidden=0)
    b2 = make_conditional_collate(N, drop, augment=False)([item], rng)
    assert torch.all(b2["obs_nodes"] == 0) and torch.all(b2["obs_edges"] == 0)
    assert torch.allclose(b2["centres"][0, :4], torch.as_tensor(item.centres[0]))


def test_examples_with_a_frontier_can_be_centred_on_a_building_centre_estimate(tmp_path):
    item = _item(full_scene(), tmp_path)
    building = np.asarray(item.origin, dtype=np.float64)
    rng = np.random.default_rng(5)
    exact = MaskingOptions(frame="estimate", frame_error=0.0)
    noisy = MaskingOptions(frame="estimate", frame_error=2.0)
    errors = []
    for _ in range(40):
        for pattern in ("patch", "walk"):
            assert np.allclose(draw_observation(item, rng, exact, pattern)["origin"], building)
            errors.append(draw_observation(item, rng, noisy, pattern)["origin"] - building)
        # examples without a frontier keep the frame of their seen rooms
        obs = draw_observation(item, rng, noisy, "one_hidden")
        seen = obs["flags"] == OBSERVED
        b = obs["boxes"][seen]
        assert np.allclose(obs["origin"], 0.5 * (b[:, :2].min(axis=0) + b[:, 2:].max(axis=0)))
    errors = np.array(errors)
    assert 1.4 < errors.std() < 2.6 and np.abs(errors.mean(axis=0)).max() < 0.7
    # the collated example is moved to that frame: its rooms are centred on the building's
    one = MaskingOptions(drop=0, patch=1, walk=0, full=0, one_hidden=0, frame="estimate",
                         frame_error=0.0)  # fmt: skip
    batch = make_conditional_collate(N, one, augment=False)([item], rng)
    assert torch.allclose(batch["centres"][0, :4], torch.as_tensor(item.centres[0]), atol=1e-6)
    with pytest.raises(ValueError, match="frame must be one of"):
        MaskingOptions(frame="middle")


def test_masks_as_arrays_agree_with_their_definitions():
    scene = full_scene()
    rng = np.random.default_rng(0)
    for _ in range(10):
        m = walk_room_mask(scene, rng)
        assert "observed" in m.status and len(m.objects_seen) == len(scene.objects)
        for i, s in enumerate(m.status):
            if s == "partial":
                assert m.seen[i] is not None and m.seen[i].area > 0
        p = patch_room_mask(scene, rng)
        assert any(s != "removed" for s in p.status)


def test_zero_initialised_inputs_leave_the_unconditional_model_unchanged():
    base = _model(False, seed=0)
    cond = _model(True, seed=1)
    missing, unexpected = cond.load_state_dict(base.state_dict(), strict=False)
    assert not unexpected and all(k.startswith("net.cond_") for k in missing)
    base.eval()
    cond.eval()
    obs = Observation(torch.rand(3, N, node_features(D)), torch.rand(3, 15, 3))
    a = base.sample(3, steps=5, generator=torch.Generator().manual_seed(0))
    b = cond.sample(3, steps=5, generator=torch.Generator().manual_seed(0), observation=obs)
    assert torch.equal(a.labels, b.labels) and torch.allclose(a.geometry, b.geometry)
    assert torch.equal(a.edges, b.edges)
    # once the projections move, the observation changes the output
    with torch.no_grad():
        cond.net.cond_x[2].weight.normal_()
    c = cond.sample(3, steps=5, generator=torch.Generator().manual_seed(0), observation=obs)
    assert not torch.allclose(a.geometry, c.geometry)


def test_a_training_step_uses_the_observation_and_learns(tmp_path):
    item = _item(full_scene(), tmp_path)
    model = _model(True)
    collate = make_conditional_collate(N, MaskingOptions())
    batch = collate([item] * 8, np.random.default_rng(0))
    obs = observation_from_dict(batch)
    loss = model(batch_from_dict(batch), torch.Generator().manual_seed(0), observation=obs)
    loss.backward()
    assert torch.isfinite(loss)
    # the zero last layer gets a gradient at step 0 (the first layer only after it moves)
    assert model.net.cond_x[2].weight.grad.abs().sum() > 0
    assert model.net.cond_e[2].weight.grad.abs().sum() > 0


def test_conditional_sample_keeps_observed_rooms_and_guidance_runs():
    from sgpredict.rooms.conditioning import Condition

    model = _model(True)
    model.eval()
    with torch.no_grad():
        for p in model.net.cond_x.parameters():
            p.normal_(0, 0.1)
    scene = partial_scene()
    G = 2 + D
    geometry0 = torch.zeros(N, G)
    geometry0[:3, :2] = torch.tensor([[-0.4, 0.0], [0.25, 0.0], [0.6, 0.0]])
    obs = observe_scene(scene, geometry0[:3], max_rooms=N).repeat(2)
    known = torch.zeros(2, N, dtype=torch.bool)
    known[:, :2] = True
    labels0 = torch.full((2, N), 17)
    labels0[:, 1] = ROOM_INDEX["hallway"]
    cond = Condition(
        known_rooms=known, partial_rooms=torch.zeros(2, N, dtype=torch.bool),
        known_labels=known & (labels0 < 17), labels0=labels0,
        geometry0=geometry0[None].expand(2, N, G).clone(),
        known_edges=torch.zeros(2, 15, dtype=torch.bool), edges0=torch.zeros(2, 15).long(),
    )  # fmt: skip
    for w in (1.0, 2.0):
        out = model.sample(2, steps=5, generator=torch.Generator().manual_seed(0),
                           condition=cond, observation=obs, cfg_scale=w)  # fmt: skip
        assert torch.allclose(out.geometry[:, :2], geometry0[None, :2].expand(2, 2, G))
        assert torch.all(out.labels[:, 1] == ROOM_INDEX["hallway"])
    with pytest.raises(ValueError, match="unconditional"):
        _model(False).sample(2, steps=2, observation=obs)


def test_configs_round_trip_and_unconditional_checkpoints_still_load(tmp_path):
    base = _model(False)
    cfg = room_model_config(base)
    assert "observation" not in cfg
    again = room_model_from_config(cfg)
    assert not again.observation
    again.load_state_dict(base.state_dict())  # strict: the unconditional layout is unchanged
    cond = _model(True)
    ccfg = room_model_config(cond)
    assert ccfg["observation"]["node_features"] == node_features(D)
    rebuilt = room_model_from_config(ccfg)
    rebuilt.load_state_dict(cond.state_dict())
    assert rebuilt.observation
    bad = dict(ccfg, observation={**ccfg["observation"], "version": 99})
    with pytest.raises(ValueError, match="layout"):
        room_model_from_config(bad)


TINY = [
    "model.num_steps=20",
    "model.sampling_steps=5",
    "model.max_rooms=6",
    "model.normalise_codes=true",
    'model.variant="disc-label-disc-edge"',
    "model.net.num_layers=1",
    "model.net.dx=16",
    "model.net.heads=2",
    "model.net.ffn_x=16",
    "model.net.dy=8",
    "model.net.ffn_y=8",
    "model.net.attn_dim=16",
    "train.batch_size=4",
    "train.val_every=2",
    "train.val_batches=1",
    "train.checkpoint_every=2",
    "train.log_every=1",
    "train.ema_decay=0.9",
    "masking.pool_patches=2",
    "masking.pool_walks=2",
]


def test_fine_tuning_from_an_unconditional_run_with_snapshots_and_resume(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    line = dumps_scene(full_scene(), indent=None) + "\n"
    (data / "train.jsonl").write_text(line * 6)
    (data / "val.jsonl").write_text(line * 2)
    base_cfg = load_config(None, RoomsTrainConfig, TINY + ["train.steps=2"])
    train_rooms(data, tmp_path / "base", base_cfg, shape_ae=BoxCodec(D), show_progress=False)
    init = tmp_path / "base" / "model.pt"
    sets = TINY + ["model.conditional=true", "train.steps=4", "snapshot_every=2",
                   f'init="{init}"']  # fmt: skip
    cfg = load_config(None, RoomsTrainConfig, sets)
    out = tmp_path / "cond"
    summary = train_rooms(data, out, cfg, shape_ae=BoxCodec(D), show_progress=False)
    assert summary["steps"] == 4 and summary["conditional"]
    assert summary["init_sha256"] == load_checkpoint(init).sha256
    assert sorted(p.name for p in out.glob("model_step*.pt")) == [
        "model_step000002.pt",
        "model_step000004.pt",
    ]
    ckpt = load_checkpoint(out / "model.pt")
    model = room_model_from_config(ckpt.config)
    model.load_state_dict(ckpt.state_dict)
    assert model.observation
    # fine-tuning keeps the initial run's code standardisation
    scale = load_checkpoint(init).config["code_scale"]
    assert ckpt.config["code_scale"] == scale
    # resume to more steps: one more snapshot
    cfg2 = load_config(None, RoomsTrainConfig, [*sets[:-1], "train.steps=6"])
    s2 = train_rooms(data, out, cfg2, shape_ae=BoxCodec(D), resume=True, show_progress=False)
    assert s2["steps"] == 6 and (out / "model_step000006.pt").is_file()


def test_train_rooms_cli_rejects_a_missing_init_checkpoint(tmp_path):
    from .conftest import run_cli_inprocess

    data = tmp_path / "data"
    data.mkdir()
    res = run_cli_inprocess("train", "rooms", "--data", str(data), "--out", str(tmp_path / "o"),
                            "--init", str(tmp_path / "nope.pt"))  # fmt: skip
    assert res.returncode == 2
    assert "nope.pt: checkpoint not found" in res.stderr and "Traceback" not in res.stderr


def test_training_and_completion_build_the_same_observation(tmp_path):
    """A one-hidden training example and the partial scene it stands for, given to
    observe_scene as completion would, get the same per-room tensors."""
    scene = full_scene()
    item = _item(scene, tmp_path)
    opts = MaskingOptions(drop=0, patch=0, walk=0, full=0, one_hidden=1, hidden_known=0,
                          all_labels=1, no_objects=0, all_objects=1)  # fmt: skip
    rng = np.random.default_rng(5)
    batch = make_conditional_collate(N, opts, augment=False)([item], rng)
    nodes = batch["obs_nodes"][0]
    flags = nodes[:, :NUM_FLAGS].argmax(dim=-1)
    hidden = int(np.flatnonzero((flags[: item.num_rooms] == FREE).numpy())[0])
    part = scene.model_copy(deep=True)
    gone = part.rooms[hidden].id
    part.rooms = [r for i, r in enumerate(part.rooms) if i != hidden]
    part.connections = [c for c in part.connections if gone not in (c.source, c.target)]
    part.objects = [o for o in part.objects if o.room != gone]
    codec = BoxCodec(D)
    origin = scene_origin_of(part)
    local = [np.asarray(r.polygon, dtype=np.float64) - origin for r in part.rooms]
    codes, centres = codec.encode_polygons(local)
    geometry = torch.cat([torch.as_tensor(centres) / CENTRE_SCALE, codes], dim=1)
    test = observe_scene(part, geometry, max_rooms=N)
    kept = [i for i in range(item.num_rooms) if i != hidden]
    assert torch.allclose(test.nodes[0, : len(kept)], nodes[kept], atol=1e-5)
    # and the example's clean geometry is in the same frame as the completion's
    assert torch.allclose(batch["centres"][0, kept], geometry[:, :2].float(), atol=1e-5)


def test_repeat_each_keeps_each_scenes_rows_together():
    """Best-of-K completion lays candidate j of scene b at row b * K + j, so the observation
    must repeat each scene in place (not tile the batch)."""
    nodes = torch.arange(2.0)[:, None, None].expand(2, 3, 4)  # scene b: all b
    edges = torch.arange(2.0)[:, None, None, None].expand(2, 3, 3, 2)
    rep = Observation(nodes, edges).repeat_each(3)
    assert rep.batch_size == 6
    assert rep.nodes[:, 0, 0].tolist() == [0, 0, 0, 1, 1, 1]
    assert rep.edges[:, 0, 0, 0].tolist() == [0, 0, 0, 1, 1, 1]
