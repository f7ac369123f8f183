"""Training the room model end to end on a tiny data set (bounding-box codec)."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from sgpredict.cli import app
from sgpredict.io.json import dumps_scene
from sgpredict.rooms.predictor import RoomPredictor
from sgpredict.rooms.train import RoomsTrainConfig, train_rooms
from sgpredict.train.config import load_config

from .box_codec import BoxCodec, box_points_to_polygon
from .test_rooms_encoding import small_scene

TINY = [
    "model.num_steps=20",
    "model.sampling_steps=5",
    "model.net.num_layers=1",
    "model.net.dx=16",
    "model.net.heads=2",
    "model.net.ffn_x=16",
    "model.net.dy=8",
    "model.net.ffn_y=8",
    "train.steps=4",
    "train.batch_size=4",
    "train.val_every=2",
    "train.val_batches=1",
    "train.checkpoint_every=2",
    "train.log_every=1",
    "train.max_minutes=5",
]


def _data(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    line = dumps_scene(small_scene(), indent=None) + "\n"
    (data / "train.jsonl").write_text(line * 6)
    (data / "val.jsonl").write_text(line * 2)
    return data


def test_train_rooms_writes_a_loadable_model_and_resumes(tmp_path):
    data = _data(tmp_path)
    cfg = load_config(None, RoomsTrainConfig, TINY + ['model.variant="disc-label-cont-edge"'])
    out = tmp_path / "run"
    summary = train_rooms(data, out, cfg, shape_ae=BoxCodec(4), show_progress=False)
    assert summary["steps"] == 4 and summary["variant"] == "disc-label-cont-edge"
    assert summary["train_scenes"] == 6 and summary["val_scenes"] == 2
    assert summary["val_loss"] is not None
    assert list(out.glob("room_codes_train_*.pt"))  # encoded once, cached
    pred = RoomPredictor.from_checkpoint(out / "model.pt", shape_ae=BoxCodec(4))
    assert pred.default_steps == 5 and pred.model.variant.name == "disc-label-cont-edge"
    pred.to_polygon = pred.union_polygon = box_points_to_polygon
    assert len(pred.generate(2, seed=0)) == 2
    # Resume to more steps from the saved state, using the cached codes.
    cfg2 = load_config(None, RoomsTrainConfig, TINY + ["train.steps=6"] + [
        'model.variant="disc-label-cont-edge"'])  # fmt: skip
    again = train_rooms(data, out, cfg2, shape_ae=BoxCodec(4), resume=True, show_progress=False)
    assert again["steps"] == 6
    rows = [json.loads(x) for x in (out / "log.jsonl").read_text().splitlines()]
    assert max(r["step"] for r in rows) == 6


def test_cli_rejects_unknown_variant(tmp_path):
    data = _data(tmp_path)
    result = CliRunner().invoke(
        app, ["train", "rooms", "--variant", "bogus", "--data", str(data), "--out", str(tmp_path)]
    )
    assert result.exit_code != 0
    assert "bogus" in str(result.exception) or "bogus" in result.output


def test_cli_reports_missing_data(tmp_path):
    result = CliRunner().invoke(
        app, ["train", "rooms", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]
    )
    assert result.exit_code != 0
