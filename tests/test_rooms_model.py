"""Room diffusion: the joint loss of every variant trains, sampling shapes, checkpoints."""

from __future__ import annotations

import pytest
import torch

from sgpredict.errors import InputError
from sgpredict.rooms.checkpoint import model_config, save_room_checkpoint
from sgpredict.rooms.encoding import EMPTY_LABEL, MAX_ROOMS, collate, encode_scene
from sgpredict.rooms.model import RoomDiffusion
from sgpredict.rooms.predictor import RoomPredictor
from sgpredict.rooms.variants import VARIANTS, get_variant

from .box_codec import BoxCodec, box_points_to_polygon
from .test_rooms_encoding import small_scene

TINY = dict(num_layers=1, dx=32, de=8, dy=16, heads=4, ffn_x=32, ffn_e=8, ffn_y=16, dropout=0.0)


def tiny_model(variant: str, steps: int = 50, **kwargs) -> RoomDiffusion:
    torch.manual_seed(0)
    return RoomDiffusion(get_variant(variant), latent_dim=4, num_steps=steps, net=TINY, **kwargs)


def fixed_loss(model: RoomDiffusion, batch, draws: int = 8) -> float:
    model.eval()
    with torch.no_grad():
        vals = [
            float(model.training_loss(batch, torch.Generator().manual_seed(100 + k))["total"])
            for k in range(draws)
        ]
    model.train()
    return sum(vals) / len(vals)


def train_briefly(model: RoomDiffusion, steps: int = 40) -> tuple[float, float]:
    """The fixed loss before and after ``steps`` Adam steps on one small rotated batch."""
    torch.set_num_threads(1)
    enc = encode_scene(small_scene(), BoxCodec(4), rotations=(0, 1, 2, 3))
    batch = collate([enc] * 8, rotation_index=[0, 1, 2, 3] * 2)
    before = fixed_loss(model, batch)
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    g = torch.Generator().manual_seed(0)
    for _ in range(steps):
        loss = model(batch, g)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return before, fixed_loss(model, batch)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_a_few_training_steps_reduce_the_loss(variant):
    before, after = train_briefly(tiny_model(variant))
    assert after < 0.8 * before, (before, after)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_loss_terms_are_finite_and_weighted(variant):
    enc = encode_scene(small_scene(), BoxCodec(4))
    batch = collate([enc] * 4)
    model = tiny_model(variant)
    terms = model.training_loss(batch, torch.Generator().manual_seed(0))
    v = model.variant
    expected = v.lambda_x * terms["geometry"] + v.lambda_z * terms["labels"]
    expected = expected + v.lambda_e * terms["edges"]
    assert torch.isfinite(terms["total"])
    assert torch.allclose(terms["total"], expected, rtol=1e-4)
    assert v.lambda_e == (10.0 if v.discrete_edges else 1.0)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_sampling_shapes(variant):
    model = tiny_model(variant).eval()
    out = model.sample(3, steps=5, generator=torch.Generator().manual_seed(0))
    assert out.labels.shape == (3, MAX_ROOMS)
    assert int(out.labels.min()) >= 0 and int(out.labels.max()) <= EMPTY_LABEL
    assert out.geometry.shape == (3, MAX_ROOMS, 6)
    assert out.edges.shape == (3, MAX_ROOMS, MAX_ROOMS)
    assert torch.equal(out.edges, out.edges.transpose(1, 2))
    assert set(out.edges.unique().tolist()) <= {0, 1}


def test_sampling_is_seeded():
    model = tiny_model("cont-label-disc-edge").eval()
    a = model.sample(2, steps=5, generator=torch.Generator().manual_seed(3))
    b = model.sample(2, steps=5, generator=torch.Generator().manual_seed(3))
    assert torch.equal(a.labels, b.labels) and torch.allclose(a.geometry, b.geometry)


def test_checkpoint_round_trip(tmp_path):
    model = tiny_model("disc-label-cont-edge")
    path = tmp_path / "rooms.pt"
    save_room_checkpoint(path, model, meta={"note": "test"}, manhattan=True, default_steps=7)
    pred = RoomPredictor.from_checkpoint(path, shape_ae=BoxCodec(4))
    assert pred.model.variant.name == "disc-label-cont-edge"
    assert pred.default_steps == 7
    assert model_config(pred.model)["net"] == model_config(model)["net"]
    for k, v in model.state_dict().items():
        assert torch.equal(v, pred.model.state_dict()[k])
    pred.to_polygon = pred.union_polygon = box_points_to_polygon
    scenes = pred.generate(2, seed=1, steps=3)
    assert len(scenes) == 2


def test_checkpoint_rejects_wrong_latent_size(tmp_path):
    model = tiny_model("cont-label-disc-edge")
    path = tmp_path / "rooms.pt"
    save_room_checkpoint(path, model)
    with pytest.raises(InputError, match="latent size"):
        RoomPredictor.from_checkpoint(path, shape_ae=BoxCodec(8))


