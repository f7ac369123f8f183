"""Mask-and-replace diffusion: schedule, marginals, Bayes posterior, loss, oracle sampling."""

from __future__ import annotations

import math

import torch

from sgpredict.diffusion import (
    LOG_ZERO,
    MaskAndReplaceDiffusion,
    NoiseProcess,
    mask_and_replace_schedule,
)

torch.set_num_threads(1)  # tiny tensors: extra threads only contend on a loaded machine


def _step_matrix(d: MaskAndReplaceDiffusion, t: int) -> torch.Tensor:
    """Brute-force one-step matrix Q[j, k] = q(x_t = k | x_{t-1} = j) from the definition."""
    s = d.schedule
    K, S = d.num_classes, d.num_states
    q = torch.zeros(S, S, dtype=torch.float64)
    for j in range(K):
        for k in range(K):
            q[j, k] = s.beta[t] + (s.alpha[t] if j == k else 0.0)
        q[j, K] = s.gamma[t]
    q[K, K] = 1.0
    return q


def _cum_matrices(d: MaskAndReplaceDiffusion) -> list[torch.Tensor]:
    """Qbar_0 = I, Qbar_{k} = Q_1 ... Q_k (products of the brute-force step matrices)."""
    mats = [torch.eye(d.num_states, dtype=torch.float64)]
    for t in range(d.num_steps):
        mats.append(mats[-1] @ _step_matrix(d, t))
    return mats


def test_schedule_endpoints_and_rows_sum_to_one() -> None:
    s = mask_and_replace_schedule(5, 1000)
    assert math.isclose(float(s.abar[1]), 0.99999) and math.isclose(float(s.abar[-1]), 9e-6)
    assert math.isclose(float(s.gbar[1]), 9e-6) and math.isclose(float(s.gbar[-1]), 0.99999)
    assert float(s.abar[0]) == 1.0 and float(s.gbar[0]) == 0.0  # identity entry
    assert torch.allclose(s.alpha + 5 * s.beta + s.gamma, torch.ones(1000, dtype=torch.float64))
    assert bool((s.beta >= 0).all()) and bool((s.bbar >= 0).all())


def test_products_of_step_matrices_match_cumulative_schedule() -> None:
    for d in (MaskAndReplaceDiffusion(3, 40), MaskAndReplaceDiffusion(3, 1000).respaced(12)):
        mats = _cum_matrices(d)
        for k in range(d.num_steps + 1):
            closed = d._cum_probs(torch.tensor([k]))[0]  # (K, K+1)
            assert torch.allclose(mats[k][: d.num_classes], closed, atol=1e-9), k


def test_q_sample_marginals_at_the_ends() -> None:
    d = MaskAndReplaceDiffusion(6, 1000)
    gen = torch.Generator().manual_seed(0)
    x0 = torch.randint(0, 6, (4, 5000), generator=gen)
    last = d.q_sample(x0, torch.full((4,), 999), generator=gen)
    first = d.q_sample(x0, torch.zeros(4, dtype=torch.long), generator=gen)
    assert (last == d.mask_id).float().mean() > 0.999
    assert (first == x0).float().mean() > 0.999
    mid = d.q_sample(x0, torch.full((4,), 500), generator=gen)
    p_mask = float(d.schedule.gbar[501])
    assert abs((mid == d.mask_id).float().mean().item() - p_mask) < 0.01


def test_replace_only_never_masks() -> None:
    d = MaskAndReplaceDiffusion(4, 100)
    gen = torch.Generator().manual_seed(0)
    x0 = torch.randint(0, 4, (3, 2000), generator=gen)
    for step in (0, 50, 99):
        xt = d.q_sample_replace_only(x0, torch.full((3,), step), generator=gen)
        assert int(xt.max()) < d.mask_id
    # mid-way the keep probability is (abar + bbar) / (1 - gbar)
    s = d.schedule
    xt = d.q_sample_replace_only(x0, torch.full((3,), 50), generator=gen)
    keep = float((s.abar[51] + s.bbar[51]) / (1 - s.gbar[51]))
    assert abs((xt == x0).float().mean().item() - keep) < 0.02


