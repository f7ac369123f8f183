"""best_translation: where a room covers the most free space and the least of other rooms."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from sgpredict.geometry.placement import best_translation


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


def test_a_room_that_fits_moves_by_the_shortest_shift_that_puts_it_all_inside():
    free = shapely.box(6, 0, 10, 8)
    shift, covered = best_translation(box(20, 0, 23, 2), free)
    assert covered == pytest.approx(1.0)
    assert shift == pytest.approx([-13.0, 0.0], abs=0.11)  # x 7..10: the nearest full fit
    shift, covered = best_translation(box(7, 1, 9, 3), free)  # already inside: stays
    assert shift == pytest.approx([0.0, 0.0], abs=0.11) and covered == pytest.approx(1.0)


def test_a_room_too_big_for_the_free_space_covers_the_most_and_avoids_other_rooms():
    other = shapely.box(0, 0, 4, 4)
    free = shapely.box(-0.5, -0.5, 6.5, 4.5).difference(other)  # a 2.5 m strip right of it
    shift, covered = best_translation(box(20, 0, 24, 4), free)  # over the other room: fine
    assert covered == pytest.approx(10.75 / 16, abs=0.02)  # the strip and a corner below
    shift, covered = best_translation(box(20, 0, 24, 4), free, avoid=other)
    moved = shapely.affinity.translate(shapely.box(20, 0, 24, 4), *shift)
    assert moved.intersection(other).area == pytest.approx(0.0, abs=0.2)
    assert covered == pytest.approx(2.5 * 4 / 16, abs=0.05)


def test_nothing_free_gives_no_move():
    shift, covered = best_translation(box(0, 0, 2, 2), shapely.Polygon())
    assert covered == 0.0 and np.array_equal(shift, [0.0, 0.0])
