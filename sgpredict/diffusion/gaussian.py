"""Gaussian diffusion (DDPM) with epsilon prediction and the "fixed small" reverse variance.

Forward: q(x_t | x_0) = N(sqrt(abar_t) x_0, (1 - abar_t) I). The network predicts the noise
epsilon; the reverse step uses the posterior mean of q(x_{t-1} | x_t, x_0 = x0_hat) and the
posterior variance beta_tilde_t (log clipped at the first step, as in DDPM).

Other network targets convert to x0_hat first (:meth:`GaussianDiffusion.x0_from_output`):
``"x0"`` (the network outputs x0_hat itself) and ``"v"`` (Salimans & Ho 2022:
v = sqrt(abar_t) eps - sqrt(1 - abar_t) x_0, so x0_hat = sqrt(abar_t) x_t - sqrt(1 - abar_t) v).
Whatever the target, ``SNR(t) = abar_t / (1 - abar_t)`` relates the errors:
||eps_hat - eps||^2 = SNR(t) ||x0_hat - x_0||^2 and
||v_hat - v||^2 = (1 + SNR(t)) ||x0_hat - x_0||^2.

Time convention (see :mod:`sgpredict.diffusion.schedules`): ``t`` in ``0 .. num_steps - 1``,
``t = 0`` least noisy (``x_1`` in the paper), ``t = num_steps - 1`` noisiest; every sample of a
batch may have its own ``t``. Tensors are (B, ..., D); ``t`` is a LongTensor (B,).
"""

from __future__ import annotations

import torch
from torch import Tensor

from .schedules import linear_betas, spaced_timesteps

#: What a network may predict for a Gaussian process (see the module docstring).
TARGETS = ("eps", "x0", "v")


def _per_sample(values: Tensor, t: Tensor, like: Tensor) -> Tensor:
    """``values[t]`` reshaped to (B, 1, ..., 1) so that it broadcasts against ``like``."""
    out = values[t.detach().to("cpu", torch.long)]  # (B,)
    return out.to(device=like.device, dtype=like.dtype).view(-1, *([1] * (like.dim() - 1)))


def masked_mean(values: Tensor, mask: Tensor | None) -> Tensor:
    """Per-sample mean of ``values`` (B, ...) over the entries where ``mask`` is true.

    ``mask`` broadcasts against ``values`` (e.g. (B, N, 1) for (B, N, D)). A sample with no
    valid entry gets 0. Returns (B,).
    """
    b = values.shape[0]
    if mask is None:
        return values.reshape(b, -1).mean(dim=1)
    m = torch.broadcast_to(mask.to(values.dtype), values.shape)  # (B, ...)
    total = (values * m).reshape(b, -1).sum(dim=1)  # (B,)
    count = m.reshape(b, -1).sum(dim=1)  # (B,)
    return total / count.clamp_min(1.0)


