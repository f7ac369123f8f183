"""Discrete mask-and-replace diffusion (VQ-Diffusion), computed in log space.

States: ``num_classes`` = K real classes (the "empty" class counts as a real class) plus one
absorbing MASK state, ``mask_id == K``; a state vector has K + 1 entries. The forward step t
keeps a real token with probability alpha_t + beta_t, replaces it by each other real class with
probability beta_t and masks it with probability gamma_t (schedule:
:func:`sgpredict.diffusion.schedules.mask_and_replace_schedule`). The network outputs logits
(..., K) of p_theta(x_0 | x_t) over the real classes only; the reverse step is

    p_theta(x_{t-1} | x_t) = sum_{x_0} q(x_{t-1} | x_t, x_0) p_theta(x_0 | x_t).

Loss per entry: KL(q(x_{t-1} | x_t, x_0) || p_theta(x_{t-1} | x_t)) for t > 0, the negative
log-likelihood -log p_theta(x_0 | x_t) at t == 0, plus the auxiliary KL(x_0 || p_theta(x_0 | x_t))
weighted 0.0005 * (1 + (1 - t / T)).

Time convention (see :mod:`sgpredict.diffusion.schedules`): ``t`` in ``0 .. num_steps - 1``,
``t = 0`` least noisy (``x_1`` in the paper), ``t = num_steps - 1`` noisiest; every sample of a
batch may have its own ``t``. Token tensors are LongTensors (B, ...); ``t`` is (B,).
Log 0 is represented by :data:`~sgpredict.diffusion.schedules.LOG_ZERO` (-69).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from .schedules import (
    LOG_ZERO,
    MaskReplaceSchedule,
    mask_and_replace_schedule,
    spaced_timesteps,
)

#: Weight of the auxiliary x_0 loss (VQ-Diffusion), scaled by 1 + (1 - t / T).
AUX_LOSS_WEIGHT = 0.0005


def _log_onehot(x: Tensor, num_states: int) -> Tensor:
    """log one-hot of integer tensor ``x`` (...,) -> (..., num_states), log 0 = LOG_ZERO."""
    return F.one_hot(x, num_states).float().clamp_min(1e-30).log().clamp_min(LOG_ZERO)


def _gumbel_argmax(log_probs: Tensor, generator: torch.Generator | None) -> Tensor:
    """Sample a category from log-probabilities (..., C) by the Gumbel-max trick -> (...)."""
    u = torch.rand(log_probs.shape, generator=generator, device=log_probs.device)
    neg_log_u = (-torch.log(u.clamp(1e-30, 1.0))).clamp_min(1e-30)  # (..., C) > 0
    gumbel = -torch.log(neg_log_u)
    return (log_probs + gumbel.to(log_probs.dtype)).argmax(dim=-1)


def _safe_log64(x: Tensor) -> Tensor:
    return torch.log(x.clamp_min(1e-30)).clamp_min(LOG_ZERO)


class MaskAndReplaceDiffusion:
    """VQ-Diffusion mask-and-replace process over ``num_classes`` real classes plus MASK.

    Attributes
    ----------
    num_classes:
        K, real classes including "empty", excluding MASK.
    mask_id:
        The MASK state (``== num_classes``).
    num_states:
        K + 1.
    model_timesteps:
        LongTensor (num_steps,): the original training timestep of each step (identity for a
        base process); feed ``model_timesteps[t]`` to the network's time embedding.
    """

    def __init__(
        self,
        num_classes: int,
        num_steps: int = 1000,
        schedule: MaskReplaceSchedule | None = None,
        model_timesteps: Tensor | None = None,
    ) -> None:
        if schedule is None:
            schedule = mask_and_replace_schedule(num_classes, num_steps)
        if schedule.num_classes != num_classes or schedule.num_steps != num_steps:
            raise ValueError("schedule does not match num_classes / num_steps")
        self.num_classes = num_classes
        self.mask_id = num_classes
        self.num_states = num_classes + 1
        self.num_steps = num_steps
        self.schedule = schedule
        if model_timesteps is None:
            model_timesteps = torch.arange(num_steps, dtype=torch.long)
        self.model_timesteps = model_timesteps.to(torch.long)
        #: The log matrices of :meth:`posterior_log_probs` per (step, device, extra dims), for
        #: batches that share one step outside autograd (sampling calls it every step).
        self._posterior_cache: dict[tuple, tuple[Tensor, Tensor, Tensor]] = {}

    # ----------------------------------------------------------------- transition matrices
    def _cum_probs(self, k: Tensor) -> Tensor:
        """Cumulative transition matrices after ``k`` steps (B,) -> (B, K, K+1), float64.

        Row i is q(x = . | x_0 = i) for a real class i (x_0 is never MASK).
        """
        s = self.schedule
        kk = k.detach().to("cpu", torch.long)
        abar, bbar, gbar = s.abar[kk], s.bbar[kk], s.gbar[kk]  # (B,)
        K = self.num_classes
        eye = torch.eye(K, self.num_states, dtype=torch.float64)  # (K, K+1)
        m = abar[:, None, None] * eye + bbar[:, None, None]  # (B, K, K+1)
        m[:, :, K] = gbar[:, None]
        return m

    def _step_probs(self, t: Tensor) -> Tensor:
        """One-step transition matrices of step ``t`` (B,) -> (B, K+1, K+1), float64.

        Entry [j, k] = q(x_t = k | x_{t-1} = j); MASK (row K) is absorbing.
        """
        s = self.schedule
        tt = t.detach().to("cpu", torch.long)
        a, b, g = s.alpha[tt], s.beta[tt], s.gamma[tt]  # (B,)
        K, S = self.num_classes, self.num_states
        m = a[:, None, None] * torch.eye(S, dtype=torch.float64) + b[:, None, None]  # (B,S,S)
        m[:, :, K] = g[:, None]
        m[:, K, :] = 0.0
        m[:, K, K] = 1.0
        return m

    def _to(self, m: Tensor, like: Tensor, extra_dims: int) -> Tensor:
        """Log of (B, A, C) matrices, reshaped to (B, 1 x extra_dims, A, C) on like's device."""
        out = _safe_log64(m).to(device=like.device, dtype=torch.float32)
        return out.view(out.shape[0], *([1] * extra_dims), *out.shape[1:])

    # ----------------------------------------------------------------- forward process
    def q_probs(self, x0: Tensor, t: Tensor) -> Tensor:
        """log q(x_t | x_0) for real-class tokens ``x0`` (B, ...) -> (B, ..., K+1)."""
        logm = self._to(self._cum_probs(t + 1), x0, x0.dim() - 1)  # (B, 1.., K, K+1)
        logm = logm.expand(*x0.shape, self.num_classes, self.num_states)
        idx = x0[..., None, None].expand(*x0.shape, 1, self.num_states)
        return torch.gather(logm, -2, idx).squeeze(-2)  # (B, ..., K+1)

    def q_sample(self, x0: Tensor, t: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """Sample x_t ~ q(x_t | x_0) (LongTensor, values in 0..K with K = MASK)."""
        return _gumbel_argmax(self.q_probs(x0, t), generator)

    def q_sample_replace_only(
        self, x0: Tensor, t: Tensor, generator: torch.Generator | None = None
    ) -> Tensor:
        """x_t from q(x_t | x_0, x_t != MASK): noised by replacement only, never masked.

        This is how known labels are re-noised for completion (as MiDiffusion does): the token
        is kept with probability (abar + bbar) / (1 - gbar), else replaced uniformly.
        """
        log_q = self.q_probs(x0, t)[..., : self.num_classes]  # (B, ..., K), drop MASK
        return _gumbel_argmax(log_q, generator)

    def sample_prior(
        self,
        shape: tuple[int, ...],
        generator: torch.Generator | None = None,
        device: torch.device | str | None = None,
    ) -> Tensor:
        """x_T: all MASK, LongTensor of ``shape``."""
        return torch.full(shape, self.mask_id, dtype=torch.long, device=device)

    # ----------------------------------------------------------------- posterior
    def x0_probs(self, logits_x0: Tensor) -> Tensor:
        """p_theta(x_0 | x_t) (..., K) from the network's logits (..., K)."""
        return torch.softmax(logits_x0, dim=-1)

    def posterior_log_probs(self, log_p0: Tensor, xt: Tensor, t: Tensor) -> Tensor:
        """log sum_{x_0} q(x_{t-1} | x_t, x_0) p(x_0) -> (B, ..., K+1), normalised.

        ``log_p0`` (B, ..., K) is a log distribution over the real classes: a log one-hot of the
        true x_0 gives the true posterior q(x_{t-1} | x_t, x_0); the network's log-softmax gives
        p_theta(x_{t-1} | x_t). At t == 0 the result is p(x_0) itself (MASK gets log 0).

        Bayes: q(x_{t-1}=j | x_t, x_0=i) = q(x_t | x_{t-1}=j) q(x_{t-1}=j | x_0=i) / q(x_t | x_0=i).
        """
        extra = xt.dim() - 1
        S = self.num_states
        log_prev, log_cur, log_step = self._posterior_matrices(t, xt, extra)
        lead = xt.shape
        idx = xt[..., None, None]  # (B, ..., 1, 1)
        # log q(x_t | x_0 = i) for the observed x_t: (B, ..., K)
        log_xt_x0 = torch.gather(
            log_cur.expand(*lead, self.num_classes, S), -1, idx.expand(*lead, self.num_classes, 1)
        ).squeeze(-1)
        # log q(x_t | x_{t-1} = j) for the observed x_t: (B, ..., S)
        log_xt_prev = torch.gather(
            log_step.expand(*lead, S, S), -1, idx.expand(*lead, S, 1)
        ).squeeze(-1)
        weight = (log_p0 - log_xt_x0)[..., :, None]  # (B, ..., K, 1)
        log_post = torch.logsumexp(weight + log_prev, dim=-2) + log_xt_prev  # (B, ..., S)
        log_post = log_post - torch.logsumexp(log_post, dim=-1, keepdim=True)
        return log_post.clamp_min(LOG_ZERO)

    def _posterior_matrices(self, t: Tensor, like: Tensor, extra: int) -> tuple[Tensor, ...]:
        """log q(x_{t-1} | x_0), log q(x_t | x_0) (B, 1.., K, S) and log q(x_t | x_{t-1})
        (B, 1.., S, S) of steps ``t`` (B,) on like's device. A batch that shares one step,
        with gradients off, gets the (1, 1.., ., S) matrices of that step, computed once."""
        tt = t.detach().to("cpu", torch.long)

        def compute(steps: Tensor) -> tuple[Tensor, ...]:
            return (
                self._to(self._cum_probs(steps), like, extra),
                self._to(self._cum_probs(steps + 1), like, extra),
                self._to(self._step_probs(steps), like, extra),
            )

        if torch.is_grad_enabled() or len(tt) == 0 or not bool((tt == tt[0]).all()):
            return compute(tt)
        key = (int(tt[0]), like.device, extra)
        if key not in self._posterior_cache:
            self._posterior_cache[key] = compute(tt[:1])
        return self._posterior_cache[key]

    def model_posterior_log_probs(self, logits_x0: Tensor, xt: Tensor, t: Tensor) -> Tensor:
        """log p_theta(x_{t-1} | x_t) (B, ..., K+1) from the network's x_0 logits (B, ..., K)."""
        return self.posterior_log_probs(torch.log_softmax(logits_x0, dim=-1), xt, t)

    # ----------------------------------------------------------------- loss
    def loss_terms(
        self,
        logits_x0: Tensor,
        x0: Tensor,
        xt: Tensor,
        t: Tensor,
        mask: Tensor | None = None,
    ) -> dict[str, Tensor]:
        """Per-sample (B,) variational term ``vb`` and weighted auxiliary term ``aux``.

        Both are means over the entries where ``mask`` (broadcastable to ``x0``) is true.
        """
        from .gaussian import masked_mean

        log_p0 = torch.log_softmax(logits_x0.float(), dim=-1)  # (B, ..., K)
        log_true0 = _log_onehot(x0, self.num_classes)  # (B, ..., K)
        log_q = self.posterior_log_probs(log_true0, xt, t)  # (B, ..., S)
        log_p = self.posterior_log_probs(log_p0, xt, t)  # (B, ..., S)
        kl = (log_q.exp() * (log_q - log_p)).sum(dim=-1)  # (B, ...)
        nll0 = -torch.gather(log_p0, -1, x0[..., None]).squeeze(-1)  # (B, ...)
        first = (t == 0).view(-1, *([1] * (x0.dim() - 1))).to(x0.device)
        vb = torch.where(first, nll0, kl)  # (B, ...)
        aux_kl = nll0  # KL(one-hot x_0 || p_theta(x_0 | x_t)) = -log p_theta(x_0 | x_t)
        w = AUX_LOSS_WEIGHT * (1.0 + (1.0 - t.to(torch.float32) / self.num_steps))  # (B,)
        w = w.to(x0.device).view(-1, *([1] * (x0.dim() - 1)))
        return {"vb": masked_mean(vb, mask), "aux": masked_mean(w * aux_kl, mask)}

    def training_loss(
        self,
        logits_x0: Tensor,
        x0: Tensor,
        xt: Tensor,
        t: Tensor,
        mask: Tensor | None = None,
    ) -> Tensor:
        """Per-sample loss (B,): KL / NLL variational term plus the auxiliary x_0 term."""
        terms = self.loss_terms(logits_x0, x0, xt, t, mask)
        return terms["vb"] + terms["aux"]

    # ----------------------------------------------------------------- reverse process
    def p_sample(
        self,
        logits_x0: Tensor,
        xt: Tensor,
        t: Tensor,
        generator: torch.Generator | None = None,
    ) -> Tensor:
        """One reverse step x_t -> x_{t-1} ~ p_theta by Gumbel-argmax; x_0 directly at t == 0."""
        log_p0 = torch.log_softmax(logits_x0.float(), dim=-1)  # (B, ..., K)
        log_post = self.posterior_log_probs(log_p0, xt, t)  # (B, ..., K+1)
        prev = _gumbel_argmax(log_post, generator)
        first = (t == 0).to(xt.device)
        if bool(first.any()):
            x0 = _gumbel_argmax(log_p0, generator)
            prev = torch.where(first.view(-1, *([1] * (xt.dim() - 1))), x0, prev)
        return prev

    # ----------------------------------------------------------------- respacing
    def respaced(self, num_steps: int) -> MaskAndReplaceDiffusion:
        """A ``num_steps`` process whose cumulative abar, gbar equal this one's at evenly spaced
        steps (mask-and-replace transitions compose exactly, so this is the same marginal
        process observed at fewer times). ``model_timesteps`` maps to training timesteps."""
        keep = spaced_timesteps(self.num_steps, num_steps)  # (n,)
        s = self.schedule
        sched = MaskReplaceSchedule.from_cumulative(
            self.num_classes, s.abar[1:][keep], s.gbar[1:][keep]
        )
        return MaskAndReplaceDiffusion(
            self.num_classes, len(keep), schedule=sched, model_timesteps=self.model_timesteps[keep]
        )

    def __repr__(self) -> str:
        return (
            f"MaskAndReplaceDiffusion(num_classes={self.num_classes}, num_steps={self.num_steps})"
        )
