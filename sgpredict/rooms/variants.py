"""The four parameterisations of the room-layer diffusion (the paper's Table 1).

Room labels ``z`` and traversability edges ``e`` are each diffused either

* discretely: categorical mask-and-replace noise (labels: 18 classes = 17 categories + empty,
  plus MASK; edges: 2 classes {absent, present}, plus MASK), loss = VQ-Diffusion's variational
  KL + auxiliary term; or
* continuously: a one-hot relaxation with Gaussian DDPM noise (labels: one-hot mapped to
  {-1, +1}^18, decoded by argmax; edges: {0, 1} -> {-1, +1}, decoded by sign), loss = MSE on the
  predicted noise.

The geometry ``x = (t, s)`` is always Gaussian. Loss weights (paper appendix): lambda_x = 1,
lambda_z = 0.25, lambda_e = 10 for discrete edges and 1 for continuous edges.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError


@dataclass(frozen=True)
class Variant:
    """One parameterisation: which of labels / edges are discrete."""

    name: str
    discrete_labels: bool
    discrete_edges: bool

    @property
    def lambda_x(self) -> float:
        """Weight of the geometry loss."""
        return 1.0

    @property
    def lambda_z(self) -> float:
        """Weight of the label loss."""
        return 0.25

    @property
    def lambda_e(self) -> float:
        """Weight of the edge loss: 10 for discrete edges, 1 for continuous edges."""
        return 10.0 if self.discrete_edges else 1.0

    @property
    def table_name(self) -> str:
        """The paper's row name, e.g. ``Cont. L + Disc. E``."""
        lab = "Disc. L" if self.discrete_labels else "Cont. L"
        edge = "Disc. E" if self.discrete_edges else "Cont. E"
        return f"{lab} + {edge}"


VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in (
        Variant("cont-label-disc-edge", discrete_labels=False, discrete_edges=True),
        Variant("disc-label-disc-edge", discrete_labels=True, discrete_edges=True),
        Variant("disc-label-cont-edge", discrete_labels=True, discrete_edges=False),
        Variant("cont-label-cont-edge", discrete_labels=False, discrete_edges=False),
    )
}

#: The paper's best variant, used for the bundled checkpoint.
DEFAULT_VARIANT = "cont-label-disc-edge"


def get_variant(name: str) -> Variant:
    """The variant called ``name``; InputError listing the choices otherwise."""
    try:
        return VARIANTS[name]
    except KeyError:
        raise InputError(
            f"unknown room variant {name!r}; choose one of {', '.join(VARIANTS)}"
        ) from None
