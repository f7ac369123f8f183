"""Tests of the object-layer diffusion model: loss masking, training, completion sampling."""

from __future__ import annotations

import pytest
import torch

from sgpredict.models.object_denoiser import ObjectDenoiserConfig
from sgpredict.objects.dataset import ObjectRoomDataset
from sgpredict.objects.encoding import EMPTY, ObjectBounds, augment_batch
from sgpredict.objects.model import ObjectLayoutDiffusion, ObjectModelConfig
from sgpredict.objects.toy import toy_scenes


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """One torch thread: the test machine is small and shared (threads would contend)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


TINY = ObjectModelConfig(
    denoiser=ObjectDenoiserConfig(
        width=32, cond_width=16, layers=2, heads=2, ffn=64, pointnet_width=32, dropout=0.0
    ),
    num_steps=100,
    sample_steps=10,
)


def _data():
    scenes = toy_scenes(4)
    bounds = ObjectBounds.fit(scenes)
    return ObjectRoomDataset(scenes, bounds)


def test_padding_slots_are_masked_out_of_the_geometry_loss():
    torch.manual_seed(0)
    ds = _data()
    batch = ds.batch(list(range(len(ds))))
    model = ObjectLayoutDiffusion(TINY)
    present = batch["present"]
    assert (~present).any()
    inner = model.denoiser.forward

    def garbage_on_padding(*args):
        logits, eps = inner(*args)
        return logits, torch.where(present[..., None], eps, torch.full_like(eps, 1e3))

    base = model.loss(batch, torch.Generator().manual_seed(1))
    model.denoiser.forward = garbage_on_padding
    spoiled = model.loss(batch, torch.Generator().manual_seed(1))
    assert torch.allclose(base["geometry"], spoiled["geometry"])
    assert torch.allclose(base["class"], spoiled["class"])

    # ... while garbage on a real slot does change it.
    def garbage_on_real(*args):
        logits, eps = inner(*args)
        return logits, torch.where(present[..., None], torch.full_like(eps, 1e3), eps)

    model.denoiser.forward = garbage_on_real
    assert model.loss(batch, torch.Generator().manual_seed(1))["geometry"] > 1e5


def test_a_few_training_steps_reduce_the_loss():
    torch.manual_seed(0)
    ds = _data()
    batch = ds.batch(list(range(len(ds))))
    model = ObjectLayoutDiffusion(TINY)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)

    def evaluate() -> float:
        model.eval()
        with torch.no_grad():
            vals = [
                model.loss(batch, torch.Generator().manual_seed(100 + k))["loss"].item()
                for k in range(8)
            ]
        model.train()
        return sum(vals) / len(vals)

    before = evaluate()
    g = torch.Generator().manual_seed(0)
    for _ in range(60):
        out = model.loss(augment_batch(batch, g), g)
        opt.zero_grad()
        out["loss"].backward()
        opt.step()
    after = evaluate()
    assert after < 0.8 * before, (before, after)


def test_sampling_keeps_known_slots_and_is_seeded():
    torch.manual_seed(0)
    ds = _data()
    batch = ds.batch([0, 1, 2])
    model = ObjectLayoutDiffusion(TINY)
    known = batch["present"].clone()
    known[:, 2:] = False  # observe the first two objects of each room
    args = (batch["boundary"], batch["room_label"], batch["labels"], batch["geometry"], known)
    a = model.sample(*args, steps=5, generator=torch.Generator().manual_seed(7))
    b = model.sample(*args, steps=5, generator=torch.Generator().manual_seed(7))
    assert torch.equal(a.labels, b.labels) and torch.equal(a.geometry, b.geometry)
    assert torch.equal(a.labels[known], batch["labels"][known])
    assert torch.equal(a.geometry[known], batch["geometry"][known])
    assert a.class_probs.shape == (3, 21, 32)
    assert torch.allclose(a.class_probs.sum(-1), torch.ones(3, 21))
    assert (a.labels <= EMPTY).all()  # no [MASK] left after the last step
    assert torch.isfinite(a.geometry).all()
