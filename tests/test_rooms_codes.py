"""Standardised shape codes and the extra x_0 cross-entropy of the room model (ours)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sgpredict.rooms.encoding import NormalisedCodec, code_statistics, collate, encode_scene
from sgpredict.rooms.model import RoomDiffusion
from sgpredict.rooms.predictor import RoomPredictor
from sgpredict.rooms.train import RoomsTrainConfig, train_rooms
from sgpredict.rooms.variants import get_variant
from sgpredict.train.config import load_config

from .box_codec import BoxCodec, box_points_to_polygon
from .test_rooms_encoding import small_scene
from .test_rooms_model import TINY as TINY_NET
from .test_rooms_train import TINY, _data


def test_code_statistics_and_round_trip():
    rng = np.random.default_rng(0)
    codes = rng.normal(0.3, 0.05, size=(4, 100, 4)).astype(np.float32)
    mean, scale = code_statistics(codes)
    assert mean == pytest.approx(np.full(4, 0.3), abs=0.02)
    assert scale == pytest.approx(0.1, rel=0.15)  # twice the overall std
    codec = NormalisedCodec(BoxCodec(4), mean, scale)
    polys = [np.array([(0, 0), (3, 0), (3, 2), (0, 2)], float)]
    z, centres = codec.encode_polygons(polys)
    raw, _ = BoxCodec(4).encode_polygons(polys)
    assert torch.allclose(codec.denormalise(z), raw, atol=1e-6)
    assert torch.allclose(codec.decode(z), BoxCodec(4).decode(raw), atol=1e-5)
    assert codec.latent_dim == 4  # other attributes come from the wrapped codec
    with pytest.raises(ValueError):
        NormalisedCodec(BoxCodec(4), mean[:3], scale)


def test_x0_cross_entropy_adds_to_the_discrete_losses():
    enc = encode_scene(small_scene(), BoxCodec(4))
    batch = collate([enc] * 4)
    v = get_variant("disc-label-disc-edge")
    torch.manual_seed(0)
    plain = RoomDiffusion(v, latent_dim=4, num_steps=50, net=TINY_NET)
    torch.manual_seed(0)
    extra = RoomDiffusion(v, latent_dim=4, num_steps=50, net=TINY_NET, x0_loss_weight=0.5)
    a = plain.training_loss(batch, torch.Generator().manual_seed(0))
    b = extra.training_loss(batch, torch.Generator().manual_seed(0))
    assert torch.allclose(a["geometry"], b["geometry"])
    assert float(b["labels"]) > float(a["labels"]) and float(b["edges"]) > float(a["edges"])


def test_training_with_standardised_codes_round_trips_through_the_checkpoint(tmp_path):
    data = _data(tmp_path)
    cfg = load_config(
        None,
        RoomsTrainConfig,
        TINY
        + [
            'model.variant="disc-label-disc-edge"',
            "model.normalise_codes=true",
            "model.x0_loss_weight=0.5",
        ],  # fmt: skip
    )
    out = tmp_path / "run"
    train_rooms(data, out, cfg, shape_ae=BoxCodec(4), show_progress=False)
    pred = RoomPredictor.from_checkpoint(out / "model.pt", shape_ae=BoxCodec(4))
    assert isinstance(pred.codec, NormalisedCodec)
    assert pred.model.x0_loss_weight == 0.5
    pred.to_polygon = pred.union_polygon = box_points_to_polygon
    scenes = pred.generate(2, seed=0)
    assert len(scenes) == 2
    # the known rooms of a completion come back through the normalised codec unchanged
    done = pred.complete(small_scene(), seed=0)[0]
    ins = {r.id: r.polygon for r in small_scene().rooms}
    assert all(done.room_by_id()[k].polygon == v for k, v in ins.items()
               if small_scene().room_by_id()[k].status == "observed")  # fmt: skip
