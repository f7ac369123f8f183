"""Exponential moving average (EMA) of a network's weights.

Diffusion models are usually sampled from an average of their recent weights rather than the
last optimizer iterate (DDPM, improved DDPM, MiDiffusion all keep one): the last iterate jitters
with the step noise of Adam, the average does not. ``ShadowWeights`` keeps that average::

    ema = ShadowWeights(model, decay=0.999)
    ... opt.step(); ema.update(model, step)
    with ema.applied(model):      # evaluate / export the averaged weights
        ...

The effective decay warms up as min(decay, (1 + step) / (10 + step)), so the average is not
dominated by the random initial weights in a short run. Buffers (none in our networks, but
e.g. batch-norm statistics) are copied, not averaged.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch
from torch import Tensor, nn


class ShadowWeights:
    """The EMA of ``model``'s floating-point parameters (copies of buffers)."""

    def __init__(self, model: nn.Module, decay: float) -> None:
        if not 0.0 < decay < 1.0:
            raise ValueError(f"EMA decay must lie in (0, 1), got {decay}")
        self.decay = float(decay)
        self.shadow: dict[str, Tensor] = {
            k: v.detach().clone() for k, v in model.state_dict().items()
        }

    def decay_at(self, step: int) -> float:
        """The decay used after optimizer step ``step`` (1-based), with warm-up."""
        return min(self.decay, (1.0 + step) / (10.0 + step))

    @torch.no_grad()
    def update(self, model: nn.Module, step: int) -> None:
        d = self.decay_at(step)
        for k, v in model.state_dict().items():
            s = self.shadow[k]
            if v.dtype.is_floating_point:
                s.mul_(d).add_(v.detach(), alpha=1.0 - d)
            else:
                s.copy_(v)

    def state_dict(self) -> dict[str, Tensor]:
        return {k: v.detach().cpu() for k, v in self.shadow.items()}

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        missing = set(self.shadow) ^ set(state)
        if missing:
            raise KeyError(f"EMA state does not match the model: {sorted(missing)[:3]}")
        for k, v in state.items():
            self.shadow[k].copy_(v)

    @torch.no_grad()
    def copy_to(self, model: nn.Module) -> None:
        """Overwrite ``model``'s weights with the average."""
        model.load_state_dict(self.shadow)

    @contextmanager
    def applied(self, model: nn.Module) -> Iterator[nn.Module]:
        """``model`` with the averaged weights inside the block, its own ones restored after."""
        saved = {k: v.detach().clone() for k, v in model.state_dict().items()}
        self.copy_to(model)
        try:
            yield model
        finally:
            model.load_state_dict(saved)
