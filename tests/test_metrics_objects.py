"""Object-layer metrics and the per-room object render."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from sgpredict.metrics import objects as om
from sgpredict.metrics.report import EvaluateOptions
from sgpredict.objects.placement import RAW_METADATA_KEY, raw_record
from sgpredict.render.room_objects import footprint, render_room_objects
from sgpredict.schema import Room, SceneGraph, SceneObject
from sgpredict.vocab import OBJECT_COLOURS
from tests.test_metrics_rooms import square


def obj(i, room, label, x, y, z=0.5, sx=1.0, sy=1.0, sz=1.0, yaw=0.0) -> SceneObject:
    return SceneObject(
        id=f"O{i}", room=room, label=label, position=(x, y, z), size=(sx, sy, sz), yaw=yaw
    )


def furnished(k: int) -> SceneGraph:
    """A bedroom (4x4) and a living room (5x4) with a few objects; k varies the counts."""
    rooms = [
        Room(id="A", label="bedroom", polygon=square(0, 0, 4, 4)),
        Room(id="B", label="living_room", polygon=square(4, 0, 5, 4)),
    ]
    objs = [
        obj(0, "A", "double_bed", 2.0, 1.2, sx=1.6, sy=2.0),
        obj(1, "A", "nightstand", 0.5, 0.4, sx=0.5, sy=0.4),
        obj(2, "B", "sofa", 6.5, 0.6, sx=2.2, sy=0.9),
        obj(3, "B", "coffee_table", 6.5, 2.0, sx=1.0, sy=0.6),
    ]
    objs += [obj(10 + j, "B", "armchair", 5.0 + j, 3.3, sx=0.7, sy=0.7) for j in range(k % 3)]
    return SceneGraph(rooms=rooms, objects=objs)


def obj_metrics(ref, gen) -> dict:
    _, metrics, _ = om.evaluate_objects(ref, gen, EvaluateOptions(fid=False))
    return metrics


def test_box_iou_3d_by_hand():
    a = obj(0, "A", "cabinet", 0.0, 0.0, sx=2, sy=2, sz=1)
    b = obj(1, "A", "cabinet", 1.0, 0.0, sx=2, sy=2, sz=1)
    assert om.box_iou_3d(a, b) == pytest.approx(2.0 / 6.0)
    lamp = obj(2, "A", "ceiling_lamp", 0.0, 0.0, z=2.5, sx=2, sy=2, sz=0.3)
    assert om.box_iou_3d(a, lamp) == 0.0  # no vertical overlap
    turned = obj(3, "A", "cabinet", 0.0, 0.0, sx=2, sy=2, sz=1, yaw=np.pi / 4)
    # square turned 45 degrees about the same centre: octagon intersection
    inter = 4.0 * (2.0 * np.sqrt(2.0) - 2.0)  # area of the regular octagon, side 2(sqrt2-1)
    assert om.box_iou_3d(a, turned) == pytest.approx(inter / (8.0 - inter), rel=1e-6)


def test_footprint_rotation():
    o = obj(0, "A", "desk", 1.0, 2.0, sx=2.0, sy=1.0, yaw=np.pi / 2)
    pts = footprint(o)
    np.testing.assert_allclose(pts.min(axis=0), [0.5, 1.0], atol=1e-12)
    np.testing.assert_allclose(pts.max(axis=0), [1.5, 3.0], atol=1e-12)


def test_set_against_itself_and_single_set_stats():
    ref = [furnished(k) for k in range(4)]
    m = obj_metrics(ref, [s.model_copy(deep=True) for s in ref])
    assert m["category_kl"]["value"] == 0.0 and m["objects_per_room_kl"]["value"] == 0.0
    # 4 + k % 3 objects over 2 rooms: k = 0..3 gives (4 + 5 + 6 + 4) / 8
    assert m["objects_per_room"]["value"] == pytest.approx(19 / 8)
    assert m["outside_share"]["value"] == 0.0
    assert m["object_iou"]["value"] == 0.0
    assert set(m["category_kl"]["per_room_category"]) == {"bedroom", "living_room"}


def test_shifts_raise_the_right_object_metrics():
    ref = [furnished(k) for k in range(4)]
    # relabel every sofa as a bookshelf: only the living-room category KL changes
    swapped = []
    for s in ref:
        s = s.model_copy(deep=True)
        for o in s.objects:
            if o.label == "sofa":
                o.label = "bookshelf"
        swapped.append(s)
    m = obj_metrics(ref, swapped)
    per = m["category_kl"]["per_room_category"]
    assert per["bedroom"] == 0.0 and per["living_room"] > 0.05
    assert m["objects_per_room_kl"]["value"] == 0.0
    # push the bed half out of the room and onto the nightstand
    moved = []
    for s in ref:
        s = s.model_copy(deep=True)
        s.objects[0].position = (0.5, 0.4, 0.5)
        moved.append(s)
    m = obj_metrics(ref, moved)
    assert m["outside_share"]["value"] > 0.0 and m["outside_share"]["reference_value"] == 0.0
    assert m["object_iou"]["value"] > 0.0
    # remove all armchairs: fewer objects per room, count KL up
    fewer = []
    for s in ref:
        s = s.model_copy(deep=True)
        s.objects = [o for o in s.objects if o.label != "armchair"]
        fewer.append(s)
    m = obj_metrics(ref, fewer)
    assert m["objects_per_room"]["value"] == pytest.approx(2.0)
    assert m["objects_per_room_kl"]["value"] > 0.01


def test_room_objects_render_is_deterministic_and_coloured():
    s = furnished(1)
    a = render_room_objects(s, "B")
    b = render_room_objects(s.model_copy(deep=True), "B")
    assert a.tobytes() == b.tobytes() and a.size == (256, 256)
    # the sofa at (6.5, 0.6): room B's box centre is (6.5, 2.0); 32 px per metre
    px = a.getpixel((128, 128 + int(round(1.4 * 32))))
    assert px == OBJECT_COLOURS["sofa"]
    assert a.getpixel((2, 2)) == (255, 255, 255)


def test_room_sampling_is_seeded():
    rooms = list(range(100))
    a = om.sample_rooms(rooms, 10, np.random.default_rng(5))
    b = om.sample_rooms(rooms, 10, np.random.default_rng(5))
    assert a == b and len(a) == 10 and a == sorted(a)
    assert om.sample_rooms(rooms[:5], 10, np.random.default_rng(5)) == rooms[:5]


def test_footprint_overlap_by_hand():
    a = shapely.Polygon(footprint(obj(0, "A", "cabinet", 0.0, 0.0, sx=2, sy=2)))
    b = shapely.Polygon(footprint(obj(1, "A", "cabinet", 1.0, 0.0, sx=2, sy=2)))
    small = shapely.Polygon(footprint(obj(2, "A", "cabinet", 0.2, 0.0, sx=1, sy=1)))
    assert om.footprint_overlap(a, b) == pytest.approx(0.5)  # 2 m^2 of 4 m^2
    assert om.footprint_overlap(a, small) == pytest.approx(1.0)  # inside: the smaller counts
    far = shapely.Polygon(footprint(obj(3, "A", "cabinet", 5.0, 0.0)))
    assert om.footprint_overlap(a, far) == 0.0


def test_object_overlap_metric_is_mean_over_pairs_then_rooms():
    ref = [furnished(0)]  # no overlapping pair
    gen = ref[0].model_copy(deep=True)
    # a lamp standing on the bed's footprint: 2D overlap 1.0 (3D IoU would not see it)
    gen.objects.append(obj(20, "A", "ceiling_lamp", 2.0, 1.2, z=2.5, sx=0.5, sy=0.5, sz=0.2))
    m = obj_metrics(ref, [gen])
    assert m["object_overlap"]["reference_value"] == 0.0
    # room A: pairs (bed, nightstand) 0, (bed, lamp) 1, (nightstand, lamp) 0 -> 1/3; room B: 0
    assert m["object_overlap"]["value"] == pytest.approx((1 / 3 + 0.0) / 2)
    assert m["object_iou"]["value"] == 0.0


def test_raw_share_uses_the_recorded_raw_poses_and_dropped_objects():
    ref = [furnished(0)]
    gen = ref[0].model_copy(deep=True)
    gen.objects[1] = gen.objects[1].model_copy(update={"status": "predicted"})
    gen.metadata[RAW_METADATA_KEY] = raw_record(
        {"O1": ((-0.2, 0.4, 0.5), 0.0)},  # the nightstand stood half through the wall
        [("B", "armchair", (9.2, 2.0, 0.5), (0.7, 0.7, 0.8), 0.0)],  # dropped: outside
    )
    m = obj_metrics(ref, [gen])
    assert m["outside_share"]["value"] == 0.0  # cleaned: all inside
    assert m["outside_share_raw"]["value"] == pytest.approx(2 / 5)
    assert m["outside_share_raw"]["scenes_with_raw_record"] == 1
    raw = om.raw_scene(gen)
    assert raw.objects[1].position == (-0.2, 0.4, 0.5) and len(raw.objects) == 5
    assert om.raw_scene(ref[0]) is ref[0]  # nothing recorded: unchanged


def test_objects_per_room_per_category_against_the_reference():
    ref = [furnished(0), furnished(0)]  # bedroom 2 objects, living room 2 objects
    gen = [furnished(0), furnished(2)]  # living room: 2 and 4 -> mean 3
    m = obj_metrics(ref, gen)
    per = m["objects_per_category_error"]["per_room_category"]
    assert per["bedroom"]["relative_error"] == 0.0
    assert per["living_room"]["reference"] == 2.0 and per["living_room"]["generated"] == 3.0
    assert per["living_room"]["relative_error"] == pytest.approx(0.5)
    assert m["objects_per_category_error"]["value"] == pytest.approx(0.5)
    assert m["objects_per_category_error"]["top_categories"] == ["bedroom", "living_room"]


def test_metric_modules_import_one_way():
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(om))
    imported = {
        node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module
    }
    assert "report" not in imported and not any(m.endswith(".report") for m in imported)


def test_predictor_records_raw_poses_of_what_the_clean_up_changed():
    import torch

    from sgpredict.objects.encoding import ObjectBounds
    from sgpredict.objects.model import ObjectLayoutDiffusion
    from sgpredict.objects.predictor import ObjectPredictor
    from sgpredict.objects.toy import toy_scenes
    from tests.test_objects_predictor import TINY

    torch.manual_seed(0)
    model = ObjectLayoutDiffusion(TINY)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.05 * torch.randn_like(p))
    pred = ObjectPredictor(model, ObjectBounds.fit(toy_scenes(4)))
    empty = [s.model_copy(update={"objects": []}, deep=True) for s in toy_scenes(3)]
    cleaned = pred.furnish_many(empty, seed=3)
    pred.fit_to_room = False
    raw = pred.furnish_many(empty, seed=3)
    assert any(RAW_METADATA_KEY in s.metadata for s in cleaned)  # an untrained model strays
    for c, r in zip(cleaned, raw, strict=True):
        assert RAW_METADATA_KEY not in r.metadata
        rebuilt = om.raw_scene(c)
        key = sorted((o.room, o.label, o.position, o.yaw) for o in rebuilt.objects)
        assert key == sorted((o.room, o.label, o.position, o.yaw) for o in r.objects)
