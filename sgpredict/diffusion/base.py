"""The small interface every noise process of :mod:`sgpredict.diffusion` offers.

A noise process knows nothing about networks. Its users (the room and object predictors) do:

1. training: draw ``t = process.sample_timesteps(B)``, noise the clean data with
   ``process.q_sample``, run the network on the noisy state with time
   ``process.model_timesteps[t]``, and score its output with ``process.training_loss`` (B,);
2. sampling: start from ``process.sample_prior(shape)`` and for ``t = num_steps - 1 .. 0`` call
   the network and ``process.p_sample``; use ``process.respaced(n)`` for a faster chain of
   ``n`` network calls that keeps the training-time marginals at the visited steps; decorate
   the sampling method with :func:`reverse_chain`.

Conventions: ``t`` in ``0 .. num_steps - 1``, ``t = 0`` least noisy (``x_1`` in the paper),
``num_steps - 1`` noisiest; every sample of a batch may have its own ``t``.

The argument lists of ``q_sample`` / ``training_loss`` / ``p_sample`` differ by domain (the
Gaussian network predicts noise, the discrete one predicts x_0 logits), so the Protocol lists
only what is common; the concrete classes document the rest.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import ParamSpec, Protocol, Self, TypeVar, runtime_checkable

import torch
from torch import Tensor

P = ParamSpec("P")
R = TypeVar("R")


@runtime_checkable
class NoiseProcess(Protocol):
    """What the Gaussian and the mask-and-replace processes share."""

    num_steps: int
    model_timesteps: Tensor  # (num_steps,) long: original training timestep of each step

    def respaced(self, num_steps: int) -> Self:
        """A faster process with ``num_steps`` steps and the same marginals at those steps."""
        ...

    def sample_prior(self, shape: tuple[int, ...], generator: torch.Generator | None = None,
                     device: torch.device | str | None = None) -> Tensor:  # fmt: skip
        """x_T, the start of the reverse process."""
        ...


def sample_timesteps(
    num_steps: int,
    batch_size: int,
    generator: torch.Generator | None = None,
    device: torch.device | str | None = None,
) -> Tensor:
    """Uniform training timesteps, LongTensor (batch_size,) in 0 .. num_steps - 1."""
    return torch.randint(0, num_steps, (batch_size,), generator=generator).to(device)


def reverse_timesteps(process: NoiseProcess) -> list[int]:
    """The order in which a reverse chain visits the steps: num_steps - 1, ..., 0."""
    return list(range(process.num_steps - 1, -1, -1))


def reverse_chain(fn: Callable[P, R]) -> Callable[P, R]:
    """Run a sampling method (a reverse chain of many small network calls) in torch's
    inference mode, which skips autograd's bookkeeping on every op, and hand back ordinary
    tensors: every tensor of the result (a tensor, a dataclass of tensors, or a tuple of
    them) is copied out of inference mode, so that callers may edit it in place."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with torch.inference_mode():
            out = fn(*args, **kwargs)
        return _ordinary(out)

    return wrapper


def _ordinary(value):
    """``value`` with each inference-mode tensor in it replaced by an ordinary copy."""
    if isinstance(value, Tensor):
        return value.clone() if value.is_inference() else value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        changes = {f.name: _ordinary(getattr(value, f.name)) for f in dataclasses.fields(value)}
        return dataclasses.replace(value, **changes)
    if isinstance(value, tuple):
        return type(value)(_ordinary(v) for v in value)
    return value
