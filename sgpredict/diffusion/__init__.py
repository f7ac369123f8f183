"""Noise processes only (no networks): Gaussian DDPM and discrete mask-and-replace.

Public API::

    from sgpredict.diffusion import GaussianDiffusion, MaskAndReplaceDiffusion
    g = GaussianDiffusion(1000)                 # epsilon prediction, fixed-small variance
    d = MaskAndReplaceDiffusion(num_classes=18)  # 17 room labels + empty; MASK = 18
    fast = g.respaced(50)                        # 50 network calls; fast.model_timesteps -> net

See :mod:`sgpredict.diffusion.base` for the shared conventions (t = 0 least noisy).
"""

from .base import NoiseProcess, reverse_chain, reverse_timesteps, sample_timesteps
from .discrete import AUX_LOSS_WEIGHT, MaskAndReplaceDiffusion
from .gaussian import GaussianDiffusion, masked_mean
from .schedules import (
    LOG_ZERO,
    MaskReplaceSchedule,
    linear_betas,
    mask_and_replace_schedule,
    spaced_timesteps,
)

__all__ = [
    "AUX_LOSS_WEIGHT",
    "LOG_ZERO",
    "GaussianDiffusion",
    "MaskAndReplaceDiffusion",
    "MaskReplaceSchedule",
    "NoiseProcess",
    "linear_betas",
    "mask_and_replace_schedule",
    "masked_mean",
    "reverse_chain",
    "reverse_timesteps",
    "sample_timesteps",
    "spaced_timesteps",
]
