"""The object-layer diffusion model: the denoiser plus its two noise processes.

Mixed discrete-continuous diffusion over a room's M object slots (MiDiffusion, REFERENCE.md
sections 2 and 3):

* classes z (K = 32: 31 objects + empty) by mask-and-replace diffusion
  (:class:`~sgpredict.diffusion.discrete.MaskAndReplaceDiffusion`);
* geometry x in R^8 (scaled translation, scaled size, cos/sin yaw) by Gaussian diffusion
  (:class:`~sgpredict.diffusion.gaussian.GaussianDiffusion`, epsilon prediction);
* one timestep t per room shared by both domains; loss
  L = lambda_z L_z + lambda_x L_x with L_x the epsilon MSE over the slots that hold an
  object only (padding slots are masked out of the geometry loss: their geometry carries no
  information; MiDiffusion's public code forgot this) and L_z the VQ-Diffusion variational loss
  over all slots (the empty class is what the model must learn for padding) plus
  lambda_x0 times the cross-entropy of p_theta(z_0 | G_t) (an addition of ours for short
  training budgets).

Sampling runs the reverse process of a respaced (fewer-step) copy of both processes. Completion
around observed objects (MiDiffusion's masking): at every reverse step the observed slots of
x_t are overwritten with a fresh noised copy of the observed data (labels noised by replacement
only, never masked; geometry by q(x_t | x_0)); after the last step they hold the clean data.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor, nn

from ..diffusion.base import reverse_chain
from ..diffusion.discrete import MaskAndReplaceDiffusion
from ..diffusion.gaussian import GaussianDiffusion
from ..models.object_denoiser import ObjectDenoiser, ObjectDenoiserConfig
from .encoding import EMPTY, GEOMETRY_DIM, MAX_OBJECTS, NUM_CLASSES


@dataclass
class ObjectModelConfig:
    """Everything needed to rebuild an :class:`ObjectLayoutDiffusion` (stored in checkpoints)."""

    denoiser: ObjectDenoiserConfig = field(default_factory=ObjectDenoiserConfig)
    num_steps: int = 1000  # T of both processes
    lambda_class: float = 1.0  # lambda_z
    lambda_geometry: float = 1.0  # lambda_x
    lambda_x0: float = 0.2  # weight of an extra cross-entropy on p_theta(z_0 | G_t)
    sample_steps: int = 100  # default respaced reverse steps

    def to_dict(self) -> dict[str, Any]:
        return {
            "denoiser": self.denoiser.to_dict(),
            "num_steps": self.num_steps,
            "lambda_class": self.lambda_class,
            "lambda_geometry": self.lambda_geometry,
            "lambda_x0": self.lambda_x0,
            "sample_steps": self.sample_steps,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ObjectModelConfig:
        return cls(
            denoiser=ObjectDenoiserConfig.from_dict(data.get("denoiser", {})),
            num_steps=int(data.get("num_steps", 1000)),
            lambda_class=float(data.get("lambda_class", 1.0)),
            lambda_geometry=float(data.get("lambda_geometry", 1.0)),
            lambda_x0=float(data.get("lambda_x0", 0.2)),
            sample_steps=int(data.get("sample_steps", 100)),
        )


@dataclass
class SampledSlots:
    """Result of :meth:`ObjectLayoutDiffusion.sample` for B rooms.

    labels (B, M) long: final classes (observed slots: the observed classes);
    geometry (B, M, 8): final scaled geometry (observed slots: the observed geometry);
    class_probs (B, M, K): p_theta(z_0 | G_1) of the last reverse step (for the empty rule).
    """

    labels: Tensor
    geometry: Tensor
    class_probs: Tensor


class ObjectLayoutDiffusion(nn.Module):
    """Denoiser + Gaussian and mask-and-replace processes; training loss and sampling."""

    def __init__(self, cfg: ObjectModelConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg = cfg or ObjectModelConfig()
        if cfg.denoiser.num_classes != NUM_CLASSES or cfg.denoiser.geometry_dim != GEOMETRY_DIM:
            raise ValueError("denoiser config does not match the object encoding (32 classes, 8-d)")
        self.denoiser = ObjectDenoiser(cfg.denoiser)
        self.gaussian = GaussianDiffusion(cfg.num_steps)
        self.discrete = MaskAndReplaceDiffusion(NUM_CLASSES, cfg.num_steps)

    # ----------------------------------------------------------------- training
    def loss(self, batch: dict[str, Tensor], generator: torch.Generator | None = None) -> dict:
        """Losses of a collated batch (see :func:`sgpredict.objects.encoding.collate`).

        Returns a dict of scalars: ``loss`` (to minimise), ``class`` (L_z), ``geometry`` (L_x).
        """
        z0 = batch["labels"]  # (B, M)
        x0 = batch["geometry"]  # (B, M, 8)
        present = batch["present"]  # (B, M)
        b = z0.shape[0]
        device = z0.device
        t = torch.randint(0, self.cfg.num_steps, (b,), generator=generator).to(device)  # (B,)
        zt = self.discrete.q_sample(z0, t, generator=generator)  # (B, M)
        noise = torch.randn(x0.shape, generator=generator).to(device)  # (B, M, 8)
        xt = self.gaussian.q_sample(x0, t, noise=noise)  # (B, M, 8)
        logits, eps = self.denoiser(zt, xt, t, batch["boundary"], batch["room_label"])
        loss_z = self.discrete.training_loss(logits, z0, zt, t)  # (B,) VB + VQ-Diffusion aux
        if self.cfg.lambda_x0 > 0:
            # Direct x_0 cross-entropy over all slots (as DiGress trains): a much stronger
            # gradient for the classifier than the VB term alone, so short CPU budgets suffice.
            ce = nn.functional.cross_entropy(
                logits.reshape(-1, logits.shape[-1]).float(), z0.reshape(-1), reduction="none"
            ).view(b, -1)  # (B, M)
            loss_z = loss_z + self.cfg.lambda_x0 * ce.mean(dim=1)  # (B,)
        loss_x = self.gaussian.training_loss(eps, noise, mask=present[..., None])  # (B,)
        # Rooms without any object contribute no geometry term (masked_mean gives 0 there);
        # average L_x over rooms that have objects so empty rooms do not dilute it.
        has_obj = present.any(dim=1).to(loss_x.dtype)  # (B,)
        loss_x = (loss_x * has_obj).sum() / has_obj.sum().clamp_min(1.0)
        loss_z = loss_z.mean()
        total = self.cfg.lambda_class * loss_z + self.cfg.lambda_geometry * loss_x
        return {"loss": total, "class": loss_z.detach(), "geometry": loss_x.detach()}

    def forward(self, batch: dict[str, Tensor], generator: torch.Generator | None = None) -> dict:
        """The training loss (:meth:`loss`); a forward pass so DistributedDataParallel syncs."""
        return self.loss(batch, generator)

    # ----------------------------------------------------------------- sampling
    @reverse_chain
    def sample(
        self,
        boundary: Tensor,
        room_label: Tensor,
        known_labels: Tensor | None = None,
        known_geometry: Tensor | None = None,
        known_mask: Tensor | None = None,
        steps: int | None = None,
        generator: torch.Generator | None = None,
        forbid_empty: Tensor | None = None,
        guide: Callable[[Tensor, Tensor, int], Tensor] | None = None,
    ) -> SampledSlots:
        """Reverse diffusion for B rooms, completing around observed slots.

        boundary (B, P, 4); room_label (B,); known_labels (B, M) / known_geometry (B, M, 8) /
        known_mask (B, M) bool: the observed slots (None: furnish from scratch). ``steps``:
        number of respaced reverse steps (default ``cfg.sample_steps``).

        ``forbid_empty`` (B, M) bool: slots that must hold an object (their empty logit is
        removed at every step): with the other free slots given as known empty slots, this fixes
        the number of objects (:class:`~sgpredict.objects.counts.CountPrior`). ``guide``:
        ``guide(x0_hat, weight, step) -> x0_hat``, applied to the clean geometry estimate of every
        step before the reverse step is taken from it (:mod:`sgpredict.objects.guidance`);
        ``weight`` (B, M) is the belief that each slot holds an object, ``step`` the reverse
        step (0 = the last).
        """
        was_training = self.training
        self.eval()
        b = boundary.shape[0]
        device = boundary.device
        m = MAX_OBJECTS
        n = min(int(steps or self.cfg.sample_steps), self.cfg.num_steps)
        gauss = self.gaussian.respaced(n)
        disc = self.discrete.respaced(n)
        if known_mask is None:
            known_mask = torch.zeros(b, m, dtype=torch.bool, device=device)
            known_labels = torch.full((b, m), EMPTY, dtype=torch.long, device=device)
            known_geometry = torch.zeros(b, m, GEOMETRY_DIM, device=device)
        assert known_labels is not None and known_geometry is not None
        any_known = bool(known_mask.any())
        kmask_x = known_mask[..., None]  # (B, M, 1)

        xt = gauss.sample_prior((b, m, GEOMETRY_DIM), generator=generator).to(device)
        zt = disc.sample_prior((b, m), device=device)  # (B, M) all MASK
        probs = torch.zeros(b, m, NUM_CLASSES, device=device)
        room = self.denoiser.encode_room(boundary, room_label)  # once: t-independent
        for i in reversed(range(n)):
            t = torch.full((b,), i, dtype=torch.long, device=device)  # (B,)
            if any_known:
                z_known = disc.q_sample_replace_only(known_labels, t, generator=generator)
                x_known = gauss.q_sample(known_geometry, t, generator=generator)
                zt = torch.where(known_mask, z_known, zt)  # (B, M)
                xt = torch.where(kmask_x, x_known, xt)  # (B, M, 8)
            t_model = gauss.model_timesteps[t.cpu()].to(device)  # (B,) training timesteps
            logits, eps = self.denoiser(zt, xt, t_model, room_features=room)
            if forbid_empty is not None:
                logits = logits.clone()
                logits[..., EMPTY] = torch.where(forbid_empty, -1e4, logits[..., EMPTY])
            if i == 0:
                probs = torch.softmax(logits.float(), dim=-1)  # (B, M, K)
            zt = disc.p_sample(logits, zt, t, generator=generator)  # (B, M)
            x0 = gauss.predict_x0(xt, t, eps).clamp(-1.0, 1.0)  # (B, M, 8)
            if guide is not None:
                weight = 1.0 - torch.softmax(logits.float(), dim=-1)[..., EMPTY]  # (B, M)
                x0 = guide(x0, weight, i)
            xt = gauss.p_sample_x0(xt, t, x0, generator=generator)  # (B, M, 8)
        # Clean observed data after the last step.
        zt = torch.where(known_mask, known_labels, zt)
        xt = torch.where(kmask_x, known_geometry, xt)
        if was_training:
            self.train()
        return SampledSlots(labels=zt, geometry=xt, class_probs=probs)
