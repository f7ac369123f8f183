"""Decoded room graphs are connected: the most plausible missing connections are added."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from scipy.sparse.csgraph import connected_components, minimum_spanning_tree

from sgpredict.errors import InputError
from sgpredict.metrics.graph import adjacency
from sgpredict.rooms.cleanup import (
    GENERATION_JOIN_RULE,
    PRESETS,
    BeliefFilter,
    Clip,
    Connect,
    JoinGraph,
    replace,
    without,
)
from sgpredict.rooms.connectivity import (
    JOIN_RULES,
    connect_components,
    minimum_spanning_forest,
    spanning_forest,
    touching_pairs,
)
from sgpredict.rooms.encoding import EMPTY_LABEL
from sgpredict.rooms.predictor import RoomPredictor

from .box_codec import BoxCodec, box_points_to_polygon
from .test_rooms_model import tiny_model


def test_components_are_joined_through_their_hubs_by_the_fewest_edges():
    # a star 0-{1,2,3} and a pair 4-5: the new edge joins the hub 0 with 4 or 5
    scores = np.zeros((6, 6))
    scores[1, 4] = scores[4, 1] = 0.9  # believed, but between two leaves
    scores[0, 5] = scores[5, 0] = 0.2
    added = connect_components(6, [(0, 1), (0, 2), (0, 3), (4, 5)], scores)
    assert added == [(0, 5)]  # degree sum 3 + 1, then the better belief of (0, 4) / (0, 5)
    assert connect_components(3, [(0, 1), (1, 2)], np.ones((3, 3))) == []
    isolated = connect_components(3, [], np.zeros((3, 3)))
    assert len(isolated) == 2  # three singletons: two edges


def test_rooms_that_share_a_wall_come_before_higher_scores():
    geoms = [shapely.box(0, 0, 3, 3), shapely.box(3, 0, 6, 3), shapely.box(10, 0, 12, 2)]
    touching = touching_pairs(geoms, door_width=0.9)
    assert touching[0, 1] and not touching[0, 2] and not touching[1, 2]
    corner = touching_pairs([shapely.box(0, 0, 1, 1), shapely.box(1, 1, 2, 2)], 0.9)
    assert not corner[0, 1]  # a shared corner is no wall
    scores = np.zeros((4, 4))
    scores[0, 2] = scores[2, 0] = 0.9
    scores[0, 1] = scores[1, 0] = 0.1
    # 1-2 and 0-3 connected: joining pairs (0,1), (0,2), (3,1), (3,2) all have degree sum 2
    touching4 = np.zeros((4, 4), dtype=bool)
    touching4[:3, :3] = touching
    assert connect_components(4, [(1, 2), (0, 3)], scores, touching4) == [(0, 1)]
    assert connect_components(4, [(1, 2), (0, 3)], scores) == [(0, 2)]  # no walls: belief


def test_predictor_results_are_connected_only_with_the_option(monkeypatch):
    model = tiny_model("disc-label-disc-edge")
    pred = RoomPredictor(model, BoxCodec(4), to_polygon=box_points_to_polygon, default_steps=8)
    sample = model.sample

    def sparse_sample(*args, **kwargs):  # keep only the edges of slot 0: rooms fall apart
        out = sample(*args, **kwargs)
        out.edges[:, 1:, 1:] = 0
        return out

    monkeypatch.setattr(model, "sample", sparse_sample)

    def components(connect: bool) -> list[int]:
        pred.set_cleanup("generation" if connect else without("generation", Connect, JoinGraph))
        return [connected_components(adjacency(s))[0] for s in pred.generate(8, seed=5)
                if s.rooms]  # fmt: skip

    assert max(components(False)) > 1
    joined = components(True)
    assert joined and set(joined) == {1}


def test_edges_the_network_does_not_believe_in_are_dropped(monkeypatch):
    model = tiny_model("disc-label-disc-edge")
    pred = RoomPredictor(model, BoxCodec(4), to_polygon=box_points_to_polygon, default_steps=8)
    sample = model.sample

    def doubtful_sample(*args, **kwargs):  # every sampled edge believed at 0.3
        out = sample(*args, **kwargs)
        out.edge_scores[:] = 0.3
        return out

    monkeypatch.setattr(model, "sample", doubtful_sample)
    # no joining (with the cycle breaking the filter only steers compaction: test below)
    base = without("generation", Connect, JoinGraph)
    pred.set_cleanup(replace(base, BeliefFilter(min_belief=0.0)))
    kept = sum(len(s.connections) for s in pred.generate(4, seed=2))
    pred.set_cleanup(replace(base, BeliefFilter(min_belief=0.5)))
    dropped = sum(len(s.connections) for s in pred.generate(4, seed=2))
    assert kept > 0 and dropped == 0


def test_sample_output_edge_scores_are_symmetric_probabilities():
    for variant in ("disc-label-disc-edge", "cont-label-cont-edge"):
        out = tiny_model(variant).sample(2, steps=4, generator=None)
        s = out.edge_scores
        assert s.shape == out.edges.shape
        assert float(s.min()) >= 0.0 and float(s.max()) <= 1.0
        assert bool((s == s.transpose(1, 2)).all())


def test_presets_are_ordered_step_lists_and_raw_keeps_only_the_observed_space_free():
    # completion runs generation's steps after its closed-input step, with wall alignment and
    # the reference footprint's Confine before clipping and docking after it; the join rule
    # differs
    pred = RoomPredictor(tiny_model("disc-label-disc-edge"), BoxCodec(4),
                         to_polygon=box_points_to_polygon, default_steps=8)  # fmt: skip
    names = [s.name for s in pred.generation_steps]
    assert names == ["belief-filter", "separate", "connect", "compact", "separate", "clip",
                     "snap-walls", "fill-notches", "join-graph"]  # fmt: skip
    clip = names.index("clip")
    expected = ["closed-input", *names[:clip], "align", "confine", "clip", "dock"]
    expected += names[clip + 1 :]
    assert [s.name for s in pred.completion_steps] == expected
    pred.set_cleanup("raw")
    assert pred.completion_steps == pred.generation_steps == (Clip(each_other=False),)
    with pytest.raises(InputError, match="preset"):
        pred.set_cleanup("tidy")
    with pytest.raises(InputError, match="join rule"):
        JoinGraph(rule="nearest")


def test_forbidden_pairs_are_never_added():
    allowed = np.ones((3, 3), dtype=bool)
    allowed[0, 1] = allowed[1, 0] = False
    assert connect_components(2, [], np.ones((2, 2)), allowed=allowed[:2, :2]) == []
    assert connect_components(3, [], np.ones((3, 3)), allowed=allowed) == [(0, 2), (1, 2)]


def test_completion_never_connects_two_observed_rooms_the_input_left_apart(monkeypatch):
    from sgpredict.schema import Room, SceneGraph

    rooms = [  # two observed rooms sharing a wall, no connection between them
        Room(id="a", label="kitchen", polygon=[(0, 0), (4, 0), (4, 3), (0, 3)]),
        Room(id="b", label="bedroom", polygon=[(4, 0), (8, 0), (8, 3), (4, 3)]),
    ]
    model = tiny_model("disc-label-disc-edge")
    pred = RoomPredictor(model, BoxCodec(4), to_polygon=box_points_to_polygon, default_steps=8)
    sample = model.sample

    def edgeless_sample(*args, **kwargs):  # nothing sampled; the network "believes" in a-b
        out = sample(*args, **kwargs)
        out.edges[:] = 0
        out.edge_scores[:] = 0.0
        out.edge_scores[:, 0, 1] = out.edge_scores[:, 1, 0] = 1.0
        out.labels[:, :2] = 1  # two rooms (a generated scene's), whatever the network says
        out.labels[:, 2:] = EMPTY_LABEL  # no new rooms: a-b is the only way to join them
        return out

    monkeypatch.setattr(model, "sample", edgeless_sample)
    for out in pred.complete(SceneGraph(rooms=rooms), num_samples=2, seed=0):
        pairs = {frozenset((c.source, c.target)) for c in out.connections}
        assert frozenset(("a", "b")) not in pairs
    # a generated scene may join the same two rooms
    pred.set_cleanup(replace("generation", BeliefFilter(min_belief=0.0)))
    scene = pred.generate(1, seed=0)[0]
    assert len(scene.rooms) == 2 and len(scene.connections) == 1


def test_spanning_forest_drops_the_least_believed_edge_of_every_cycle():
    # a triangle 0-1-2 (0-2 least believed) and a separate edge 3-4
    edges = np.zeros((5, 5), dtype=int)
    for a, b in [(0, 1), (1, 2), (0, 2), (3, 4)]:
        edges[a, b] = edges[b, a] = 1
    scores = np.full((5, 5), 0.9)
    scores[0, 2] = scores[2, 0] = 0.4
    forest = spanning_forest(edges, scores)
    assert (forest == forest.T).all() and not forest[0, 2] and not forest[2, 0]
    assert forest[0, 1] and forest[1, 2] and forest[3, 4]
    assert connected_components(forest)[0] == connected_components(edges)[0] == 2
    scores[0, 1] = scores[1, 0] = 0.1  # now 0-1 is the weakest: it goes instead
    forest = spanning_forest(edges, scores)
    assert forest[0, 2] and not forest[0, 1]
    assert not spanning_forest(np.zeros((3, 3)), scores[:3, :3]).any()


def test_minimum_spanning_forest_is_scipys_ties_and_non_edges_included():
    rng = np.random.default_rng(5)
    for trial in range(300):
        n = int(rng.integers(1, 31))
        levels = rng.choice([1.0, 1.5, 2.0], size=(n, n)) if trial % 2 else rng.random((n, n))
        weight = np.where(rng.random((n, n)) < rng.uniform(0.05, 0.6), levels, 0.0)  # (n, n)
        special = rng.random((n, n))
        weight[special < 0.03] = np.nan  # no edge, for SciPy too
        weight[(special >= 0.03) & (special < 0.05)] = np.inf  # no edge either
        weight[(special >= 0.05) & (special < 0.07)] = -1.0  # negative: an edge
        if trial % 3 == 0:
            weight = np.triu(weight, 1)  # the way spanning_forest asks
        expected = minimum_spanning_tree(weight).toarray() != 0  # (n, n)
        assert np.array_equal(minimum_spanning_forest(weight), expected), trial
    with pytest.raises(ValueError, match="square"):
        minimum_spanning_forest(np.ones((2, 3)))


def test_spanning_forest_keeps_scipys_choice_among_equal_beliefs():
    rng = np.random.default_rng(9)
    for _ in range(200):
        n = int(rng.integers(2, 25))
        edges = rng.random((n, n)) < 0.3
        edges = edges | edges.T
        scores = rng.choice([0.2, 0.5, 0.9, 1.0, 1.3], size=(n, n))  # ties; 1.3 clips to 1
        scores[rng.random((n, n)) < 0.05] = np.nan  # no edge, as with SciPy
        e = np.triu(edges, 1)
        weight = np.where(e, 2.0 - np.clip(scores, 0.0, 1.0), 0.0)
        tree = minimum_spanning_tree(weight).toarray() > 0
        assert np.array_equal(spanning_forest(edges, scores), tree | tree.T)


def test_join_rules_order_walls_degrees_and_beliefs_differently():
    # pieces {0 - 1 - 2} (1 the hub) and {3}; 3 shares a wall with leaf 0 only, and the
    # network believes most in 2-3
    touching = np.zeros((4, 4), dtype=bool)
    touching[0, 3] = touching[3, 0] = True
    scores = np.zeros((4, 4))
    scores[2, 3] = scores[3, 2] = 0.9
    pairs = [(0, 1), (1, 2)]
    assert connect_components(4, pairs, scores, touching, rule="hubs") == [(1, 3)]
    assert connect_components(4, pairs, scores, touching, rule="wall-hubs") == [(0, 3)]
    assert connect_components(4, pairs, scores, touching, rule="belief") == [(2, 3)]
    assert set(JOIN_RULES) >= {"hubs", "wall-hubs", "wall-belief", "belief", "leaves"}
    with pytest.raises(ValueError, match="unknown join rule"):
        connect_components(4, pairs, scores, rule="nearest")


def test_generated_room_graphs_are_trees_with_cycle_breaking(monkeypatch):
    model = tiny_model("disc-label-disc-edge")
    pred = RoomPredictor(model, BoxCodec(4), to_polygon=box_points_to_polygon, default_steps=8)
    sample = model.sample

    def dense_sample(*args, **kwargs):  # every pair sampled connected: cycles everywhere
        out = sample(*args, **kwargs)
        out.labels[:, :5] = 1
        out.edges[:] = 1
        out.edge_scores[:] = 0.9
        return out

    monkeypatch.setattr(model, "sample", dense_sample)

    def graphs(break_cycles: bool) -> list[np.ndarray]:
        join = (
            JoinGraph(rule=GENERATION_JOIN_RULE, break_cycles=True) if break_cycles else JoinGraph()
        )
        pred.set_cleanup(replace("generation", join))
        return [adjacency(s) for s in pred.generate(3, seed=4) if len(s.rooms) > 2]

    for adj in graphs(True):
        n = len(adj)
        assert connected_components(adj)[0] == 1 and adj.sum() // 2 == n - 1  # a tree
    dense = graphs(False)
    assert dense and all(adj.sum() // 2 > len(adj) - 1 for adj in dense)  # cycles kept
    assert not any(isinstance(s, JoinGraph) for s in PRESETS["raw"])
