"""`query`: beyond-the-frontier statistics, --include-observed, the planner grid, the heat map."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from PIL import Image

from sgpredict.io.json import dumps_scene
from sgpredict.query import heatmap_png, query
from sgpredict.schema import Room, SceneGraph, SceneObject

from .conftest import run_cli


def _square(x0, y0, x1, y1):
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def _sample(new_room_at: tuple[float, float], new_label: str) -> SceneGraph:
    """An observed living room with an observed sofa, a completed partial room (seen on its
    left half) and one new room with a predicted sofa at its centre."""
    nx, ny = new_room_at
    return SceneGraph(
        rooms=[
            Room(id="R0", label="living_room", polygon=_square(0, 0, 4, 4)),
            Room(
                id="R1",
                label="kitchen",
                polygon=_square(4, 0, 8, 4),
                status="predicted",
                observed_polygon=_square(4, 0, 6, 4),
            ),
            Room(
                id="P0",
                label=new_label,
                polygon=_square(nx, ny, nx + 4, ny + 4),
                status="predicted",
            ),
        ],
        objects=[
            SceneObject(id="O0", room="R0", label="sofa", position=(2, 2, 0.4), size=(1, 1, 0.8)),
            SceneObject(
                id="O1",
                room="P0",
                label="sofa",
                position=(nx + 2, ny + 2, 0.4),
                size=(1, 1, 0.8),
                status="predicted",
            ),
        ],
    )


@pytest.fixture
def samples() -> list[SceneGraph]:
    return [_sample((0, 4), "bedroom"), _sample((4, 4), "study")]


def _at(result, values, x, y):
    g = result.grid
    return values[int((g.y1 - y) / g.cell), int((x - g.x0) / g.cell)]


def test_default_counts_only_what_lies_beyond_the_frontier(samples):
    r = query(samples, object_label="sofa", cell=0.5)
    assert _at(r, r.object_probability, 2, 2) == 0.0  # the observed sofa tells nothing
    assert _at(r, r.object_probability, 2, 6) == 0.5  # predicted in one sample of two
    assert _at(r, r.object_probability, 6, 6) == 0.5
    assert _at(r, r.occupancy, 1, 1) == 0.0  # observed room
    assert _at(r, r.occupancy, 5, 1) == 0.0  # the seen part of the completed room
    assert _at(r, r.occupancy, 7, 1) == 1.0  # its predicted part, in both samples
    assert _at(r, r.occupancy, 2, 6) == 0.5  # the new room of one sample
    assert r.room_probability["bedroom"] == 0.5 and r.room_probability["study"] == 0.5
    assert r.room_probability["living_room"] == 0.0 and r.room_probability["kitchen"] == 0.0
    assert r.object_rooms == {"P0": 1.0}
    assert r.to_json()["object"]["most_likely_cell"]["probability"] == 0.5


def test_include_observed_adds_the_observed_rooms_and_objects(samples):
    r = query(samples, object_label="sofa", cell=0.5, include_observed=True)
    assert _at(r, r.object_probability, 2, 2) == 1.0
    assert _at(r, r.occupancy, 1, 1) == 1.0 and _at(r, r.occupancy, 5, 1) == 1.0
    assert r.room_probability["living_room"] == 1.0
    cell = r.to_json()["object"]["most_likely_cell"]
    assert cell["probability"] == 1.0 and (cell["x"], cell["y"]) == pytest.approx((2, 2), abs=0.5)


def test_no_predicted_object_gives_no_most_likely_cell(samples):
    for s in samples:
        s.objects = s.objects[:1]  # only the observed sofa
    report = query(samples, object_label="sofa").to_json()
    assert report["object"]["probability_any"] == 0.0
    assert report["object"]["most_likely_cell"] is None


def test_json_grid_for_a_planner(samples):
    r = query(samples, object_label="sofa", cell=0.5)
    grid = r.to_json()["grid"]
    values = np.asarray(grid["values"])
    assert list(values.shape) == grid["shape"] == [grid["height"], grid["width"]]
    assert grid["quantity"] == "object" and "predicted sofa" in grid["description"]
    assert grid["origin"] == {"x": grid["x_min"], "y": grid["y_max"], "corner": "top-left"}
    # the layout rule stated in the file finds the predicted sofa of the first sample
    row = int((grid["y_max"] - 6.0) / grid["cell_m"])
    col = int((2.0 - grid["x_min"]) / grid["cell_m"])
    assert values[row, col] == 0.5
    assert grid["x_max"] - grid["x_min"] == pytest.approx(grid["width"] * grid["cell_m"])
    occupancy = query(samples, cell=0.5).to_json()
    assert occupancy["grid"]["quantity"] == "occupancy"
    assert occupancy["query"] == {
        "object": None,
        "include_observed": False,
        "counts": "predicted rooms, predicted parts of completed rooms and predicted objects",
    }


def _png(data: bytes) -> np.ndarray:
    assert data[:4] == b"\x89PNG"
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)  # (H, W, 3)


def test_heat_map_draws_samples_observed_outline_and_colour_bar(samples):
    r = query(samples, object_label="sofa", cell=0.5)
    with_layouts = _png(heatmap_png(r, samples))
    bare = _png(heatmap_png(r, []))
    assert with_layouts.shape == (720, 900, 3)
    assert heatmap_png(r, samples) == heatmap_png(r, samples)  # same input, same bytes
    black = (with_layouts.sum(axis=2) < 60).sum() - (bare.sum(axis=2) < 60).sum()
    assert black > 500  # the bold observed outline
    grey = np.all(np.abs(with_layouts - with_layouts[..., :1]) < 8, axis=2)  # neutral pixels
    faint = grey & (with_layouts[..., 0] > 100) & (with_layouts[..., 0] < 235)
    assert faint.sum() > (grey & (bare[..., 0] > 100) & (bare[..., 0] < 235)).sum()
    # the colour bar: a column of the darkest red of the colour map on the right
    right = with_layouts[:, 780:]
    dark_red = (right[..., 0] > 110) & (right[..., 1] < 20) & (right[..., 2] < 50)
    assert dark_red.sum() > 100


def test_cli_query_json_grid_include_observed_and_png(tmp_path, samples):
    paths = []
    for i, s in enumerate(samples):
        p = tmp_path / f"out_{i:03d}.json"
        p.write_text(dumps_scene(s))
        paths.append(str(p))
    png = tmp_path / "heat.png"
    proc = run_cli("query", *paths, "--object", "sofa", "--cell", "0.5", "--json", "-o", str(png))
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["samples"] == 2 and report["query"]["include_observed"] is False
    assert np.asarray(report["grid"]["values"]).max() == 0.5
    assert _png(png.read_bytes()).shape == (720, 900, 3)
    proc = run_cli("query", *paths, "--object", "sofa", "--include-observed", "--json")
    assert json.loads(proc.stdout)["object"]["most_likely_cell"]["probability"] == 1.0
    proc = run_cli("query", "--help")
    assert b"--include-observed" in proc.stdout and b"Example:" in proc.stdout
