"""Noise schedules for the Gaussian (DDPM) and the discrete mask-and-replace processes.

Time convention used by every process in :mod:`sgpredict.diffusion`: a step index ``t`` runs
over ``0 .. num_steps - 1``; ``t = 0`` is the *least* noisy latent (``x_1`` in the paper's
notation) and ``t = num_steps - 1`` the noisiest (``x_T``). Cumulative arrays therefore have
``num_steps + 1`` entries: entry ``k`` is the cumulative transition after ``k`` forward steps,
so entry 0 is the identity ("x_0 itself") and ``q(x_t | x_0)`` reads entry ``t + 1``. This
identity entry is what the reference code appends at the end of its arrays to make "step t-1"
well defined at t = 0; we keep it at the front so that indices read naturally.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

#: The log of zero used throughout the discrete process (exp(-69) ~ 1e-30).
LOG_ZERO = -69.0


def linear_betas(num_steps: int = 1000, start: float = 1e-4, end: float = 0.02) -> Tensor:
    """DDPM's linear variance schedule beta_1..beta_T, shape (T,), float64."""
    if num_steps < 1:
        raise ValueError("num_steps must be >= 1")
    if num_steps == 1:
        return torch.tensor([start], dtype=torch.float64)
    return torch.linspace(start, end, num_steps, dtype=torch.float64)


def _safe_log(x: Tensor) -> Tensor:
    """log(x) with log(0) replaced by :data:`LOG_ZERO`."""
    return torch.log(x.clamp_min(1e-30)).clamp_min(LOG_ZERO)


@dataclass(frozen=True)
class MaskReplaceSchedule:
    """Mask-and-replace (VQ-Diffusion) transition parameters for ``num_classes`` = K real classes.

    Per forward step t (arrays of shape (T,)): a non-mask token is kept with probability
    ``alpha[t] + beta[t]``, replaced by each other real class with probability ``beta[t]``, and
    masked with probability ``gamma[t]``; MASK stays MASK. Cumulative arrays (shape (T+1,),
    entry 0 = identity) give the same three numbers for ``q(x_t | x_0)``: ``abar``, ``bbar``,
    ``gbar``. ``beta = (1 - alpha - gamma) / K``.
    """

    num_classes: int
    alpha: Tensor  # (T,)
    beta: Tensor  # (T,)
    gamma: Tensor  # (T,)
    abar: Tensor  # (T+1,)
    bbar: Tensor  # (T+1,)
    gbar: Tensor  # (T+1,)

    @property
    def num_steps(self) -> int:
        return int(self.alpha.shape[0])

    @classmethod
    def from_cumulative(cls, num_classes: int, abar: Tensor, gbar: Tensor) -> MaskReplaceSchedule:
        """Build the schedule from cumulative keep ``abar`` and mask ``gbar`` arrays.

        ``abar`` and ``gbar`` have shape (T,) (cumulative after steps 1..T); the identity entry
        is prepended here. Per-step values follow from composition of mask-and-replace
        transitions (closed under products): alpha_t = abar_t / abar_{t-1} and
        1 - gamma_t = (1 - gbar_t) / (1 - gbar_{t-1}).
        """
        abar = torch.cat([torch.ones(1, dtype=torch.float64), abar.to(torch.float64)])  # (T+1,)
        gbar = torch.cat([torch.zeros(1, dtype=torch.float64), gbar.to(torch.float64)])  # (T+1,)
        alpha = abar[1:] / abar[:-1]  # (T,)
        gamma = 1.0 - (1.0 - gbar[1:]) / (1.0 - gbar[:-1])  # (T,)
        beta = ((1.0 - alpha - gamma) / num_classes).clamp_min(0.0)  # (T,)
        bbar = ((1.0 - abar - gbar) / num_classes).clamp_min(0.0)  # (T+1,)
        return cls(num_classes, alpha, beta, gamma, abar, bbar, gbar)

    def log_arrays(self) -> dict[str, Tensor]:
        """Logs of all six arrays (float64), log 0 replaced by :data:`LOG_ZERO`."""
        return {
            "log_alpha": _safe_log(self.alpha),
            "log_beta": _safe_log(self.beta),
            "log_gamma": _safe_log(self.gamma),
            "log_1m_gamma": _safe_log(1.0 - self.gamma),
            "log_abar": _safe_log(self.abar),
            "log_bbar": _safe_log(self.bbar),
            "log_gbar": _safe_log(self.gbar),
            "log_1m_gbar": _safe_log(1.0 - self.gbar),
        }


def mask_and_replace_schedule(
    num_classes: int,
    num_steps: int = 1000,
    abar_start: float = 0.99999,
    abar_end: float = 9e-6,
    gbar_start: float = 9e-6,
    gbar_end: float = 0.99999,
) -> MaskReplaceSchedule:
    """The reference schedule: abar_t linear 0.99999 -> 9e-6, gbar_t linear 9e-6 -> 0.99999."""
    if num_classes < 1:
        raise ValueError("num_classes must be >= 1")
    if num_steps < 1:
        raise ValueError("num_steps must be >= 1")
    if num_steps == 1:
        abar = torch.tensor([abar_end], dtype=torch.float64)
        gbar = torch.tensor([gbar_end], dtype=torch.float64)
    else:
        abar = torch.linspace(abar_start, abar_end, num_steps, dtype=torch.float64)  # (T,)
        gbar = torch.linspace(gbar_start, gbar_end, num_steps, dtype=torch.float64)  # (T,)
    return MaskReplaceSchedule.from_cumulative(num_classes, abar, gbar)


def spaced_timesteps(num_steps: int, new_num_steps: int) -> Tensor:
    """``new_num_steps`` evenly spaced indices of ``0 .. num_steps-1``, always including both
    ends (LongTensor, increasing). Used by the ``respaced`` methods."""
    if not 1 <= new_num_steps <= num_steps:
        raise ValueError(f"respaced steps must be in 1..{num_steps}, got {new_num_steps}")
    if new_num_steps == 1:
        return torch.tensor([num_steps - 1], dtype=torch.long)
    idx = torch.linspace(0, num_steps - 1, new_num_steps, dtype=torch.float64).round().long()
    idx = torch.unique(idx)  # sorted, deduplicated (only matters if rounding collides)
    return idx
