"""The generic training loop: learning, resume, budgets, configs and 2-process DDP."""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.multiprocessing as mp
from torch import nn

from sgpredict.errors import InputError
from sgpredict.train import LoopConfig, StrictModel, load_config, seed_everything, train_loop

ITEMS = [np.array([x, 3.0 * x - 0.5], dtype=np.float32) for x in np.linspace(-1, 1, 64)]


def collate(items: list, rng: np.random.Generator) -> dict[str, torch.Tensor]:
    a = torch.tensor(np.stack(items))  # (B, 2)
    return {"x": a[:, :1], "y": a[:, 1:]}


def loss_fn(model: nn.Module, batch: dict, generator: torch.Generator) -> torch.Tensor:
    return ((model(batch["x"]) - batch["y"]) ** 2).mean()


def _model() -> nn.Module:
    seed_everything(0)
    return nn.Sequential(nn.Linear(1, 8), nn.Tanh(), nn.Linear(8, 1))


def _cfg(**kw) -> LoopConfig:
    base = dict(steps=60, batch_size=8, lr=0.02, val_every=20, checkpoint_every=30, device="cpu")
    base.update(kw)
    return LoopConfig(**base)


def test_loop_learns_and_logs(tmp_path: Path) -> None:
    model = _model()
    res = train_loop(model, loss_fn, ITEMS, collate, _cfg(), tmp_path, val_items=ITEMS[:16],
                     show_progress=False)  # fmt: skip
    assert res.steps == 60 and res.val_loss is not None
    rows = [json.loads(x) for x in (tmp_path / "log.jsonl").read_text().splitlines()]
    vals = [r["val_loss"] for r in rows if "val_loss" in r]
    assert len(vals) == 3 and vals[-1] < vals[0]
    assert (tmp_path / "train_state.pt").is_file()


@pytest.mark.parametrize("ema_decay", [0.0, 0.9])
def test_resume_equals_uninterrupted_run(tmp_path: Path, ema_decay: float) -> None:
    full = _model()
    train_loop(full, loss_fn, ITEMS, collate, _cfg(ema_decay=ema_decay), tmp_path / "a",
               show_progress=False)  # fmt: skip
    part = _model()
    train_loop(part, loss_fn, ITEMS, collate, _cfg(steps=30, ema_decay=ema_decay),
               tmp_path / "b", show_progress=False)  # fmt: skip
    resumed = _model()
    train_loop(resumed, loss_fn, ITEMS, collate, _cfg(ema_decay=ema_decay), tmp_path / "b",
               resume=True, show_progress=False)  # fmt: skip
    for a, b in zip(full.state_dict().values(), resumed.state_dict().values(), strict=True):
        assert torch.allclose(a, b, atol=1e-6)


def test_resume_without_state_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="nothing to resume"):
        train_loop(_model(), loss_fn, ITEMS, collate, _cfg(), tmp_path, resume=True)


def test_step_decay_lr_and_time_budget(tmp_path: Path) -> None:
    from sgpredict.train.loop import lr_at

    cfg = _cfg(lr=1.0, lr_decay_every=10, lr_decay=0.5)
    assert lr_at(cfg, 0) == 1.0 and lr_at(cfg, 10) == 0.5 and lr_at(cfg, 25) == 0.25
    res = train_loop(_model(), loss_fn, ITEMS, collate, _cfg(steps=10**6, max_minutes=0.002),
                     tmp_path, show_progress=False)  # fmt: skip
    assert res.stopped_by_budget and 0 < res.steps < 10**6


class _Section(StrictModel):
    width: int = 4


class _Cfg(StrictModel):
    model: _Section = _Section()
    train: LoopConfig = LoopConfig()


def test_config_file_overrides_and_errors(tmp_path: Path) -> None:
    f = tmp_path / "c.toml"
    f.write_text("[model]\nwidth = 8\n[train]\nsteps = 5\n")
    cfg = load_config(f, _Cfg, ["train.lr=0.1", 'train.device="cpu"'])
    assert cfg.model.width == 8 and cfg.train.steps == 5 and cfg.train.lr == 0.1
    with pytest.raises(InputError, match="c.toml: model.wdth"):
        load_config(f, _Cfg, ["model.wdth=3"])  # typo: unknown keys are errors
    with pytest.raises(InputError, match="train.steps"):
        load_config(f, _Cfg, ["train.steps=0"])
    f.write_text("[model\n")
    with pytest.raises(InputError, match="invalid TOML"):
        load_config(f, _Cfg)
    with pytest.raises(InputError, match="not found"):
        load_config(tmp_path / "missing.toml", _Cfg)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ddp_worker(rank: int, world: int, port: int, out: str) -> None:
    os.environ.update(
        MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), WORLD_SIZE=str(world),
        RANK=str(rank), LOCAL_RANK=str(rank),
    )  # fmt: skip
    torch.manual_seed(100 + rank)  # different initial weights: DDP must sync them from rank 0
    model = nn.Sequential(nn.Linear(1, 8), nn.Tanh(), nn.Linear(8, 1))
    cfg = LoopConfig(steps=8, batch_size=8, lr=0.05, val_every=0, checkpoint_every=0,
                     device="cpu", num_threads=1)  # fmt: skip
    res = train_loop(model, loss_fn, ITEMS, collate, cfg, Path(out) / "run", show_progress=False)
    torch.save({"state": model.state_dict(), "world": res.world_size}, Path(out) / f"r{rank}.pt")


@pytest.mark.slow
def test_two_process_ddp_ends_with_identical_weights(tmp_path: Path) -> None:
    mp.spawn(_ddp_worker, args=(2, _free_port(), str(tmp_path)), nprocs=2, join=True)
    r0 = torch.load(tmp_path / "r0.pt", weights_only=True)
    r1 = torch.load(tmp_path / "r1.pt", weights_only=True)
    assert r0["world"] == 2 and r1["world"] == 2
    for a, b in zip(r0["state"].values(), r1["state"].values(), strict=True):
        assert torch.equal(a, b)
    seed_everything(100)  # rank 0's initial weights: training moved them
    init = nn.Sequential(nn.Linear(1, 8), nn.Tanh(), nn.Linear(8, 1)).state_dict()
    assert any(
        not torch.equal(a, b) for a, b in zip(init.values(), r0["state"].values(), strict=True)
    )
    assert (tmp_path / "run" / "train_state.pt").is_file()  # written by rank 0 only
