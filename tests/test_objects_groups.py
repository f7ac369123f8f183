"""Group step of the placement clean-up: dependent objects attached to their anchor."""

from __future__ import annotations

import pytest
import shapely

from experiments.objects_groups import group_pairs, group_settings
from sgpredict.schema import Room, SceneGraph, SceneObject

SQUARE = [(0, 0), (4, 0), (4, 4), (0, 4)]
BED = (1.6, 2.0, 1.0)
STAND = (0.5, 0.4, 0.5)


def grouped(room: Room, decoded: list, groups: dict, observed=()) -> list:
    """(raw, cleaned) pairs of ``decoded`` after the group step."""
    return group_pairs(shapely.Polygon(room.polygon), [(d, d) for d in decoded], groups, observed)


def _obj(i: int, label: str, x: float, y: float, size, status="observed") -> SceneObject:
    return SceneObject(
        id=f"O{i}", room="R0", label=label, position=(x, y, 0.4), size=size, status=status
    )


def _training_scene(bed_x: float) -> SceneGraph:
    """A bedroom whose bed stands with its back on the south wall, a nightstand 2 cm off each
    side, flush with the bed's head end; a wardrobe on the north wall."""
    side = 0.8 + 0.02 + 0.25
    return SceneGraph(
        rooms=[Room(id="R0", label="bedroom", polygon=SQUARE)],
        objects=[
            _obj(0, "double_bed", bed_x, 1.01, BED),
            _obj(1, "nightstand", bed_x - side, 0.21, STAND),
            _obj(2, "nightstand", bed_x + side, 0.21, STAND),
            _obj(3, "wardrobe", 2.0, 3.69, (1.2, 0.6, 2.0)),
        ],
    )


@pytest.fixture(scope="module")
def groups() -> dict:
    return group_settings([_training_scene(2.0), _training_scene(1.9)])


def test_relations_learned_from_training_rooms(groups):
    rel = groups["relations"]
    assert set(rel) == {"nightstand"}  # the wardrobe stands alone; the bed is the anchor
    assert rel["nightstand"]["anchor"] == "double_bed"
    spots = rel["nightstand"]["spots"]
    assert sorted(s["side"] for s in spots) == [0, 1]  # either side of the bed
    for s in spots:
        assert s["along"] == pytest.approx(-1.0)  # flush with the head end
        assert s["gap"] == pytest.approx(0.02, abs=1e-6) and s["quarter"] == 0


def test_stray_nightstand_ends_beside_the_bed(groups):
    room = Room(id="R0", label="bedroom", polygon=SQUARE)
    decoded = [
        ("double_bed", (2.0, 1.01, 0.5), BED, 0.0),
        ("nightstand", (3.5, 3.0, 0.25), STAND, 0.3),  # mid-room, turned
    ]
    out = grouped(room, decoded, groups)
    assert out[0][1][1] == decoded[0][1]  # the anchor stays
    _, position, _, yaw = out[1][1]
    assert position[:2] == (pytest.approx(3.07), pytest.approx(0.21))  # east side, head end
    assert yaw == pytest.approx(0.0)
    assert out[1][0] == decoded[1]  # the raw pose is kept
    plain = grouped(room, decoded, {"relations": {}})  # no relation: no move
    assert plain[1][1][1] == decoded[1][1]


def test_observed_objects_never_move_and_block_their_spot(groups):
    room = Room(id="R0", label="bedroom", polygon=SQUARE)
    observed = [
        _obj(0, "double_bed", 2.0, 1.01, BED),
        _obj(1, "nightstand", 3.07, 0.21, STAND),  # on the east spot
        _obj(2, "nightstand", 3.5, 3.2, STAND),  # a stray observed one
    ]
    before = [o.model_copy(deep=True) for o in observed]
    decoded = [("nightstand", (3.3, 2.0, 0.25), STAND, 0.0)]
    out = grouped(room, decoded, groups, observed)
    assert len(out) == 1  # only the predicted object comes back
    position = out[0][1][1]
    assert position[:2] == (pytest.approx(0.93), pytest.approx(0.21))  # the free west spot
    assert observed == before


def test_move_into_a_wall_or_onto_another_object_is_refused(groups):
    room = Room(id="R0", label="bedroom", polygon=SQUARE)
    decoded = [
        ("double_bed", (0.81, 1.01, 0.5), BED, 0.0),  # west spot inside the west wall
        ("wardrobe", (2.0, 0.31, 1.0), (0.6, 0.6, 2.0), 0.0),  # on the east spot
        ("nightstand", (2.5, 2.6, 0.25), STAND, 0.0),
    ]
    out = grouped(room, decoded, groups)
    assert [p[1] for _, p in out] == [d[1] for d in decoded]  # nothing moves
    free = grouped(room, [decoded[0], decoded[2]], groups)
    assert free[1][1][1][:2] == (pytest.approx(1.88), pytest.approx(0.21))  # east spot free


def test_apply_groups_moves_predicted_records_raw_and_keeps_observed(groups):
    from experiments.objects_groups import apply_groups
    from sgpredict.objects.placement import RAW_METADATA_KEY

    scene = SceneGraph(
        rooms=[Room(id="R0", label="bedroom", polygon=SQUARE)],
        objects=[
            _obj(0, "double_bed", 2.0, 1.01, BED),
            _obj(1, "nightstand", 3.5, 3.2, STAND),  # stray, observed
            _obj(2, "nightstand", 3.3, 2.0, STAND, status="predicted"),
        ],
    )
    out = apply_groups(scene, groups)
    obs, pred = out.objects[1], out.objects[2]
    assert obs == scene.objects[1]
    assert pred.position[:2] == (pytest.approx(3.07), pytest.approx(0.21))
    raw = out.metadata[RAW_METADATA_KEY]["moved"]
    assert list(raw) == ["O2"] and raw["O2"]["position"][:2] == [3.3, 2.0]
    assert scene.objects[2].position[:2] == (3.3, 2.0)  # the input is not changed
