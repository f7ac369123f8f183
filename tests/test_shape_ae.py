"""Shape autoencoder: Chamfer, encoder properties, the ShapeCodec API, a tiny training run."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from sgpredict.checkpoints import load_checkpoint
from sgpredict.geometry.polygons import iou
from sgpredict.models.shape_ae import ShapeAEConfig, ShapeAutoencoder, chamfer_distance
from sgpredict.rooms.shape_codec import ShapeCodec, polygon_centre
from sgpredict.train.config import load_config
from sgpredict.train.shape_ae import ShapeAETrainConfig, make_collate, train_shape_ae

torch.set_num_threads(1)

TINY = ShapeAEConfig(
    latent_dim=4, num_output_points=32, point_widths=[8, 16], encoder_head=16,
    decoder_widths=[16],
)  # fmt: skip


def test_chamfer_zero_for_same_set_and_known_value() -> None:
    a = torch.rand(2, 10, 2)
    perm = a[:, torch.randperm(10)]
    assert torch.allclose(chamfer_distance(a, perm), torch.zeros(2), atol=1e-6)
    b = a + torch.tensor([0.3, 0.4])  # shifted by 0.5 m: squared 0.25 each way at most
    assert bool((chamfer_distance(a, b) <= 0.5 + 1e-6).all())
    one = torch.zeros(1, 1, 2)
    two = torch.tensor([[[3.0, 4.0]]])
    assert torch.allclose(chamfer_distance(one, two), torch.tensor([50.0]))
    assert torch.allclose(chamfer_distance(one, two, squared=False), torch.tensor([10.0]))


def test_chamfer_gradient_pulls_points_together() -> None:
    a = torch.zeros(1, 3, 2, requires_grad=True)
    b = torch.ones(1, 3, 2)
    chamfer_distance(a, b).sum().backward()
    assert bool((a.grad < 0).all())  # moving a towards b lowers the loss


def test_encoder_bounded_and_permutation_invariant() -> None:
    torch.manual_seed(0)
    model = ShapeAutoencoder(TINY)
    pts = torch.randn(3, 20, 2) * 10.0
    with torch.no_grad():
        codes = model.encode(pts)
        assert codes.shape == (3, 4) and float(codes.abs().max()) <= 1.0
        assert torch.allclose(model.encode(pts[:, torch.randperm(20)]), codes, atol=1e-6)
        assert model.decode(codes).shape == (3, 32, 2)


def _square(cx: float, cy: float, half: float) -> np.ndarray:
    return np.array([[cx - half, cy - half], [cx + half, cy - half], [cx + half, cy + half],
                     [cx - half, cy + half]])  # fmt: skip


def test_codec_round_trip_with_a_fixed_decoder(tmp_path: Path) -> None:
    """A decoder that always outputs the 2 m square: decode_polygons must add each centre."""
    from sgpredict.checkpoints import save_checkpoint
    from sgpredict.geometry.sampling import sample_boundary

    cfg = ShapeAEConfig(latent_dim=4, num_output_points=64, point_widths=[8], encoder_head=8,
                        decoder_widths=[8])  # fmt: skip
    model = ShapeAutoencoder(cfg)
    last = model.decoder.mlp[-1]
    with torch.no_grad():
        last.weight.zero_()
        square = sample_boundary(_square(0, 0, 1.0), 64) / cfg.scale  # (64, 2)
        last.bias.copy_(torch.as_tensor(square.reshape(-1), dtype=torch.float32))
    path = tmp_path / "ae.pt"
    save_checkpoint(path, model.state_dict(), {"kind": "shape_ae", "model": cfg.to_dict(),
                                               "num_input_points": 32}, {})  # fmt: skip
    codec = ShapeCodec.from_checkpoint(path)
    assert codec.latent_dim == 4 and codec.num_input_points == 32
    polys = [_square(5, -2, 1.0), _square(-3, 7, 2.0)]
    codes, centres = codec.encode_polygons(polys)
    assert codes.shape == (2, 4) and torch.allclose(centres, torch.tensor([[5.0, -2], [-3, 7]]))
    pts = codec.decode(codes)
    assert pts.shape == (2, 64, 2) and float(pts.abs().max()) <= 1.0 + 1e-5  # room-centred
    out = codec.decode_polygons(codes, centres)
    assert out[0] is not None and iou(out[0], polys[0]) > 0.97
    assert out[1] is not None and iou(out[1], _square(-3, 7, 1.0)) > 0.97
    _, zero = codec.encode_polygons(polys, centred=True)
    assert torch.equal(zero, torch.zeros(2, 2))


def test_codec_rejects_other_checkpoints(tmp_path: Path) -> None:
    from sgpredict.checkpoints import save_checkpoint
    from sgpredict.errors import InputError

    path = tmp_path / "x.pt"
    save_checkpoint(path, {"w": torch.zeros(1)}, {"kind": "rooms"}, {})
    with pytest.raises(InputError, match="not a shape autoencoder"):
        ShapeCodec.from_checkpoint(path)


def test_polygon_centre_is_area_centroid() -> None:
    ell = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)
    assert np.allclose(polygon_centre(ell), [5 / 6, 5 / 6])


def test_collate_rotations_keep_points_on_the_boundary() -> None:
    cfg = load_config(None, ShapeAETrainConfig, ["data.num_input_points=16"])
    collate = make_collate(cfg.data)
    rect = np.array([[-2.0, -1.0], [2.0, -1.0], [2.0, 1.0], [-2.0, 1.0]])
    batch = collate([rect] * 64, np.random.default_rng(0))
    pts = batch["points"].numpy()  # (64, 16, 2)
    assert pts.shape == (64, 16, 2)
    # each cloud lies on the rectangle or on its 90-degree rotation
    wide = np.isclose(np.abs(pts[..., 0]).max(1), 2.0) & np.isclose(np.abs(pts[..., 1]).max(1), 1)
    tall = np.isclose(np.abs(pts[..., 0]).max(1), 1.0) & np.isclose(np.abs(pts[..., 1]).max(1), 2)
    assert bool((wide | tall).all()) and wide.any() and tall.any()


def _tiny_dataset(folder: Path) -> None:
    rng = np.random.default_rng(0)
    folder.mkdir()
    for split, n in (("train", 12), ("val", 4)):
        lines = []
        for i in range(n):
            rooms = []
            for j in range(3):
                w, h = rng.uniform(1.5, 5.0, size=2)
                x, y = rng.uniform(-5, 5, size=2)
                poly = [[x, y], [x + w, y], [x + w, y + h], [x, y + h]]
                rooms.append({"id": f"R{j}", "label": "bedroom", "polygon": poly})
            lines.append(json.dumps({"rooms": rooms, "id": f"{split}{i}"}))
        (folder / f"{split}.jsonl").write_text("\n".join(lines) + "\n")


def test_tiny_training_run_improves_and_exports(tmp_path: Path) -> None:
    data = tmp_path / "data"
    _tiny_dataset(data)
    sets = ["model.latent_dim=4", "model.num_output_points=32", "model.point_widths=[16,32]",
            "model.encoder_head=32", "model.decoder_widths=[32]", "data.num_input_points=32",
            "data.num_target_points=32", "train.steps=60", "train.batch_size=16",
            "train.lr=3e-3", "train.val_every=30", "train.log_every=10",
            "train.checkpoint_every=30", 'train.device="cpu"']  # fmt: skip
    cfg = load_config(None, ShapeAETrainConfig, sets)
    summary = train_shape_ae(data, tmp_path / "out", cfg, show_progress=False)
    rows = [json.loads(x) for x in (tmp_path / "out" / "log.jsonl").read_text().splitlines()]
    losses = [r["loss"] for r in rows if "loss" in r]
    assert summary["steps"] == 60 and losses[-1] < losses[0]
    ck = load_checkpoint(tmp_path / "out" / "model.pt", expected_sha256=summary["sha256"])
    assert ck.meta["steps"] == 60 and ck.config["kind"] == "shape_ae"
    codec = ShapeCodec.from_checkpoint(tmp_path / "out" / "model.pt")
    codes, _ = codec.encode_polygons([_square(0, 0, 1.5)])
    assert codes.shape == (1, 4)


def test_cli_bad_input_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    from sgpredict.cli import main

    argv = ["sgpredict", "train", "shape-ae", "--data", str(tmp_path / "nope"), "--out",
            str(tmp_path / "o"), "--set", "train.stepz=3"]  # fmt: skip
    monkeypatch.setattr(sys, "argv", argv)
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.strip().startswith("error:") and "train.stepz" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    monkeypatch.setattr(sys, "argv", argv[:-2])  # valid config, missing data folder
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 2 and "no such folder" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
