"""The shared conventions of the noise processes: the reverse chain's inference mode."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from sgpredict.diffusion import reverse_chain


@dataclass
class _Out:
    values: torch.Tensor
    pair: tuple[torch.Tensor, int]
    name: str


def test_reverse_chain_runs_in_inference_mode_and_returns_ordinary_tensors() -> None:
    seen = {}

    @reverse_chain
    def sample(x: torch.Tensor) -> _Out:
        seen["inference"] = torch.is_inference_mode_enabled()
        y = x * 2.0
        return _Out(values=y, pair=(y + 1.0, 3), name="chain")

    x = torch.ones(3, requires_grad=True)
    out = sample(x)
    assert seen["inference"] and not torch.is_inference_mode_enabled()
    assert not out.values.is_inference() and not out.pair[0].is_inference()
    assert out.pair[1] == 3 and out.name == "chain"
    assert torch.equal(out.values, torch.full((3,), 2.0))
    out.values[0] = 5.0  # callers may edit the result in place
    out.pair[0].add_(1.0)
    assert float(out.values[0]) == 5.0 and torch.equal(out.pair[0], torch.full((3,), 4.0))
    assert not out.values.requires_grad  # nothing of the chain is recorded for autograd
