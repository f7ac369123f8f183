"""Layout guidance: the box energy's gradient step separates overlapping rooms."""

from __future__ import annotations

import pytest
import torch

from sgpredict.rooms.encoding import CENTRE_SCALE, symmetric_from_upper, upper_triangle
from sgpredict.rooms.guidance import LayoutGuidance
from sgpredict.rooms.model import GraphState, RoomDiffusion
from sgpredict.rooms.variants import get_variant

from .box_codec import BoxCodec

CODEC = BoxCodec(latent_dim=4)


def box_geometry(centres_m: list[tuple[float, float]], sizes_m: list[tuple[float, float]]):
    """(1, N, 6) geometry: centres in the model frame, BoxCodec codes of w x h metre boxes."""
    g = torch.zeros(1, len(centres_m), 6)
    for k, ((x, y), (w, h)) in enumerate(zip(centres_m, sizes_m, strict=True)):
        g[0, k, :2] = torch.tensor([x, y]) / CENTRE_SCALE
        g[0, k, 2:4] = torch.tensor([w, h]) / 6.0 - 1.0
    return g


def tiny_model() -> RoomDiffusion:
    """A small untrained room model over 5 slots (eval mode: no dropout)."""
    torch.manual_seed(0)
    net = {"num_layers": 1, "dx": 16, "de": 4, "dy": 8, "heads": 2}
    model = RoomDiffusion(get_variant("disc-label-disc-edge"), latent_dim=4, max_rooms=5,
                          num_steps=20, net=net)  # fmt: skip
    return model.eval()


def penetration(x0: torch.Tensor, i: int, j: int, size: float) -> float:
    """Overlap depth along x of two equal size-wide boxes on one row (m)."""
    gap = abs(float(x0[0, i, 0] - x0[0, j, 0])) * CENTRE_SCALE
    return max(0.0, size - gap)


def test_full_step_separates_two_overlapping_boxes_along_the_shallow_axis() -> None:
    # two 4 x 4 m rooms, 1 m apart in x (3 m penetration), 0.5 m in y (3.5 m): push along x
    x0 = box_geometry([(0.0, 0.0), (1.0, 0.5)], [(4.0, 4.0), (4.0, 4.0)])
    guide = LayoutGuidance(CODEC.decode, overlap=1.0)
    out = guide(x0, torch.ones(1, 2), torch.zeros(1, 1), step=0, num_steps=10)
    assert penetration(out, 0, 1, 4.0) == pytest.approx(0.0, abs=1e-4)
    # each room moved half the depth, only along x; y and the codes unchanged
    dx = (out[0, :, 0] - x0[0, :, 0]) * CENTRE_SCALE
    assert dx.tolist() == pytest.approx([-1.5, 1.5], abs=1e-4)
    assert torch.equal(out[..., 1], x0[..., 1])
    assert torch.equal(out[..., 2:], x0[..., 2:])


def test_partial_strength_empty_slots_and_inactive_steps() -> None:
    x0 = box_geometry([(0.0, 0.0), (1.0, 0.0), (0.5, 0.0)], [(4.0, 4.0)] * 3)
    half = LayoutGuidance(CODEC.decode, overlap=0.5)
    # slot 2 is (surely) empty: it neither moves nor pushes
    occupancy = torch.tensor([[1.0, 1.0, 0.0]])
    out = half(x0, occupancy, torch.zeros(1, 3), step=0, num_steps=10)
    assert penetration(out, 0, 1, 4.0) == pytest.approx(1.5, abs=1e-4)  # 3 m -> half left
    assert torch.equal(out[0, 2], x0[0, 2])
    late = LayoutGuidance(CODEC.decode, overlap=1.0, last_fraction=0.3)
    assert late.active(2, 10) and not late.active(3, 10)
    window = LayoutGuidance(CODEC.decode, overlap=1.0, last_fraction=0.5, free_fraction=0.2)
    assert [window.active(i, 10) for i in range(10)] == [False] * 2 + [True] * 3 + [False] * 5
    assert torch.equal(late(x0, occupancy, torch.zeros(1, 3), step=5, num_steps=10), x0)


def test_attraction_closes_the_gap_of_connected_rooms_only() -> None:
    # 4 m boxes 6 m apart (2 m gap): connected pair pulled together until the walls touch
    x0 = box_geometry([(0.0, 0.0), (6.0, 0.0)], [(4.0, 4.0)] * 2)
    guide = LayoutGuidance(CODEC.decode, overlap=1.0, attract=1.0)
    out = guide(x0, torch.ones(1, 2), torch.ones(1, 1), step=0, num_steps=10)
    gap = float(out[0, 1, 0] - out[0, 0, 0]) * CENTRE_SCALE - 4.0
    assert gap == pytest.approx(0.0, abs=1e-4)
    apart = guide(x0, torch.ones(1, 2), torch.zeros(1, 1), step=0, num_steps=10)
    assert torch.equal(apart, x0)