def test_unknown_variant_is_an_input_error():
    with pytest.raises(InputError, match="cont-label-disc-edge"):
        get_variant("nope")


@pytest.mark.parametrize("target", ["x0", "v"])
def test_x0_and_v_targets_train_sample_and_round_trip(target, tmp_path):
    model = tiny_model("disc-label-disc-edge", geometry_target=target)
    before, after = train_briefly(model)
    assert after < 0.8 * before, (before, after)
    path = tmp_path / "rooms.pt"
    save_room_checkpoint(path, model)
    pred = RoomPredictor.from_checkpoint(path, shape_ae=BoxCodec(4))
    assert pred.model.geometry_target == target
    assert pred.model.geometry_snr_clip == (1.0, 5.0)
    out = pred.model.sample(2, steps=5, generator=torch.Generator().manual_seed(0))
    assert torch.isfinite(out.geometry).all()


def test_x0_loss_weight_is_the_clamped_snr():
    # a network that outputs zeros predicts x0_hat = 0 (target x0): the per-slot loss is then
    # clamp(SNR(t), lo, hi) x mean(x0^2); with lo = hi the weight is that constant for every t
    enc = encode_scene(small_scene(), BoxCodec(4))
    batch = collate([enc] * 4)
    a = tiny_model("disc-label-disc-edge", geometry_target="x0", geometry_snr_clip=(3.0, 3.0))
    b = tiny_model("disc-label-disc-edge", geometry_target="x0", geometry_snr_clip=(6.0, 6.0))
    for m in (a, b):
        for p in m.net.parameters():
            torch.nn.init.zeros_(p)
    la = a.training_loss(batch, torch.Generator().manual_seed(0))["geometry"]
    lb = b.training_loss(batch, torch.Generator().manual_seed(0))["geometry"]
    assert float(la) > 0 and abs(float(lb) / float(la) - 2.0) < 1e-4


def test_an_unknown_geometry_target_is_refused():
    with pytest.raises(ValueError, match="geometry_target"):
        tiny_model("disc-label-disc-edge", geometry_target="score")


def test_pairwise_geometry_edges_see_centre_gaps(tmp_path):
    model = tiny_model("disc-label-disc-edge", pairwise_geometry=True)
    state = model.prior(2, torch.Generator().manual_seed(0), "cpu")
    X, E = model._network_inputs(state)
    assert E.shape[-1] == 3 + 3  # {0, 1, MASK} one-hot + |dx|, |dy|, distance
    c = state.geometry[0, :, :2]
    assert torch.allclose(E[0, 1, 4, 3:5], (c[1] - c[4]).abs())
    assert torch.allclose(E[0, 1, 4, 5], (c[1] - c[4]).norm())
    assert torch.equal(E, E.transpose(1, 2))
    assert model.net.in_e[0].in_features == 6
    path = tmp_path / "rooms.pt"
    save_room_checkpoint(path, model)
    assert RoomPredictor.from_checkpoint(path, shape_ae=BoxCodec(4)).model.pairwise_geometry


def test_centre_loss_weight_reweights_the_geometry_channels(tmp_path):
    # zero network, x0 target, SNR weight fixed at 1: the per-slot loss is the weighted mean of
    # x0^2 over the channels, weights (w, w, 1, ..., 1) / their mean
    enc = encode_scene(small_scene(), BoxCodec(4))
    batch = collate([enc] * 4)
    kw = dict(geometry_target="x0", geometry_snr_clip=(1.0, 1.0), padding_geometry_weight=0.0)
    models = {w: tiny_model("disc-label-disc-edge", centre_loss_weight=w, **kw) for w in (1, 5)}
    for m in models.values():
        for p in m.net.parameters():
            torch.nn.init.zeros_(p)
    loss = {w: float(m.training_loss(batch, torch.Generator().manual_seed(0))["geometry"])
            for w, m in models.items()}  # fmt: skip
    g = batch.geometry[batch.occupied]  # (rooms, 6): 2 centre + 4 code channels
    centre, code = float(g[:, :2].pow(2).mean()), float(g[:, 2:].pow(2).mean())
    assert loss[1] == pytest.approx((2 * centre + 4 * code) / 6, rel=1e-4)
    assert loss[5] == pytest.approx((2 * 5 * centre + 4 * code) / (14 / 6) / 6, rel=1e-4)
    path = tmp_path / "rooms.pt"
    save_room_checkpoint(path, models[5])
    assert RoomPredictor.from_checkpoint(path, shape_ae=BoxCodec(4)).model.centre_loss_weight == 5
    with pytest.raises(ValueError, match="centre_loss_weight"):
        tiny_model("disc-label-disc-edge", centre_loss_weight=0.0)
