"""Known-answer tests of the room-layer metrics (graph MMD, labels/edges, geometry)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sgpredict.metrics import geometry, graph, labels
from sgpredict.metrics.report import EvaluateOptions, evaluate_rooms
from sgpredict.schema import Connection, Room, SceneGraph

LABEL_CYCLE = ("living_room", "kitchen", "bedroom", "bathroom", "hallway", "study")


def square(x0: float, y0: float, w: float = 3.0, h: float = 3.0) -> list[tuple[float, float]]:
    return [(x0, y0), (x0 + w, y0), (x0 + w, y0 + h), (x0, y0 + h)]


def grid_scene(rows: int, cols: int, offset: int = 0, diagonal: bool = False) -> SceneGraph:
    """rows x cols touching 3 m rooms, labels cycling, 4-neighbours connected."""
    rooms, edges = [], []
    for r in range(rows):
        for c in range(cols):
            k = r * cols + c
            label = LABEL_CYCLE[(k + offset) % len(LABEL_CYCLE)]
            rooms.append(Room(id=f"R{k}", label=label, polygon=square(3.0 * c, 3.0 * r)))
            if c + 1 < cols:
                edges.append(Connection(source=f"R{k}", target=f"R{k + 1}"))
            if r + 1 < rows:
                edges.append(Connection(source=f"R{k}", target=f"R{k + cols}"))
            if diagonal and c + 1 < cols and r + 1 < rows:
                edges.append(Connection(source=f"R{k}", target=f"R{k + cols + 1}"))
    return SceneGraph(rooms=rooms, connections=edges)


def base_set() -> list[SceneGraph]:
    shapes = [(1, 3), (2, 2), (2, 3), (1, 4), (3, 2), (2, 4)]
    return [grid_scene(r, c, offset=i, diagonal=(i % 2 == 0)) for i, (r, c) in enumerate(shapes)]


def path_graph(n: int) -> np.ndarray:
    a = np.zeros((n, n), dtype=np.int64)
    for i in range(n - 1):
        a[i, i + 1] = a[i + 1, i] = 1
    return a


def complete_graph(n: int) -> np.ndarray:
    return np.ones((n, n), dtype=np.int64) - np.eye(n, dtype=np.int64)


def room_metrics(ref, gen) -> dict:
    _, metrics, _ = evaluate_rooms(ref, gen, EvaluateOptions(fid=False))
    return {k: v["value"] for k, v in metrics.items()}


# --- graph MMD ---------------------------------------------------------------------------------


def test_degree_mmd_by_hand_single_graphs():
    # P3 degrees (1, 2, 1) -> [0, 2/3, 1/3]; K3 degrees (2, 2, 2) -> [0, 0, 1]; TV = 2/3.
    k = math.exp(-((2 / 3) ** 2) / 2.0)
    assert graph.degree_mmd([path_graph(3)], [complete_graph(3)]) == pytest.approx(2 - 2 * k)


def test_degree_mmd_by_hand_sets_with_diagonal_terms():
    # X = {P3, K3}, Y = {K3}: mean Kxx = (2 + 2k) / 4, Kyy = 1, mean Kxy = (k + 1) / 2.
    k = math.exp(-((2 / 3) ** 2) / 2.0)
    value = graph.degree_mmd([path_graph(3), complete_graph(3)], [complete_graph(3)])
    assert value == pytest.approx((1 - k) / 2)


def test_degree_histograms_pad_to_common_length():
    # K4 has degree 3: P3's histogram must be padded to length 4 for both sets.
    k = math.exp(-(1.0**2) / 2.0)  # P3 [0, 2/3, 1/3, 0] vs K4 [0, 0, 0, 1]: TV = 1
    assert graph.degree_mmd([path_graph(3)], [complete_graph(4)]) == pytest.approx(2 - 2 * k)


def test_clustering_by_hand():
    # P3: every coefficient 0 (first bin); K3: every coefficient 1 (last bin); TV = 1.
    np.testing.assert_allclose(graph.clustering_coefficients(complete_graph(3)), [1, 1, 1])
    np.testing.assert_allclose(graph.clustering_coefficients(path_graph(3)), [0, 0, 0])
    value = graph.clustering_mmd([path_graph(3)], [complete_graph(3)])
    assert value == pytest.approx(2 - 2 * math.exp(-1 / (2 * 0.1**2)))
    # A triangle with a pendant node: coefficients (1, 1, 1/3, 0).
    a = complete_graph(3)
    a = np.pad(a, ((0, 1), (0, 1)))
    a[2, 3] = a[3, 2] = 1
    np.testing.assert_allclose(graph.clustering_coefficients(a), [1, 1, 1 / 3, 0])


def test_empty_graphs_are_left_out_and_empty_sets_are_nan():
    empty = np.zeros((0, 0), dtype=np.int64)
    assert graph.degree_mmd([empty, path_graph(3)], [path_graph(3)]) == pytest.approx(0.0)
    assert math.isnan(graph.degree_mmd([empty], [path_graph(3)]))


def test_adjacency_ignores_duplicates_and_reversed_edges():
    scene = grid_scene(1, 2)
    scene.connections.append(Connection(source="R1", target="R0"))
    np.testing.assert_array_equal(graph.adjacency(scene), [[0, 1], [1, 0]])


# --- labels and edges --------------------------------------------------------------------------


def test_kl_by_hand():
    p, q = np.array([3, 1]), np.array([1, 1])
    ps, qs = labels.smoothed(p), labels.smoothed(q)
    expected = float(np.sum(ps * np.log(ps / qs)))
    assert labels.kl_divergence(p, q) == pytest.approx(expected)
    assert expected == pytest.approx(0.75 * math.log(1.5) + 0.25 * math.log(0.5), rel=1e-4)
    assert labels.kl_divergence(p, p) == 0.0


def test_edge_matrix_by_hand():
    # One scene: living-kitchen connected, living-bedroom not, kitchen-bedroom connected.
    scene = SceneGraph(
        rooms=[
            Room(id="a", label="living_room", polygon=square(0, 0)),
            Room(id="b", label="kitchen", polygon=square(3, 0)),
            Room(id="c", label="bedroom", polygon=square(6, 0)),
            Room(id="d", label="bedroom", polygon=square(9, 0)),
        ],
        connections=[Connection(source="a", target="b"), Connection(source="b", target="c")],
    )
    from sgpredict.vocab import ROOM_INDEX as ix

    e = labels.edge_matrix([scene], "conditional")
    assert e[ix["living_room"], ix["kitchen"]] == 1.0
    assert e[ix["kitchen"], ix["bedroom"]] == 0.5  # b-c connected, b-d not
    assert e[ix["bedroom"], ix["kitchen"]] == 0.5  # symmetric
    assert e[ix["living_room"], ix["bedroom"]] == 0.0
    assert e[ix["bedroom"], ix["bedroom"]] == 0.0  # one pair (c, d), not connected
    assert np.allclose(e, e.T)
    # Against a scene with nothing connected: differences are 1 + 0.5 on the upper triangle.
    bare = scene.model_copy(update={"connections": []})
    l1, l2 = labels.edge_differences(e, labels.edge_matrix([bare], "conditional"))
    assert l1 == pytest.approx(1.5)
    assert l2 == pytest.approx(math.sqrt(1.0 + 0.25))
    # joint: two connections, one living-kitchen and one kitchen-bedroom
    j = labels.edge_matrix([scene])
    assert j[ix["living_room"], ix["kitchen"]] == 0.5 == j[ix["kitchen"], ix["living_room"]]
    assert j[ix["kitchen"], ix["bedroom"]] == 0.5
    assert np.triu(j).sum() == pytest.approx(1.0)
    other = scene.model_copy(update={"connections": scene.connections[:1]})
    l1, l2 = labels.edge_differences(j, labels.edge_matrix([other]))
    assert l1 == pytest.approx(1.0)  # |0.5 - 1| + |0.5 - 0|
    assert l2 == pytest.approx(math.sqrt(0.5))
    assert not labels.edge_matrix([bare]).any()


def test_room_count_histograms_share_support():
    h_ref, h_gen = labels.room_count_histograms([grid_scene(1, 2)], [grid_scene(2, 2)])
    assert list(h_ref) == [0, 0, 1, 0, 0] and list(h_gen) == [0, 0, 0, 0, 1]


# --- geometry ----------------------------------------------------------------------------------


def test_iou_and_gap_by_hand():
    # Two 2x2 squares overlapping in a 1x2 strip: IoU = 2 / 6; connected gap 0.
    # A third square 1 m away from the second, connected: gap 1.
    scene = SceneGraph(
        rooms=[
            Room(id="a", label="bedroom", polygon=square(0, 0, 2, 2)),
            Room(id="b", label="bedroom", polygon=square(1, 0, 2, 2)),
            Room(id="c", label="bedroom", polygon=square(4, 0, 2, 2)),
        ],
        connections=[Connection(source="a", target="b"), Connection(source="b", target="c")],
    )
    stats = geometry.geometry_stats([scene])
    assert stats.iou == pytest.approx((1 / 3 + 0 + 0) / 3)
    assert stats.dist_connected == pytest.approx(0.5)
    assert stats.dist_connected_centroid == pytest.approx((1.0 + 3.0) / 2)


def test_iou_averaged_per_scene_then_over_scenes():
    overlapping = SceneGraph(
        rooms=[
            Room(id="a", label="bedroom", polygon=square(0, 0, 2, 2)),
            Room(id="b", label="bedroom", polygon=square(0, 0, 2, 2)),
        ]
    )
    big = grid_scene(3, 3)  # 36 pairs, none overlapping
    stats = geometry.geometry_stats([overlapping, big, grid_scene(1, 1)])
    assert stats.scenes_with_pairs == 2
    assert stats.iou == pytest.approx(0.5)  # (1.0 + 0.0) / 2, not 1 / 37


# --- a set against itself, and constructed shifts ----------------------------------------------


def test_set_against_itself_is_zero():
    s = base_set()
    m = room_metrics(s, [x.model_copy(deep=True) for x in s])
    for key in ("degree_mmd", "clustering_mmd", "label_kl", "edge_l1", "edge_l2", "room_count_kl"):
        assert m[key] == 0.0, key


def scaled(scene: SceneGraph, factor: float) -> SceneGraph:
    out = scene.model_copy(deep=True)
    for room in out.rooms:
        pts = np.asarray(room.polygon)
        c = pts.mean(axis=0)
        room.polygon = [tuple(p) for p in (c + factor * (pts - c))]
    return out


def relabelled(scene: SceneGraph, swap: dict[str, str]) -> SceneGraph:
    out = scene.model_copy(deep=True)
    for room in out.rooms:
        room.label = swap.get(room.label, room.label)
    return out


def without_edges(scene: SceneGraph, keep_every: int = 2) -> SceneGraph:
    out = scene.model_copy(deep=True)
    out.connections = out.connections[::keep_every]
    return out


def test_scaling_rooms_raises_only_geometry():
    s = base_set()
    gen = [scaled(x, 1.25) for x in s]
    m = room_metrics(s, gen)
    g_ref = geometry.geometry_stats(s)
    assert g_ref.iou == 0.0 and m["iou"] > 0.01
    for key in ("degree_mmd", "clustering_mmd", "label_kl", "edge_l1", "edge_l2", "room_count_kl"):
        assert m[key] == 0.0, key
    # shrinking opens gaps between connected rooms instead
    plain = [grid_scene(2, 3)]  # no diagonal connections: every gap is 2 * 0.3 m
    m_small = room_metrics(plain, [scaled(x, 0.8) for x in plain])
    assert m_small["dist_connected"] == pytest.approx(0.6)
    assert m_small["iou"] == 0.0


def test_swapping_labels_raises_only_label_metrics():
    s = base_set()
    # Every kitchen becomes a bedroom: the label distribution and the edge matrix change.
    gen = [relabelled(x, {"kitchen": "bedroom"}) for x in s]
    m = room_metrics(s, gen)
    assert m["label_kl"] > 0.01 and m["edge_l1"] > 0.01 and m["edge_l2"] > 0.01
    for key in ("degree_mmd", "clustering_mmd", "room_count_kl", "iou", "dist_connected"):
        assert m[key] == 0.0, key


def test_dropping_edges_raises_only_graph_and_edge_metrics():
    s = base_set()
    gen = [without_edges(x) for x in s]
    m = room_metrics(s, gen)
    assert m["degree_mmd"] > 1e-3 and m["edge_l1"] > 0.01
    for key in ("label_kl", "room_count_kl", "iou"):
        assert m[key] == 0.0, key


def test_dropping_rooms_raises_room_count_kl():
    s = base_set()
    gen = [x.model_copy(deep=True) for x in s]
    for x in gen:
        x.rooms = x.rooms[:-1]
        kept = {r.id for r in x.rooms}
        x.connections = [c for c in x.connections if {c.source, c.target} <= kept]
    m = room_metrics(s, gen)
    assert m["room_count_kl"] > 0.1


def test_evaluate_scenes_scores_in_memory_scenes_as_the_file_would(tmp_path):
    from sgpredict.io.json import dumps_scene
    from sgpredict.metrics.report import evaluate, evaluate_scenes, table_values

    ref, gen = base_set(), [scaled(s, 1.3) for s in base_set()]
    ref_path, gen_path = tmp_path / "ref.jsonl", tmp_path / "gen.jsonl"
    ref_path.write_text("".join(dumps_scene(s, indent=None) for s in ref))
    gen_path.write_text("".join(dumps_scene(s, indent=None) for s in gen))
    from_file = table_values(evaluate(ref_path, gen_path))
    in_memory = table_values(evaluate_scenes(ref_path, gen))
    assert in_memory == pytest.approx(from_file, nan_ok=True)
    assert in_memory != pytest.approx(table_values(evaluate_scenes(ref_path, ref)), nan_ok=True)
