"""Best-of-K: count-neutral scores of generated candidate layouts and their calibration file;
the footprint-agreement and median-room-count choices of completion."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from sgpredict.errors import InputError
from sgpredict.rooms.candidates import (
    CandidateCalibration,
    build_calibration,
    candidate_scores,
    footprint_agreement_candidate,
    load_calibration,
    median_count_candidate,
)

SHA = "ab" * 32


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], dtype=np.float64)


def layout(rooms: int, ragged: float) -> list[np.ndarray]:
    """``rooms`` unit-height rooms in a row, every other one shifted up by ``ragged`` m."""
    return [box(i, (i % 2) * ragged, i + 1, 1 + (i % 2) * ragged) for i in range(rooms)]


def calibration() -> CandidateCalibration:
    rng = np.random.default_rng(0)
    # two-room layouts are compact (their shifts small), five-room ones ragged
    scenes = [layout(2, float(s)) for s in rng.uniform(0.0, 0.2, 50)]
    scenes += [layout(5, float(s)) for s in rng.uniform(0.3, 0.9, 50)]
    return build_calibration(scenes, SHA, candidates=4, made_by="test")


def test_rank_is_the_share_of_less_compact_samples_of_the_same_room_count():
    cal = calibration()
    assert sorted(cal.compactness) == [2, 5]
    assert cal.rank(2, 1.0) > 0.95 and cal.rank(2, 0.0) == 0.0
    assert cal.rank(5, 0.7) > cal.rank(5, 0.6)
    q5 = cal.compactness[5]
    assert cal.rank(5, q5[len(q5) // 2]) == pytest.approx(0.5, abs=0.05)
    assert cal.rank(6, 0.7) == cal.rank(5, 0.7)  # a count without quantiles: the nearest


def test_count_neutral_scores_prefer_the_best_for_its_room_count_not_the_smallest():
    cal = calibration()
    small_but_poor = layout(2, 0.19)  # compactness 0.84: poor for two rooms
    big_but_good = layout(5, 0.31)  # compactness ~0.83: good for five
    scores, comp, rule = candidate_scores([small_but_poor, big_but_good], cal)
    assert rule == "count_rank" and comp[0] > comp[1] and scores[1] > scores[0]
    # without a calibration only candidates of the first's room count compete
    scores, _, rule = candidate_scores([small_but_poor, big_but_good, layout(2, 0.0)], None)
    assert rule == "same_count" and scores[1] == -1.0 and scores[2] > scores[0]


def test_calibration_file_round_trip_and_clear_errors(tmp_path):
    cal = calibration()
    path = tmp_path / "rooms_candidates.json"
    path.write_text(cal.model_dump_json())
    back = load_calibration(path)
    assert back == cal and back.candidates == 4
    path.write_text(cal.model_dump_json().replace('"version":1', '"version":2'))
    with pytest.raises(InputError, match="not a candidate calibration: version"):
        load_calibration(path)
    bad = cal.model_dump()
    bad["compactness"] = {3: [0.9, 0.5]}
    path.write_text(CandidateCalibration.model_construct(**bad).model_dump_json())
    with pytest.raises(InputError, match="ascending"):
        load_calibration(path)
    with pytest.raises(InputError, match="cannot read"):
        load_calibration(tmp_path / "missing.json")
    with pytest.raises(InputError, match="calibration samples"):
        build_calibration([layout(2, 0.0)], SHA, candidates=4, made_by="test")


def test_median_count_candidate_keeps_the_first_sample_of_the_median_count():
    assert median_count_candidate([5]) == 0
    assert median_count_candidate([8, 6, 11]) == 0
    assert median_count_candidate([7, 8, 7]) == 0
    assert median_count_candidate([5, 8, 8]) == 1
    assert median_count_candidate([9, 4, 6, 7]) == 2  # lower median of an even count
    with pytest.raises(ValueError):
        median_count_candidate([])


def test_footprint_agreement_keeps_the_candidate_that_overlaps_the_reference_most():
    reference = shapely.box(0, 0, 10, 6)
    estimates = [
        shapely.box(0, 0, 4, 6),  # inside, a third of it: IoU 0.4
        shapely.box(-2, 0, 12, 6),  # covers it and more: IoU 60 / 84
        shapely.box(0, 0, 10, 6),  # the reference itself
        shapely.box(20, 20, 30, 26),  # elsewhere
    ]
    j, agreement = footprint_agreement_candidate(estimates, reference)
    assert j == 2
    assert agreement == pytest.approx([0.4, 60 / 84, 1.0, 0.0])
    # ties keep the first; an empty estimate agrees with nothing
    j, _ = footprint_agreement_candidate([shapely.box(0, 0, 5, 6)] * 2, reference)
    assert j == 0
    assert footprint_agreement_candidate([shapely.Polygon()], reference)[1] == [0.0]
    with pytest.raises(ValueError, match="no candidates"):
        footprint_agreement_candidate([], reference)
    # with room counts, a candidate more than one room from the median count never wins
    j, _ = footprint_agreement_candidate(estimates, reference, room_counts=[5, 6, 9, 6])
    assert j == 1
    j, _ = footprint_agreement_candidate(estimates, reference, room_counts=[5, 6, 7, 6])
    assert j == 2
