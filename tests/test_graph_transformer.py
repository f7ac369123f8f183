"""The DiGress-style graph transformer: shapes, equivariance, symmetry, padding masks."""

from __future__ import annotations

import torch

from sgpredict.models.graph_transformer import (
    GraphTransformer,
    GraphTransformerConfig,
    masked_stats,
)


def _net(seed: int = 0) -> GraphTransformer:
    torch.manual_seed(seed)
    cfg = GraphTransformerConfig(
        node_in=7, edge_in=3, node_out=5, edge_out=2, num_layers=2, dx=32, de=8, dy=16, heads=4,
        ffn_x=32, ffn_e=8, ffn_y=16, dropout=0.0,
    )  # fmt: skip
    return GraphTransformer(cfg).eval()


def _inputs(B: int = 3, N: int = 6, seed: int = 1):
    g = torch.Generator().manual_seed(seed)
    X = torch.randn(B, N, 7, generator=g)
    E = torch.randn(B, N, N, 3, generator=g)
    E = 0.5 * (E + E.transpose(1, 2))
    t = torch.rand(B, generator=g)
    return X, E, t


def test_shapes_and_symmetric_edges():
    net = _net()
    X, E, t = _inputs()
    out_x, out_e = net(X, E, t)
    assert out_x.shape == (3, 6, 5)
    assert out_e.shape == (3, 6, 6, 2)
    assert torch.allclose(out_e, out_e.transpose(1, 2), atol=1e-6)
    diag = torch.diagonal(out_e, dim1=1, dim2=2)
    assert torch.all(diag == 0)


def test_permuting_slots_permutes_outputs():
    net = _net()
    X, E, t = _inputs()
    perm = torch.tensor([3, 0, 5, 1, 4, 2])
    out_x, out_e = net(X, E, t)
    px, pe = net(X[:, perm], E[:, perm][:, :, perm], t)
    assert torch.allclose(px, out_x[:, perm], atol=1e-5)
    assert torch.allclose(pe, out_e[:, perm][:, :, perm], atol=1e-5)


def test_time_changes_output():
    net = _net()
    X, E, t = _inputs()
    a, _ = net(X, E, t)
    b, _ = net(X, E, torch.ones_like(t))
    assert not torch.allclose(a, b)


def test_padding_slots_do_not_influence_real_slots():
    net = _net()
    X, E, t = _inputs(B=2, N=6)
    mask = torch.tensor([[1, 1, 1, 1, 0, 0], [1, 1, 1, 1, 1, 1]], dtype=torch.bool)
    out_x, out_e = net(X, E, t, mask)
    # Change the padding of sample 0 wildly: the real slots' outputs must not move.
    X2, E2 = X.clone(), E.clone()
    X2[0, 4:] = 100.0
    E2[0, 4:, :] = -50.0
    E2[0, :, 4:] = -50.0
    out_x2, out_e2 = net(X2, E2, t, mask)
    assert torch.allclose(out_x[0, :4], out_x2[0, :4], atol=1e-5)
    assert torch.allclose(out_e[0, :4, :4], out_e2[0, :4, :4], atol=1e-5)
    assert torch.all(out_x2[0, 4:] == 0)
    assert torch.all(out_e2[0, 4:] == 0) and torch.all(out_e2[0, :, 4:] == 0)
    # The masked 4-slot graph equals the same graph without padding slots.
    small_x, small_e = net(X[:1, :4], E[:1, :4, :4], t[:1])
    assert torch.allclose(small_x[0], out_x[0, :4], atol=1e-5)
    assert torch.allclose(small_e[0], out_e[0, :4, :4], atol=1e-5)


def test_masked_stats_ignore_masked_entries():
    values = torch.tensor([[[1.0], [3.0], [1000.0]]])  # (1, 3, 1)
    mask = torch.tensor([[True, True, False]])
    stats = masked_stats(values, mask)  # [mean, min, max, std]
    assert torch.allclose(stats, torch.tensor([[2.0, 1.0, 3.0, 1.0]]), atol=1e-3)


def test_gradients_reach_every_parameter():
    net = _net().train()
    X, E, t = _inputs()
    out_x, out_e = net(X, E, t)
    (out_x.square().mean() + out_e.square().mean()).backward()
    missing = [n for n, p in net.named_parameters() if p.grad is None or not p.grad.abs().sum()]
    # Only the last block's global update has no consumer (y is not an output).
    last = f"layers.{len(net.layers) - 1}."
    y_path = ("y_self", "x_to_y", "e_to_y", "y_out", "norm_y", "ffn_y")
    unexpected = [n for n in missing if not (n.startswith(last) and any(k in n for k in y_path))]
    assert not unexpected, unexpected
    assert missing, "the last block's y update should be the only unused path"


def test_narrow_attention_width_keeps_equivariance_and_symmetry():
    torch.manual_seed(0)
    cfg = GraphTransformerConfig(
        node_in=7, edge_in=3, node_out=5, edge_out=2, num_layers=2, dx=32, de=8, dy=16, heads=4,
        ffn_x=32, ffn_e=8, ffn_y=16, dropout=0.0, attn_dim=8,
    )  # fmt: skip
    net = GraphTransformer(cfg).eval()
    assert net.layers[0].q.out_features == 8
    X, E, t = _inputs()
    perm = torch.tensor([5, 3, 1, 0, 2, 4])
    out_x, out_e = net(X, E, t)
    px, pe = net(X[:, perm], E[:, perm][:, :, perm], t)
    assert torch.allclose(px, out_x[:, perm], atol=1e-5)
    assert torch.allclose(pe, out_e[:, perm][:, :, perm], atol=1e-5)
    assert torch.allclose(out_e, out_e.transpose(1, 2), atol=1e-6)
