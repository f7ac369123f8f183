"""Gaussian DDPM: marginals, posterior, respacing, loss and an oracle-denoiser toy problem."""

from __future__ import annotations

import math

import pytest
import torch

from sgpredict.diffusion import GaussianDiffusion, NoiseProcess, linear_betas

torch.set_num_threads(1)  # tiny tensors: extra threads only contend on a loaded machine


def test_linear_betas_endpoints() -> None:
    b = linear_betas(1000)
    assert b.shape == (1000,)
    assert math.isclose(float(b[0]), 1e-4) and math.isclose(float(b[-1]), 0.02)


def test_q_sample_marginal_mean_and_variance() -> None:
    g = GaussianDiffusion(1000)
    gen = torch.Generator().manual_seed(0)
    x0 = torch.full((20000, 1), 1.5)
    for step in (0, 300, 999):
        t = torch.full((20000,), step, dtype=torch.long)
        xt = g.q_sample(x0, t, generator=gen)
        abar = float(g.alphas_cumprod[step])
        assert abs(xt.mean().item() - math.sqrt(abar) * 1.5) < 0.03
        assert abs(xt.var().item() - (1 - abar)) < 0.03 * max(1 - abar, 0.05) + 1e-4


def test_mixed_timesteps_in_one_batch() -> None:
    g = GaussianDiffusion(100)
    x0 = torch.ones(3, 4, 2)
    noise = torch.zeros(3, 4, 2)
    t = torch.tensor([0, 50, 99])
    xt = g.q_sample(x0, t, noise)
    for i in range(3):
        assert torch.allclose(xt[i], torch.full((4, 2), g.sqrt_abar[t[i]].item()))


def test_predict_x0_inverts_q_sample() -> None:
    g = GaussianDiffusion(1000)
    gen = torch.Generator().manual_seed(1)
    x0 = torch.randn(8, 5, 3, generator=gen)
    noise = torch.randn(8, 5, 3, generator=gen)
    t = torch.randint(0, 1000, (8,), generator=gen)
    xt = g.q_sample(x0, t, noise)
    assert torch.allclose(g.predict_x0(xt, t, noise), x0, atol=1e-3)


def test_loss_zero_for_perfect_prediction_and_mask_excludes_padding() -> None:
    g = GaussianDiffusion(10)
    noise = torch.randn(2, 4, 3)
    assert torch.allclose(g.training_loss(noise, noise), torch.zeros(2))
    pred = noise.clone()
    pred[:, 3] += 100.0  # garbage in the padded slot only
    mask = torch.tensor([[1, 1, 1, 0], [1, 1, 1, 0]], dtype=torch.bool)[..., None]
    assert torch.allclose(g.training_loss(pred, noise, mask), torch.zeros(2))
    pred[0, 0, 0] += 1.0  # one real entry off by 1 among 9 real entries
    loss = g.training_loss(pred, noise, mask)
    assert math.isclose(loss[0].item(), 1.0 / 9.0, rel_tol=1e-5) and loss[1].item() == 0.0


def test_p_sample_adds_no_noise_at_t0() -> None:
    g = GaussianDiffusion(50)
    xt = torch.randn(4, 3)
    eps = torch.randn(4, 3)
    t = torch.zeros(4, dtype=torch.long)
    a = g.p_sample(xt, t, eps, generator=torch.Generator().manual_seed(0))
    b = g.p_sample(xt, t, eps, generator=torch.Generator().manual_seed(1))
    assert torch.allclose(a, b)
    assert torch.allclose(a, g.predict_x0(xt, t, eps), atol=1e-5)