class GaussianDiffusion:
    """Epsilon-prediction DDPM over continuous features.

    Parameters
    ----------
    num_steps:
        T, the number of forward steps (1000 in the paper).
    betas:
        Optional (T,) variance schedule; default :func:`linear_betas` (1e-4 -> 0.02).

    Attributes
    ----------
    model_timesteps:
        LongTensor (num_steps,): the timestep of the *original* (training) process that each
        step of this process corresponds to. Feed ``model_timesteps[t]`` to the network's time
        embedding. The identity for a base process; evenly spaced originals after
        :meth:`respaced`.
    """

    def __init__(
        self,
        num_steps: int = 1000,
        betas: Tensor | None = None,
        model_timesteps: Tensor | None = None,
    ) -> None:
        betas = linear_betas(num_steps) if betas is None else betas.to(torch.float64)
        if betas.dim() != 1 or betas.shape[0] != num_steps:
            raise ValueError(f"betas must have shape ({num_steps},), got {tuple(betas.shape)}")
        if not bool(((betas > 0) & (betas < 1)).all()):
            raise ValueError("betas must lie in (0, 1)")
        self.num_steps = num_steps
        self.betas = betas  # (T,) float64
        alphas = 1.0 - betas
        self.alphas_cumprod = torch.cumprod(alphas, dim=0)  # (T,) abar_t
        self.alphas_cumprod_prev = torch.cat(
            [torch.ones(1, dtype=torch.float64), self.alphas_cumprod[:-1]]
        )  # (T,) abar_{t-1}, 1 at t = 0
        self.sqrt_abar = self.alphas_cumprod.sqrt()
        self.sqrt_1m_abar = (1.0 - self.alphas_cumprod).sqrt()
        # Posterior q(x_{t-1} | x_t, x_0) = N(c0 x_0 + ct x_t, beta_tilde_t).
        self.posterior_variance = (
            betas * (1.0 - self.alphas_cumprod_prev) / (1.0 - self.alphas_cumprod)
        )  # (T,); 0 at t = 0
        if num_steps > 1:
            self.posterior_log_variance = torch.log(
                torch.cat([self.posterior_variance[1:2], self.posterior_variance[1:]])
            )  # (T,) log clipped: t = 0 borrows t = 1's value (never used for noise)
        else:
            self.posterior_log_variance = torch.log(betas)
        self.posterior_coef_x0 = (
            betas * self.alphas_cumprod_prev.sqrt() / (1.0 - self.alphas_cumprod)
        )
        self.posterior_coef_xt = (
            (1.0 - self.alphas_cumprod_prev) * alphas.sqrt() / (1.0 - self.alphas_cumprod)
        )
        if model_timesteps is None:
            model_timesteps = torch.arange(num_steps, dtype=torch.long)
        self.model_timesteps = model_timesteps.to(torch.long)

    # ----------------------------------------------------------------- forward process
    def q_sample(
        self,
        x0: Tensor,
        t: Tensor,
        noise: Tensor | None = None,
        generator: torch.Generator | None = None,
    ) -> Tensor:
        """Sample x_t ~ q(x_t | x_0): sqrt(abar_t) x0 + sqrt(1 - abar_t) noise. Shape of x0."""
        if noise is None:
            noise = torch.randn(x0.shape, generator=generator, device=x0.device, dtype=x0.dtype)
        return (
            _per_sample(self.sqrt_abar, t, x0) * x0 + _per_sample(self.sqrt_1m_abar, t, x0) * noise
        )

    def sample_prior(
        self,
        shape: tuple[int, ...],
        generator: torch.Generator | None = None,
        device: torch.device | str | None = None,
        dtype: torch.dtype = torch.float32,
    ) -> Tensor:
        """x_T ~ N(0, I) of the given shape (the start of the reverse process)."""
        return torch.randn(shape, generator=generator, device=device, dtype=dtype)

    # ----------------------------------------------------------------- loss
    def training_loss(self, eps_pred: Tensor, noise: Tensor, mask: Tensor | None = None) -> Tensor:
        """Per-sample mean squared error between predicted and true noise, shape (B,).

        ``mask`` (broadcastable to ``noise``, true = real entry) excludes padding from the mean.
        """
        return masked_mean((eps_pred - noise).pow(2), mask)

    # ----------------------------------------------------------------- reverse process
    def predict_x0(self, xt: Tensor, t: Tensor, eps_pred: Tensor) -> Tensor:
        """x0_hat = (x_t - sqrt(1 - abar_t) eps) / sqrt(abar_t)."""
        return (xt - _per_sample(self.sqrt_1m_abar, t, xt) * eps_pred) / _per_sample(
            self.sqrt_abar, t, xt
        )

    def eps_from_x0(self, xt: Tensor, t: Tensor, x0: Tensor) -> Tensor:
        """The noise implied by a clean estimate: (x_t - sqrt(abar_t) x0) / sqrt(1 - abar_t)."""
        return (xt - _per_sample(self.sqrt_abar, t, xt) * x0) / _per_sample(
            self.sqrt_1m_abar, t, xt
        )

    def snr(self, t: Tensor) -> Tensor:
        """SNR(t) = abar_t / (1 - abar_t), float64 (B,)."""
        abar = self.alphas_cumprod[t.detach().to("cpu", torch.long)]
        return abar / (1.0 - abar)

    def x0_from_output(self, xt: Tensor, t: Tensor, output: Tensor, target: str) -> Tensor:
        """x0_hat from a network ``output`` that predicts ``target`` (one of :data:`TARGETS`)."""
        if target == "eps":
            return self.predict_x0(xt, t, output)
        if target == "x0":
            return output
        if target == "v":
            return (
                _per_sample(self.sqrt_abar, t, xt) * xt
                - _per_sample(self.sqrt_1m_abar, t, xt) * output
            )
        raise ValueError(f"unknown target {target!r}; expected one of {TARGETS}")

    def q_posterior(self, x0: Tensor, xt: Tensor, t: Tensor) -> tuple[Tensor, Tensor]:
        """Mean and log variance of q(x_{t-1} | x_t, x_0) (log variance shaped (B, 1, ..., 1))."""
        mean = (
            _per_sample(self.posterior_coef_x0, t, xt) * x0
            + _per_sample(self.posterior_coef_xt, t, xt) * xt
        )
        return mean, _per_sample(self.posterior_log_variance, t, xt)

    def p_sample(
        self,
        xt: Tensor,
        t: Tensor,
        eps_pred: Tensor,
        generator: torch.Generator | None = None,
        clip_x0: float | None = None,
    ) -> Tensor:
        """One reverse step x_t -> x_{t-1} ~ p_theta; no noise is added where t == 0.

        ``clip_x0`` optionally clamps the predicted x0 to [-clip_x0, clip_x0] first (useful for
        features known to be bounded, e.g. the shape codes in [-1, 1]).
        """
        return self.p_sample_x0(xt, t, self.predict_x0(xt, t, eps_pred), generator, clip_x0)

    def p_sample_x0(
        self,
        xt: Tensor,
        t: Tensor,
        x0: Tensor,
        generator: torch.Generator | None = None,
        clip_x0: float | None = None,
        eta: float = 1.0,
        eps_scale: float = 1.0,
    ) -> Tensor:
        """One reverse step from a predicted clean sample ``x0`` (shape of ``xt``).

        ``eta`` scales the step's noise as in DDIM (Song et al. 2021): with
        sigma_t^2 = eta^2 beta_tilde_t and eps_hat = (x_t - sqrt(abar_t) x0) / sqrt(1 - abar_t),
        x_{t-1} = sqrt(abar_{t-1}) x0 + sqrt(1 - abar_{t-1} - sigma_t^2) eps_hat + sigma_t z.
        ``eta = 1`` is the ancestral DDPM step (the posterior q(x_{t-1} | x_t, x0), computed
        directly), ``eta = 0`` the deterministic DDIM step.

        ``eps_scale`` (lambda >= 1) is the "epsilon scaling" of Ning et al. (ICLR 2024) against
        exposure bias: the step uses eps_hat / lambda, i.e. the clean estimate
        x0 + sqrt((1 - abar_t) / abar_t) (1 - 1 / lambda) eps_hat (after clipping), which
        spreads samples that a network pulls towards the mean. 1 leaves the step unchanged.
        """
        if clip_x0 is not None:
            x0 = x0.clamp(-clip_x0, clip_x0)
        if eps_scale != 1.0:
            if eps_scale <= 0.0:
                raise ValueError(f"eps_scale must be > 0, got {eps_scale}")
            eps_hat = self.eps_from_x0(xt, t, x0)
            ratio = (self.sqrt_1m_abar / self.sqrt_abar).clamp_max(1e6)  # (T,)
            x0 = x0 + _per_sample(ratio, t, xt) * (1.0 - 1.0 / eps_scale) * eps_hat
        noise = torch.randn(xt.shape, generator=generator, device=xt.device, dtype=xt.dtype)
        nonzero = (t != 0).to(xt.dtype).to(xt.device).view(-1, *([1] * (xt.dim() - 1)))
        if eta == 1.0:
            mean, log_var = self.q_posterior(x0, xt, t)
            return mean + nonzero * (0.5 * log_var).exp() * noise
        if eta < 0.0:
            raise ValueError(f"eta must be >= 0, got {eta}")
        # coefficients in float64 (T,): 1 - abar_{t-1} - sigma^2 cancels badly in float32
        var = (eta**2) * self.posterior_variance  # (T,) sigma_t^2
        coef_dir = (1.0 - self.alphas_cumprod_prev - var).clamp_min(0.0).sqrt()
        eps_hat = self.eps_from_x0(xt, t, x0)
        return (
            _per_sample(self.alphas_cumprod_prev.sqrt(), t, xt) * x0
            + _per_sample(coef_dir, t, xt) * eps_hat
            + nonzero * _per_sample(var.sqrt(), t, xt) * noise
        )

    # ----------------------------------------------------------------- respacing
    def respaced(self, num_steps: int) -> GaussianDiffusion:
        """A process with ``num_steps`` steps whose abar equals this one's at evenly spaced steps.

        As in "improved DDPM" respacing: keep steps S = {s_0 < ... < s_{n-1}} (always the first
        and the last) and set beta'_k = 1 - abar_{s_k} / abar_{s_{k-1}}. ``model_timesteps``
        maps each new step to the original training timestep.
        """
        keep = spaced_timesteps(self.num_steps, num_steps)  # (n,) indices into this process
        abar = self.alphas_cumprod[keep]  # (n,)
        prev = torch.cat([torch.ones(1, dtype=torch.float64), abar[:-1]])
        betas = (1.0 - abar / prev).clamp(1e-12, 0.999999)
        return GaussianDiffusion(len(keep), betas=betas, model_timesteps=self.model_timesteps[keep])

    def __repr__(self) -> str:
        return f"GaussianDiffusion(num_steps={self.num_steps})"
