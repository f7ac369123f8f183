"""Renders: pixel-exact determinism, golden image, styles, stdin/stdout and folders."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from PIL import Image

from sgpredict.io.json import load_scene, parse_scene
from sgpredict.render import render_png
from sgpredict.render.layout import render_layout
from sgpredict.vocab import ROOM_COLOURS

from .conftest import EXAMPLES, REPO, run_cli

GOLDEN = REPO / "tests" / "golden" / "tiny_layout.png"


def pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def test_layout_is_byte_identical_across_runs(tiny_scene_dict):
    scene = parse_scene(json.dumps(tiny_scene_dict))
    assert render_png(scene, "layout") == render_png(scene, "layout")


def test_layout_matches_golden_image(tiny_scene_dict):
    scene = parse_scene(json.dumps(tiny_scene_dict))
    got = pixels(render_png(scene, "layout"))
    want = np.asarray(Image.open(GOLDEN).convert("RGB"))
    assert got.shape == (256, 256, 3)
    assert np.array_equal(got, want)


def test_layout_geometry_and_colours(tiny_scene_dict):
    """6 m x 3 m of rooms centred in 12 m at 256 px: 128 x 64 px, colours by category."""
    scene = parse_scene(json.dumps(tiny_scene_dict))
    img = np.asarray(render_layout(scene))
    non_white = np.argwhere((img != 255).any(axis=2))
    (r0, c0), (r1, c1) = non_white.min(axis=0), non_white.max(axis=0)
    assert (c1 - c0 + 1) in (128, 129) and (r1 - r0 + 1) in (64, 65)
    # Living room on the left (x 0..4 m), kitchen on the right (x 4..6 m).
    assert tuple(img[128, 80]) == ROOM_COLOURS["living_room"]
    assert tuple(img[128, 180]) == ROOM_COLOURS["kitchen"]
    assert tuple(img[10, 10]) == (255, 255, 255)
    colours = {tuple(c) for c in img.reshape(-1, 3)}
    assert colours <= {(255, 255, 255), ROOM_COLOURS["living_room"], ROOM_COLOURS["kitchen"]}


def test_overlay_draws_observed_outline_in_black():
    scene = load_scene(EXAMPLES / "apartment_partial.json")
    img = pixels(render_png(scene, "overlay"))
    black = (img == 0).all(axis=2)
    assert black.sum() > 100
    layout = pixels(render_png(scene, "layout"))
    assert not (layout == 0).all(axis=2).any()  # layout has no lines


@pytest.mark.parametrize("style", ["graph", "layered"])
def test_figure_styles_produce_images(style):
    scene = load_scene(EXAMPLES / "apartment_full.json")
    img = pixels(render_png(scene, style, size=400))
    assert img.shape == (400, 400, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20  # a real drawing, not blank


def test_cli_stdin_to_stdout_png(tiny_scene_dict):
    data = json.dumps(tiny_scene_dict).encode()
    result = run_cli("render", "-", "-o", "-", stdin=data)
    assert result.returncode == 0, result.stderr
    assert result.stdout[:8] == b"\x89PNG\r\n\x1a\n"
    assert np.array_equal(pixels(result.stdout), np.asarray(Image.open(GOLDEN).convert("RGB")))


def test_cli_renders_a_folder(tmp_path):
    out = tmp_path / "pngs"
    result = run_cli("render", str(EXAMPLES), "-o", str(out), "--style", "overlay")
    assert result.returncode == 0, result.stderr
    names = sorted(p.name for p in out.glob("*.png"))
    assert names == ["apartment_full.png", "apartment_partial.png", "office_floor.png"]


def test_cli_bad_input_keeps_existing_output(tmp_path, tiny_scene_dict):
    out = tmp_path / "out.png"
    out.write_bytes(b"previous")
    bad = tmp_path / "bad.json"
    tiny_scene_dict["rooms"][0]["label"] = "kitchenette"
    bad.write_text(json.dumps(tiny_scene_dict))
    result = run_cli("render", str(bad), "-o", str(out))
    assert result.returncode == 2
    assert out.read_bytes() == b"previous"
    assert list(tmp_path.glob("*.tmp")) == []
    assert "Traceback" not in result.stderr.decode()


def test_cli_unknown_style_is_an_error(tmp_path):
    result = run_cli(
        "render",
        str(EXAMPLES / "office_floor.json"),
        "-o",
        str(tmp_path / "a.png"),
        "--style",
        "fancy",
    )
    assert result.returncode == 2
    assert "unknown style 'fancy'" in result.stderr.decode()


def test_every_command_help_has_an_example():
    result = run_cli("--help")
    assert result.returncode == 0
    text = result.stdout.decode()
    listing = text.split("Commands:", 1)[1].splitlines()
    commands = [line.split()[0] for line in listing if line.startswith("  ") and line.split()]
    assert "render" in commands and "validate" in commands
    for command in ("render", "validate", "schema"):
        help_text = run_cli(command, "--help").stdout.decode()
        assert "Example:" in help_text, command


def _one_object_scene(label: str, status: str):
    from sgpredict.schema import Room, SceneGraph, SceneObject

    room = Room(id="R0", label="bedroom", polygon=[(0, 0), (4, 0), (4, 4), (0, 4)])
    obj = SceneObject(
        id="O0", room="R0", label=label, position=(2, 2, 0.4), size=(1.5, 1.5, 0.8), status=status
    )
    return SceneGraph(rooms=[room], objects=[obj])


def test_object_categories_have_distinct_colours_and_a_legend():
    from sgpredict.render.figures import _object_legend, object_colour
    from sgpredict.vocab import OBJECT_LABELS

    colours = {object_colour(k) for k in OBJECT_LABELS}
    assert len(colours) == len(OBJECT_LABELS)
    scene = load_scene(EXAMPLES / "apartment_full.json")
    names = [h.get_label() for h in _object_legend(scene)]
    assert {o.label.replace("_", " ") for o in scene.objects} <= set(names)
    assert names[-2:] == ["observed object", "predicted object"]


@pytest.mark.parametrize("style", ["graph", "layered"])
def test_figures_show_object_category_and_status(style):
    from sgpredict.render.figures import object_colour

    bed = pixels(render_png(_one_object_scene("double_bed", "observed"), style, size=400))
    sofa = pixels(render_png(_one_object_scene("sofa", "observed"), style, size=400))
    guess = pixels(render_png(_one_object_scene("double_bed", "predicted"), style, size=400))
    assert not np.array_equal(bed, sofa) and not np.array_equal(bed, guess)

    def has(img, label):  # the category colour (alpha 0.9 over a pale floor) is drawn
        rgb = np.array(object_colour(label)) * 255
        return (np.abs(img.astype(float) - rgb).max(axis=2) < 30).sum() > 50

    assert has(bed, "double_bed") and has(sofa, "sofa")
    if style == "graph":  # hatching: dark pixels inside a predicted box only
        dark = lambda img: (img.max(axis=2) < 60).sum()  # noqa: E731
        assert dark(guess) > dark(bed)