def test_respaced_keeps_alpha_bar_at_visited_steps() -> None:
    g = GaussianDiffusion(1000)
    r = g.respaced(50)
    assert isinstance(r, NoiseProcess) and r.num_steps == 50
    assert r.model_timesteps[0] == 0 and r.model_timesteps[-1] == 999
    assert torch.allclose(r.alphas_cumprod, g.alphas_cumprod[r.model_timesteps], rtol=1e-9)
    assert math.isclose(float(r.alphas_cumprod[-1]), float(g.alphas_cumprod[-1]), rel_tol=1e-9)
    rr = r.respaced(10)  # respacing a respaced process maps back to original timesteps
    assert torch.allclose(rr.alphas_cumprod, g.alphas_cumprod[rr.model_timesteps], rtol=1e-9)
    assert torch.equal(g.model_timesteps, torch.arange(1000))


def _mixture_oracle_eps(g: GaussianDiffusion, xt: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Exact E[eps | x_t] for x0 ~ 0.3 N(-2, 0.3^2) + 0.7 N(2, 0.3^2), using the ORIGINAL
    timestep's abar (the oracle plays the role of a trained network)."""
    w = torch.tensor([0.3, 0.7], dtype=torch.float64)
    mu = torch.tensor([-2.0, 2.0], dtype=torch.float64)
    s2 = 0.09
    abar = g.alphas_cumprod[t][:, None]  # (B, 1)
    x = xt.to(torch.float64)  # (B, 1)
    var = abar * s2 + 1 - abar  # (B, 1)
    mean = abar.sqrt() * mu  # (B, 2)
    logp = torch.log(w) - 0.5 * (x - mean) ** 2 / var - 0.5 * torch.log(var)
    resp = torch.softmax(logp, dim=1)  # (B, 2) posterior over components
    ex0_k = mu + abar.sqrt() * s2 / var * (x - mean)  # (B, 2)
    ex0 = (resp * ex0_k).sum(dim=1, keepdim=True)
    return ((x - abar.sqrt() * ex0) / (1 - abar).sqrt()).to(xt.dtype)


def _sample_toy(base: GaussianDiffusion, proc: GaussianDiffusion, n: int) -> torch.Tensor:
    gen = torch.Generator().manual_seed(3)
    x = proc.sample_prior((n, 1), generator=gen)
    for step in range(proc.num_steps - 1, -1, -1):
        t = torch.full((n,), step, dtype=torch.long)
        eps = _mixture_oracle_eps(base, x, proc.model_timesteps[t])
        x = proc.p_sample(x, t, eps, generator=gen)
    return x[:, 0]


def test_oracle_denoiser_samples_gaussian_mixture_full_and_strided() -> None:
    base = GaussianDiffusion(1000)
    for proc in (base, base.respaced(50)):
        x = _sample_toy(base, proc, 3000)
        right = x > 0
        frac = right.float().mean().item()
        assert abs(frac - 0.7) < 0.03, frac
        assert abs(x[right].mean().item() - 2.0) < 0.05
        assert abs(x[~right].mean().item() + 2.0) < 0.08
        assert abs(x[right].std().item() - 0.3) < 0.06


def test_every_target_converts_back_to_x0() -> None:
    g = GaussianDiffusion(1000)
    gen = torch.Generator().manual_seed(2)
    x0 = torch.randn(6, 4, 3, generator=gen)
    noise = torch.randn(6, 4, 3, generator=gen)
    t = torch.tensor([0, 1, 10, 300, 700, 999])
    xt = g.q_sample(x0, t, noise)
    sa = g.sqrt_abar[t].float().view(-1, 1, 1)
    s1 = g.sqrt_1m_abar[t].float().view(-1, 1, 1)
    v = sa * noise - s1 * x0
    for target, out in (("eps", noise), ("x0", x0), ("v", v)):
        assert torch.allclose(g.x0_from_output(xt, t, out, target), x0, atol=2e-3), target
    try:
        g.x0_from_output(xt, t, x0, "score")
    except ValueError as exc:
        assert "score" in str(exc)
    else:  # pragma: no cover
        raise AssertionError("an unknown target must be refused")


def test_snr_falls_with_t_and_p_sample_x0_matches_p_sample() -> None:
    g = GaussianDiffusion(100)
    snr = g.snr(torch.arange(100))
    assert bool((snr[1:] < snr[:-1]).all()) and float(snr[0]) > 1.0 > float(snr[-1])
    gen = torch.Generator().manual_seed(3)
    xt = torch.randn(4, 5, 2, generator=gen)
    eps = torch.randn(4, 5, 2, generator=gen)
    t = torch.tensor([0, 5, 50, 99])
    a = g.p_sample(xt, t, eps, torch.Generator().manual_seed(9), clip_x0=1.0)
    b = g.p_sample_x0(xt, t, g.predict_x0(xt, t, eps), torch.Generator().manual_seed(9), 1.0)
    assert torch.allclose(a, b)


def test_ddim_eta_one_is_the_ancestral_step_and_eta_zero_is_deterministic() -> None:
    g = GaussianDiffusion(1000).respaced(50)
    xt = torch.randn(6, 5, 3, generator=torch.Generator().manual_seed(1))
    x0 = torch.randn(6, 5, 3, generator=torch.Generator().manual_seed(2)).clamp(-1, 1)
    t = torch.tensor([49, 30, 10, 3, 1, 0])
    ancestral = g.p_sample_x0(xt, t, x0, torch.Generator().manual_seed(3))
    # the general DDIM formula just below eta = 1 matches the posterior step, noise for noise
    general = g.p_sample_x0(xt, t, x0, torch.Generator().manual_seed(3), eta=1.0 - 1e-9)
    assert torch.allclose(ancestral, general, atol=1e-5)
    det_a = g.p_sample_x0(xt, t, x0, torch.Generator().manual_seed(4), eta=0.0)
    det_b = g.p_sample_x0(xt, t, x0, torch.Generator().manual_seed(5), eta=0.0)
    assert torch.equal(det_a, det_b)
    abar = g.alphas_cumprod[t].view(-1, 1, 1)
    prev = g.alphas_cumprod_prev[t].view(-1, 1, 1)
    eps_hat = (xt - abar.sqrt() * x0) / (1 - abar).sqrt()
    expected = (prev.sqrt() * x0 + (1 - prev).sqrt() * eps_hat).float()
    assert torch.allclose(det_a, expected, atol=1e-5)
    assert torch.allclose(det_a[-1], x0[-1], atol=1e-6)  # t = 0 returns the clean estimate
    assert not torch.allclose(det_a, ancestral, atol=1e-3)


def test_epsilon_scaling_divides_the_implied_noise() -> None:
    g = GaussianDiffusion(1000).respaced(50)
    xt = torch.randn(5, 4, 3, generator=torch.Generator().manual_seed(1))
    x0 = torch.randn(5, 4, 3, generator=torch.Generator().manual_seed(2)).clamp(-1, 1)
    t = torch.tensor([45, 20, 5, 1, 0])
    same = g.p_sample_x0(xt, t, x0, torch.Generator().manual_seed(3), eps_scale=1.0)
    assert torch.equal(same, g.p_sample_x0(xt, t, x0, torch.Generator().manual_seed(3)))
    lam = 1.2
    out = g.p_sample_x0(xt, t, x0, torch.Generator().manual_seed(3), eta=0.0, eps_scale=lam)
    abar = g.alphas_cumprod[t].view(-1, 1, 1)
    prev = g.alphas_cumprod_prev[t].view(-1, 1, 1)
    eps_hat = (xt - abar.sqrt() * x0) / (1 - abar).sqrt()
    x0_scaled = (xt - (1 - abar).sqrt() * eps_hat / lam) / abar.sqrt()
    expected = (prev.sqrt() * x0_scaled + (1 - prev).sqrt() * eps_hat / lam).float()
    assert torch.allclose(out, expected, atol=1e-4)
    with pytest.raises(ValueError, match="eps_scale"):
        g.p_sample_x0(xt, t, x0, eps_scale=0.0)