def test_posterior_matches_bayes_rule_by_brute_force() -> None:
    d = MaskAndReplaceDiffusion(3, 30)
    mats = _cum_matrices(d)
    S = d.num_states
    for t in (0, 1, 7, 29):
        step = _step_matrix(d, t)
        for x0 in range(d.num_classes):
            for xt in range(S):
                # q(x_{t-1}=j | x_t, x_0) = q(x_t | x_{t-1}=j) q(x_{t-1}=j | x_0) / q(x_t | x_0)
                num = step[:, xt] * mats[t][x0]  # (S,)
                expected = num / num.sum()
                log_onehot = torch.full((1, 1, d.num_classes), LOG_ZERO)
                log_onehot[0, 0, x0] = 0.0
                got = d.posterior_log_probs(
                    log_onehot, torch.tensor([[xt]]), torch.tensor([t])
                ).exp()[0, 0]
                assert math.isclose(float(got.sum()), 1.0, rel_tol=1e-5)
                assert torch.allclose(got.double(), expected, atol=2e-5), (t, x0, xt)


def test_model_posterior_is_the_p0_mixture_of_true_posteriors() -> None:
    d = MaskAndReplaceDiffusion(4, 50)
    gen = torch.Generator().manual_seed(2)
    logits = torch.randn(2, 3, 4, generator=gen)
    xt = torch.tensor([[0, 4, 2], [4, 4, 1]])
    t = torch.tensor([10, 30])
    got = d.model_posterior_log_probs(logits, xt, t).exp()  # (2, 3, 5)
    p0 = torch.softmax(logits, -1)
    expected = torch.zeros_like(got)
    for i in range(4):
        onehot = torch.full((2, 3, 4), LOG_ZERO)
        onehot[..., i] = 0.0
        expected += p0[..., i : i + 1] * d.posterior_log_probs(onehot, xt, t).exp()
    assert torch.allclose(got, expected, atol=1e-5)
    assert torch.allclose(got.sum(-1), torch.ones(2, 3), atol=1e-5)


def test_loss_minimal_for_perfect_prediction() -> None:
    d = MaskAndReplaceDiffusion(5, 100)
    gen = torch.Generator().manual_seed(4)
    x0 = torch.randint(0, 5, (16, 7), generator=gen)
    t = torch.randint(0, 100, (16,), generator=gen)
    t[0] = 0
    xt = d.q_sample(x0, t, generator=gen)
    perfect = torch.nn.functional.one_hot(x0, 5).float() * 50.0
    wrong = torch.nn.functional.one_hot((x0 + 1) % 5, 5).float() * 50.0
    good = d.training_loss(perfect, x0, xt, t)
    bad = d.training_loss(wrong, x0, xt, t)
    assert good.shape == (16,)
    assert float(good.max()) < 1e-3
    assert bool((bad > good + 1e-2).all())  # per-step KLs are small when x_t is unmasked
    assert float(bad[0]) > 10.0  # t == 0: negative log-likelihood of a confident wrong guess
    assert bool((good >= -1e-5).all())
    # padding is excluded from the mean
    mask = torch.ones(16, 7, dtype=torch.bool)
    mask[:, -1] = False
    mixed = perfect.clone()
    mixed[:, -1] = wrong[:, -1]
    assert float(d.training_loss(mixed, x0, xt, t, mask).max()) < 1e-3


def test_p_sample_at_t0_returns_x0_and_never_mask() -> None:
    d = MaskAndReplaceDiffusion(5, 100)
    x0 = torch.randint(0, 5, (3, 9))
    logits = torch.nn.functional.one_hot(x0, 5).float() * 40.0
    xt = torch.full((3, 9), d.mask_id)
    out = d.p_sample(logits, xt, torch.zeros(3, dtype=torch.long))
    assert torch.equal(out, x0)
    # with mixed timesteps only the t == 0 row is forced to real classes
    out = d.p_sample(logits, xt, torch.tensor([0, 99, 99]), torch.Generator().manual_seed(0))
    assert torch.equal(out[0], x0[0])