def test_invalid_settings_are_refused() -> None:
    with pytest.raises(ValueError):
        LayoutGuidance(CODEC.decode, overlap=1.5)
    with pytest.raises(ValueError):
        LayoutGuidance(CODEC.decode, iterations=0)
    with pytest.raises(ValueError):
        LayoutGuidance(CODEC.decode, last_fraction=0.3, free_fraction=0.5)


def test_guided_sampling_runs_and_changes_only_what_guidance_touches() -> None:
    model = tiny_model()
    plain = model.sample(3, steps=5, generator=torch.Generator().manual_seed(1))
    off = LayoutGuidance(CODEC.decode, overlap=1.0, last_fraction=0.0)
    same = model.sample(3, steps=5, generator=torch.Generator().manual_seed(1), guidance=off)
    assert torch.equal(plain.geometry, same.geometry)
    guided = model.sample(3, steps=5, generator=torch.Generator().manual_seed(1),
                          guidance=LayoutGuidance(CODEC.decode, overlap=1.0))  # fmt: skip
    assert guided.geometry.shape == plain.geometry.shape
    assert torch.isfinite(guided.geometry).all()
    assert not torch.equal(plain.geometry[..., :2], guided.geometry[..., :2])


def test_fixed_rooms_push_but_never_move() -> None:
    x0 = box_geometry([(0.0, 0.0), (1.0, 0.5)], [(4.0, 4.0), (4.0, 4.0)])
    guide = LayoutGuidance(CODEC.decode, overlap=1.0)
    fixed = torch.tensor([[True, False]])
    out = guide(x0, torch.ones(1, 2), torch.zeros(1, 1), step=0, num_steps=10, fixed=fixed)
    assert torch.equal(out[0, 0], x0[0, 0])
    assert penetration(out, 0, 1, 4.0) == pytest.approx(0.0, abs=1e-4)  # the free one moved 3 m
    both = guide(x0, torch.ones(1, 2), torch.zeros(1, 1), step=0, num_steps=10,
                 fixed=torch.ones(1, 2, dtype=torch.bool))  # fmt: skip
    assert torch.equal(both, x0)


def test_sampling_from_a_noised_clean_graph_runs_only_the_last_steps() -> None:
    model = tiny_model()
    prior = model.sample(2, steps=10, generator=torch.Generator().manual_seed(0))
    init = GraphState(prior.labels, prior.geometry, prior.edges[:, *upper_triangle(5)])
    calls = []
    model.net.register_forward_hook(lambda *_: calls.append(1))
    out = model.sample(2, steps=10, generator=torch.Generator().manual_seed(0), init=init,
                       init_step=3)  # fmt: skip
    assert len(calls) == 4  # respaced steps 3, 2, 1, 0
    assert out.geometry.shape == prior.geometry.shape
    with pytest.raises(ValueError, match="init_step"):
        model.sample(2, steps=10, init=init, init_step=10)


def test_contact_range_pulls_facing_rooms_without_a_connection() -> None:
    # 4 m boxes: B faces A across 0.5 m (pulled in), C is 3 m away (left alone)
    x0 = box_geometry([(0.0, 0.0), (4.5, 1.0), (-7.0, 0.0)], [(4.0, 4.0)] * 3)
    guide = LayoutGuidance(CODEC.decode, overlap=1.0, attract=1.0, contact_range=1.0)
    out = guide(x0, torch.ones(1, 3), torch.zeros(1, 3), step=0, num_steps=10)
    gap_ab = float(out[0, 1, 0] - out[0, 0, 0]) * CENTRE_SCALE - 4.0
    assert gap_ab == pytest.approx(0.0, abs=1e-4)
    assert float(out[0, 2, 0]) * CENTRE_SCALE == pytest.approx(-7.0 + 0.0, abs=1e-4)


