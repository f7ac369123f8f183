"""Tests of the object denoiser network (shapes, permutation equivariance, size)."""

from __future__ import annotations

import pytest
import torch

from sgpredict.models.object_denoiser import ObjectDenoiser, ObjectDenoiserConfig


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """One torch thread: the test machine is small and shared (threads would contend)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


TINY = ObjectDenoiserConfig(width=32, cond_width=16, layers=2, heads=2, ffn=64, pointnet_width=32)


def _inputs(b=3, m=21, p=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (
        torch.randint(0, 33, (b, m), generator=g),
        torch.randn(b, m, 8, generator=g),
        torch.randint(0, 1000, (b,), generator=g),
        torch.randn(b, p, 4, generator=g),
        torch.randint(0, 18, (b,), generator=g),
    )


def test_output_shapes():
    torch.manual_seed(0)
    net = ObjectDenoiser(TINY)
    logits, eps = net(*_inputs())
    assert logits.shape == (3, 21, 32)
    assert eps.shape == (3, 21, 8)
    assert torch.isfinite(logits).all() and torch.isfinite(eps).all()


def test_permutation_equivariant_over_slots():
    torch.manual_seed(0)
    net = ObjectDenoiser(TINY).eval()
    # AdaLN starts at zero; perturb so the conditioning path is exercised too.
    with torch.no_grad():
        for p in net.parameters():
            p.add_(0.05 * torch.randn_like(p))
    z, x, t, bnd, room = _inputs()
    perm = torch.randperm(21)
    with torch.no_grad():
        l1, e1 = net(z, x, t, bnd, room)
        l2, e2 = net(z[:, perm], x[:, perm], t, bnd, room)
    assert torch.allclose(l1[:, perm], l2, atol=1e-5)
    assert torch.allclose(e1[:, perm], e2, atol=1e-5)
    # And the output depends on the room: another boundary changes it.
    with torch.no_grad():
        l3, _ = net(z, x, t, bnd.flip(0), room)
    assert not torch.allclose(l1, l3)


def test_default_size_fits_a_small_checkpoint():
    net = ObjectDenoiser()
    n = net.num_parameters()
    # float32 weights must stay well under 5 MB (the bundled checkpoint limit).
    assert 200_000 < n < 1_100_000


def test_precomputed_room_features_give_the_same_output():
    torch.manual_seed(0)
    net = ObjectDenoiser(TINY).eval()
    z, x, t, bnd, room = _inputs()
    with torch.no_grad():
        a = net(z, x, t, bnd, room)
        b = net(z, x, t, room_features=net.encode_room(bnd, room))
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