def test_respaced_reaches_same_final_alpha_bar() -> None:
    d = MaskAndReplaceDiffusion(4, 1000)
    r = d.respaced(25)
    assert isinstance(r, NoiseProcess) and r.num_steps == 25
    assert r.model_timesteps[0] == 0 and r.model_timesteps[-1] == 999
    assert torch.allclose(r.schedule.abar[1:], d.schedule.abar[1:][r.model_timesteps])
    assert torch.allclose(r.schedule.gbar[1:], d.schedule.gbar[1:][r.model_timesteps])
    assert math.isclose(float(r.schedule.abar[-1]), float(d.schedule.abar[-1]))


def _oracle_logits(d: MaskAndReplaceDiffusion, pi: torch.Tensor, xt, t_model) -> torch.Tensor:
    """Exact log p(x_0 | x_t) for independent tokens x_0 ~ pi, at the ORIGINAL timestep."""
    log_q = torch.stack(
        [d.q_probs(torch.full_like(xt, i), t_model) for i in range(d.num_classes)], dim=-1
    )  # (B, L, S, K): log q(x_t = s | x_0 = i)
    idx = xt[..., None, None].expand(*xt.shape, 1, d.num_classes)
    log_like = torch.gather(log_q, -2, idx).squeeze(-2)  # (B, L, K)
    return log_like + torch.log(pi)


def test_oracle_denoiser_samples_categorical_full_and_strided() -> None:
    pi = torch.tensor([0.1, 0.2, 0.3, 0.4])
    short, long = MaskAndReplaceDiffusion(4, 200), MaskAndReplaceDiffusion(4, 1000)
    for base, proc in ((short, short), (long, long.respaced(25))):
        gen = torch.Generator().manual_seed(5)
        x = proc.sample_prior((40, 100))
        for step in range(proc.num_steps - 1, -1, -1):
            t = torch.full((40,), step, dtype=torch.long)
            logits = _oracle_logits(base, pi, x, proc.model_timesteps[t])
            x = proc.p_sample(logits, x, t, generator=gen)
        assert int(x.max()) < 4
        freq = torch.bincount(x.flatten(), minlength=4).float() / x.numel()
        assert torch.allclose(freq, pi, atol=0.025), freq


def test_posterior_of_a_shared_step_is_cached_and_equal_to_the_uncached_one() -> None:
    """Sampling's batches share one step: outside autograd its matrices are computed once and
    give the same posterior, to the bit, as a batch of mixed steps (never cached)."""
    d = MaskAndReplaceDiffusion(4, 20)
    gen = torch.Generator().manual_seed(0)
    log_p0 = torch.log_softmax(torch.randn(3, 6, 4, generator=gen), dim=-1)
    xt = torch.randint(0, d.num_states, (3, 6), generator=gen)
    mixed = torch.tensor([5, 9, 5])
    with torch.enable_grad():
        reference = d.posterior_log_probs(log_p0, xt, torch.full((3,), 5))  # autograd on
    assert not d._posterior_cache
    with torch.inference_mode():
        first = d.posterior_log_probs(log_p0, xt, torch.full((3,), 5))
        assert len(d._posterior_cache) == 1
        again = d.posterior_log_probs(log_p0, xt, torch.full((3,), 5))
        mixed_out = d.posterior_log_probs(log_p0, xt, mixed)
        assert len(d._posterior_cache) == 1  # mixed steps are not cached
    assert torch.equal(first, reference) and torch.equal(again, reference)
    assert torch.equal(mixed_out[[0, 2]], reference[[0, 2]])
    assert not torch.equal(mixed_out[1], reference[1])