def test_the_guided_step_follows_the_autograd_gradient_of_the_public_energy() -> None:
    """The step (closed-form gradient, pair weights computed once) equals steps on the
    autograd gradient of :meth:`energy`, which recomputes them."""
    torch.manual_seed(3)
    N = 7
    x0 = box_geometry([tuple(v) for v in torch.randn(N, 2).tolist()], [(3.0, 2.5)] * N)
    occupancy = torch.rand(1, N)
    beliefs = torch.rand(1, N * (N - 1) // 2)
    fixed = torch.tensor([[True, False, False, True, False, False, False]])
    guide = LayoutGuidance(CODEC.decode, overlap=1.0, attract=1.0, contact_range=1.0,
                           gravity=0.1, iterations=3)  # fmt: skip
    for fix in (None, fixed):
        lo, hi = guide.boxes(x0)
        belief = symmetric_from_upper(beliefs, N)
        c = x0[..., :2] * CENTRE_SCALE
        for _ in range(guide.iterations):
            for cohesion in (True, False):
                c = c.detach().requires_grad_(True)
                energy = guide.energy(c, lo, hi, occupancy, belief, fix, cohesion)
                (grad,) = torch.autograd.grad(energy, c)
                if fix is not None:
                    grad = grad.masked_fill(fix[..., None], 0.0)
                c = c - 0.5 * grad
        out = guide(x0, occupancy, beliefs, step=0, num_steps=10, fixed=fix)
        torch.testing.assert_close(out[..., :2], c.detach() / CENTRE_SCALE, atol=1e-6, rtol=0)
        assert not torch.equal(out[..., :2], x0[..., :2])  # it moved something


@pytest.mark.parametrize("cohesion", [False, True])
def test_closed_form_gradient_matches_autograd_on_random_layouts(cohesion: bool) -> None:
    """Random batches of boxes of random sizes, packed so that most pairs overlap or nearly
    touch: the closed-form gradient equals autograd's of the same energy."""
    torch.manual_seed(11)
    B, N = 3, 9
    guide = LayoutGuidance(CODEC.decode, overlap=0.7, attract=0.6, contact_range=1.0,
                           gravity=0.2)  # fmt: skip
    centres = 2.0 * torch.randn(B, N, 2, dtype=torch.float64)
    half = 0.5 + 2.0 * torch.rand(B, N, 2, dtype=torch.float64)
    lo, hi = -half, half
    occupancy = torch.rand(B, N, dtype=torch.float64)
    belief = symmetric_from_upper(torch.rand(B, N * (N - 1) // 2, dtype=torch.float64), N)
    fixed = torch.rand(B, N) < 0.3
    w, upper = guide.pair_weights(occupancy, fixed)
    c = centres.clone().requires_grad_(True)
    energy = guide._energy(c, lo, hi, occupancy, belief, w, upper, cohesion)
    (expected,) = torch.autograd.grad(energy, c)
    got = guide.gradient(centres, lo, hi, occupancy, belief, w, cohesion)
    assert float(expected.abs().max()) > 0.1  # the layout has forces to compare
    torch.testing.assert_close(got, expected, atol=1e-12, rtol=1e-9)


def test_region_field_is_signed_distance_with_an_outward_gradient() -> None:
    import shapely

    from sgpredict.rooms.guidance import RegionField

    field = RegionField.from_regions([shapely.box(0.0, 0.0, 10.0, 8.0), None])
    points = torch.tensor(
        [[[5.0, 4.0], [12.0, 4.0], [5.0, -3.0]], [[0.0, 0.0], [50.0, 9.0], [-9.0, 1.0]]]
    )
    dist, grad = field.sample(points)
    assert dist[0].tolist() == pytest.approx([-4.0, 2.0, 3.0], abs=0.05)
    assert grad[0, 1].tolist() == pytest.approx([1.0, 0.0], abs=0.05)  # outward: +x
    assert grad[0, 2].tolist() == pytest.approx([0.0, -1.0], abs=0.05)  # outward: -y
    # a row without a region is inside everywhere: nothing pulls there
    assert (dist[1] < 0).all() and torch.equal(grad[1], torch.zeros(3, 2))
    twice = field.repeat_each(2)
    assert twice.values.shape[0] == 4 and torch.equal(twice.values[1], field.values[0])


def test_region_term_pulls_boxes_into_the_region_and_leaves_held_rooms() -> None:
    import shapely

    from sgpredict.rooms.guidance import RegionField

    # region x in [0, 10]; two 2 x 2 m rooms whose boxes stick out 3 m on the right
    field = RegionField.from_regions([shapely.box(0.0, -5.0, 10.0, 5.0)])
    x0 = box_geometry([(12.0, 0.0), (12.0, 0.0)], [(2.0, 2.0), (2.0, 2.0)])
    guide = LayoutGuidance(CODEC.decode, overlap=0.0, inside=1.0, iterations=10)
    assert not guide.active(0, 10)  # no region yet: the term is off
    guide = guide.within(field)
    assert guide.pulls_inside and guide.active(0, 10)
    held = torch.tensor([[False, True]])
    fixed = torch.tensor([[True, True]])  # fixed rooms still move under the region term
    out = guide(x0, torch.ones(1, 2), torch.zeros(1, 1), 0, 10, fixed=fixed, held=held)
    x = out[0, :, 0] * CENTRE_SCALE
    assert float(x[0]) == pytest.approx(9.0, abs=0.1)  # right wall at the region's edge
    assert float(x[1]) == pytest.approx(12.0, abs=1e-5)  # held: never moved
    assert torch.equal(out[..., 1], x0[..., 1]) and torch.equal(out[..., 2:], x0[..., 2:])
    inside = box_geometry([(5.0, 0.0)], [(2.0, 2.0)])
    assert torch.equal(guide(inside, torch.ones(1, 1), torch.zeros(1, 0), 0, 10), inside)
    with pytest.raises(ValueError, match="inside"):
        LayoutGuidance(CODEC.decode, inside=1.5)
