"""The EMA of the weights: its arithmetic, and the loop exporting and validating it (resuming
with it: tests/test_train_loop.py)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from sgpredict.errors import InputError
from sgpredict.train import LoopConfig, ShadowWeights, train_loop

from .test_train_loop import ITEMS, _model, collate, loss_fn


def _cfg(**kw) -> LoopConfig:
    base = dict(steps=60, batch_size=8, lr=0.02, val_every=20, checkpoint_every=30, device="cpu",
                ema_decay=0.9)  # fmt: skip
    base.update(kw)
    return LoopConfig(**base)


def test_shadow_weights_average_with_warm_up() -> None:
    model = nn.Linear(1, 1, bias=False)
    with torch.no_grad():
        model.weight.fill_(0.0)
    ema = ShadowWeights(model, decay=0.5)
    with torch.no_grad():
        model.weight.fill_(1.0)
    ema.update(model, step=1)  # decay min(0.5, 2/11) = 2/11
    assert ema.shadow["weight"].item() == pytest.approx(9 / 11)
    ema.update(model, step=100)  # decay 0.5
    assert ema.shadow["weight"].item() == pytest.approx(0.5 * 9 / 11 + 0.5)
    with ema.applied(model):
        assert model.weight.item() == pytest.approx(0.5 * 9 / 11 + 0.5)
    assert model.weight.item() == 1.0  # restored
    with pytest.raises(ValueError, match="decay"):
        ShadowWeights(model, decay=1.0)


def test_loop_exports_the_average_and_keeps_the_last_iterate(tmp_path) -> None:
    model = _model()
    res = train_loop(model, loss_fn, ITEMS, collate, _cfg(), tmp_path, val_items=ITEMS[:8],
                     show_progress=False)  # fmt: skip
    assert res.ema
    state = torch.load(tmp_path / "train_state.pt", weights_only=True)
    for k, v in model.state_dict().items():
        assert torch.equal(v, state["ema"][k])  # the model holds the average
    assert any(not torch.equal(state["model"][k], state["ema"][k]) for k in state["model"])
    # the reported validation loss is the average's (each validation batch is all 8 items)
    batch = collate(ITEMS[:8], np.random.default_rng(0))
    with torch.no_grad():
        expected = float(loss_fn(model, batch, torch.Generator()))
    assert res.val_loss == pytest.approx(expected, rel=1e-4)


def test_resume_with_ema_from_a_run_without_is_a_clear_error(tmp_path) -> None:
    train_loop(_model(), loss_fn, ITEMS, collate, _cfg(steps=10, ema_decay=0.0), tmp_path,
               show_progress=False)  # fmt: skip
    with pytest.raises(InputError, match="no EMA"):
        train_loop(_model(), loss_fn, ITEMS, collate, _cfg(), tmp_path, resume=True,
                   show_progress=False)  # fmt: skip
