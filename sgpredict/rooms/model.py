"""The room-layer mixed-domain graph diffusion: noise processes + denoiser + joint loss.

:class:`RoomDiffusion` holds one :class:`~sgpredict.models.graph_transformer.GraphTransformer`
and the noise process of each domain (paper, "Graph Diffusion in Mixed Domains"):

* geometry ``x`` (B, N, 2 + D): Gaussian DDPM, epsilon prediction (or, ours, x_0 / v
  prediction with an SNR-clamped x_0 loss: ``geometry_target``);
* labels ``z``: mask-and-replace over 18 classes (discrete) or Gaussian on the {-1, +1}
  one-hot (continuous);
* edges ``e`` over the N(N-1)/2 upper-triangle pairs: mask-and-replace over {0, 1}
  (discrete) or Gaussian on {-1, +1} (continuous).

Training draws one time step t per sample, shared by all domains, noises each domain
independently, runs the network once on the joint noisy graph and sums the domain losses with
the paper's weights. Sampling runs the reverse chain of every domain from the same network
output; :class:`~sgpredict.rooms.conditioning.Condition` mixes known parts in at every step.

Network input per slot: the label state (one-hot over 18 classes + MASK, or the 18 noisy
continuous values), the noisy centre (2) and shape code (D); per pair: the edge state
(one-hot over {0, 1, MASK}, or the noisy value), and with ``pairwise_geometry`` (ours) the
absolute differences |x_i - x_j|, |y_i - y_j| of the two noisy centres and their distance.
Output per slot: 18 label logits (or label noise) followed by the geometry output (2 + D: the
noise, or x_0 / v); per pair: 2 edge logits (or edge noise).
Padding slots are diffused like any other slot (the empty label, zero geometry), so the node
mask of the network is all ones here: the number of rooms is itself generated.

Conditional denoiser (ours, ``observation=True``): the network also sees an
:class:`~sgpredict.rooms.observation.Observation`, per slot (B, N, F) and per pair (B, P, 3),
through zero-initialised input projections (see :mod:`sgpredict.rooms.observation` for the
layout). Training examples carry their observation (an all-zero one for condition-dropped
examples); sampling takes one, with an optional classifier-free guidance scale ``cfg_scale``
w: output = null + w (conditional - null) (w = 1: plain conditional). The paper's zero-shot
replacement (:class:`~sgpredict.rooms.conditioning.Condition`) works with or without it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from ..diffusion.base import reverse_chain
from ..diffusion.discrete import MaskAndReplaceDiffusion
from ..diffusion.gaussian import TARGETS, GaussianDiffusion, masked_mean
from ..models.graph_transformer import GraphTransformer, GraphTransformerConfig
from .encoding import (
    EMPTY_LABEL,
    MAX_ROOMS,
    NUM_LABEL_CLASSES,
    SlotBatch,
    symmetric_from_upper,
    upper_triangle,
)
from .guidance import LayoutGuidance
from .observation import EDGE_FEATURES, Observation, layout, layout_has_reference, node_features
from .variants import Variant

#: Number of edge classes of the discrete edge process: absent, present.
EDGE_CLASSES = 2
#: Pairwise geometry edge inputs: |dx|, |dy| and the distance of two slots' centres.
PAIRWISE_FEATURES = 3
#: Clamp of the predicted clean geometry (normalised centres and codes) in the reverse step.
GEOMETRY_CLIP = 1.5


@dataclass
class GraphState:
    """A (noisy) room graph G_t in the variant's own representation.

    ``labels``: (B, N) int64 in 0..18 (18 = MASK) for discrete labels, else (B, N, 18) float;
    ``geometry``: (B, N, 2 + D) float; ``edges``: (B, P) int64 in 0..2 (2 = MASK) for discrete
    edges, else (B, P) float, over the P = N(N-1)/2 upper-triangle pairs.
    """

    labels: Tensor
    geometry: Tensor
    edges: Tensor

    def clone(self) -> GraphState:
        return GraphState(self.labels.clone(), self.geometry.clone(), self.edges.clone())


@dataclass
class SampleOutput:
    """Clean samples G_0 decoded to class indices, with the last step's label scores.

    ``labels`` (B, N) in 0..17; ``label_scores`` (B, N, 18): the network's final belief about
    each slot's label (softmax for discrete labels, the predicted clean one-hot for continuous),
    used to pick a category for a room whose label is unknown but must not be empty;
    ``geometry`` (B, N, 2 + D); ``edges`` (B, N, N) int64 symmetric; ``edge_scores``
    (B, N, N) float symmetric: the network's belief that each pair is connected, p(e_0 = 1 |
    G_t) averaged over the last :data:`EDGE_SCORE_STEPS` reverse steps (used to rank the
    connections the decoder may add, :mod:`sgpredict.rooms.connectivity`).
    """

    labels: Tensor
    label_scores: Tensor
    geometry: Tensor
    edges: Tensor
    edge_scores: Tensor


#: Reverse steps (the last ones) over which :attr:`SampleOutput.edge_scores` is averaged.
EDGE_SCORE_STEPS = 10


def labels_to_continuous(labels: Tensor) -> Tensor:
    """(B, N) class indices -> (B, N, 18) one-hot mapped to {-1, +1}."""
    return 2.0 * F.one_hot(labels.clamp_min(0), NUM_LABEL_CLASSES).float() - 1.0


def edges_to_continuous(edges: Tensor) -> Tensor:
    """{0, 1} edge entries -> {-1, +1} floats."""
    return 2.0 * edges.float() - 1.0


class RoomDiffusion(nn.Module):
    """Joint denoiser and noise processes of the room layer for one :class:`Variant`."""

    def __init__(
        self,
        variant: Variant,
        latent_dim: int,
        max_rooms: int = MAX_ROOMS,
        num_steps: int = 1000,
        net: dict | None = None,
        padding_geometry_weight: float = 1.0,
        x0_loss_weight: float = 0.0,
        geometry_target: str = "eps",
        geometry_snr_clip: tuple[float, float] = (1.0, 5.0),
        pairwise_geometry: bool = False,
        centre_loss_weight: float = 1.0,
        observation: bool = False,
        reference: bool = False,
    ) -> None:
        super().__init__()
        self.variant = variant
        self.latent_dim = latent_dim
        self.max_rooms = max_rooms
        self.num_steps = num_steps
        self.geometry_dim = 2 + latent_dim
        # Padding geometry (zeros) is part of the diffused graph as in the paper; this weight
        # scales its share of the geometry loss (1 = paper, 0 = real rooms only).
        self.padding_geometry_weight = padding_geometry_weight
        # Ours, not the paper's (0 = the paper's variational loss only): weight of an extra
        # cross-entropy -log p_theta(x_0 | G_t) on discrete labels and edges, added inside each
        # domain's loss (so lambda_z / lambda_e still apply). The variational KL of
        # mask-and-replace gives a weak signal per step; DiGress trains on this cross-entropy
        # alone and D3PM's hybrid loss adds it, which makes a short CPU budget go much further.
        self.x0_loss_weight = float(x0_loss_weight)
        # What the geometry head predicts: "eps" (the paper's DDPM), or, ours, "x0" / "v". With
        # eps the loss is the noise MSE, i.e. SNR(t) x the x_0 error: almost all of it sits in
        # the last steps (where padding slots ask the network to amplify x_t ~100-fold) and
        # next to none where the layout is decided. For x0 / v the loss is the x_0 error
        # weighted by SNR(t) clamped to geometry_snr_clip = (lo, hi) ("min-SNR" above,
        # "truncated SNR" below), which spreads it over the whole chain.
        if geometry_target not in TARGETS:
            raise ValueError(f"geometry_target must be one of {TARGETS}, not {geometry_target!r}")
        self.geometry_target = geometry_target
        lo, hi = (float(v) for v in geometry_snr_clip)
        if not 0 <= lo <= hi:
            raise ValueError("geometry_snr_clip must be (lo, hi) with 0 <= lo <= hi")
        self.geometry_snr_clip = (lo, hi)
        # Ours: give every pair the axis-wise gaps of its two noisy centres as edge input. The
        # DiGress transformer only sees node features and traversability, so whether two rooms
        # overlap (|x_i - x_j| < (w_i + w_j) / 2 on both axes) has to be computed from products
        # of node features; with the gaps as input it is one comparison away.
        self.pairwise_geometry = bool(pairwise_geometry)
        # Ours: weight of each of the two centre channels against each shape-code channel in
        # the geometry loss (1 = the paper's plain mean over the 2 + D channels, where the
        # position is 2 of 34 numbers; D / 2 gives position and shape equal shares).
        if centre_loss_weight <= 0:
            raise ValueError("centre_loss_weight must be > 0")
        self.centre_loss_weight = float(centre_loss_weight)
        K = NUM_LABEL_CLASSES
        label_in = K + 1 if variant.discrete_labels else K
        edge_in = EDGE_CLASSES + 1 if variant.discrete_edges else 1
        edge_in += PAIRWISE_FEATURES if self.pairwise_geometry else 0
        edge_out = EDGE_CLASSES if variant.discrete_edges else 1
        # Ours: the conditional denoiser sees the observation through its own inputs, and with
        # ``reference`` also the retrieved layout of the input (observation.py).
        self.observation = bool(observation)
        if reference and not self.observation:
            raise ValueError("reference inputs need a conditional model (observation=True)")
        self.reference = bool(reference)
        net_kwargs = {k: v for k, v in (net or {}).items() if k not in _COND_KEYS}
        cfg = GraphTransformerConfig(
            node_in=label_in + self.geometry_dim,
            edge_in=edge_in,
            node_out=K + self.geometry_dim,
            edge_out=edge_out,
            cond_node_in=node_features(latent_dim, self.reference) if self.observation else 0,
            cond_edge_in=EDGE_FEATURES if self.observation else 0,
            **net_kwargs,
        )
        self.net = GraphTransformer(cfg)
        self.gauss = GaussianDiffusion(num_steps)
        self.label_process = (
            MaskAndReplaceDiffusion(K, num_steps) if variant.discrete_labels else None
        )
        self.edge_process = (
            MaskAndReplaceDiffusion(EDGE_CLASSES, num_steps) if variant.discrete_edges else None
        )

    # ------------------------------------------------------------------ representation
    @property
    def num_pairs(self) -> int:
        return self.max_rooms * (self.max_rooms - 1) // 2

    def clean_state(self, batch: SlotBatch) -> GraphState:
        """G_0 of a batch in this variant's representation."""
        rows, cols = upper_triangle(self.max_rooms, batch.edges.device)
        edges = batch.edges[:, rows, cols]  # (B, P) in {0, 1}
        labels = batch.labels.clamp_min(0)  # (B, N)
        return GraphState(
            labels=labels if self.variant.discrete_labels else labels_to_continuous(labels),
            geometry=batch.geometry,  # (B, N, 2 + D)
            edges=edges if self.variant.discrete_edges else edges_to_continuous(edges),
        )

    def _network_inputs(self, state: GraphState) -> tuple[Tensor, Tensor]:
        K, N = NUM_LABEL_CLASSES, self.max_rooms
        if self.variant.discrete_labels:
            lab = F.one_hot(state.labels, K + 1).float()  # (B, N, K+1)
        else:
            lab = state.labels  # (B, N, K)
        X = torch.cat([lab, state.geometry], dim=-1)  # (B, N, label_in + 2 + D)
        if self.variant.discrete_edges:
            e = F.one_hot(state.edges, EDGE_CLASSES + 1).float()  # (B, P, 3)
        else:
            e = state.edges[..., None]  # (B, P, 1)
        E = symmetric_from_upper(e, N)  # (B, N, N, edge states)
        if self.pairwise_geometry:
            c = state.geometry[..., :2]  # (B, N, 2) noisy centres
            gap = (c[:, :, None, :] - c[:, None, :, :]).abs()  # (B, N, N, 2), symmetric
            E = torch.cat([E, gap, gap.norm(dim=-1, keepdim=True)], dim=-1)  # (B, N, N, edge_in)
        return X, E

    def _observation_inputs(
        self, observation: Observation | None, batch: int, device
    ) -> tuple[Tensor | None, Tensor | None]:
        """Network conditioning inputs: nodes (B, N, F) and pairs (B, N, N, 3); all zeros
        ("nothing known") when ``observation`` is None; (None, None) for an unconditional
        model."""
        if not self.observation:
            return None, None
        if observation is None:
            observation = Observation.null(batch, self.max_rooms, self.latent_dim, self.reference)
        nodes = observation.nodes.to(device).float()  # (B, N, F)
        pairs = symmetric_from_upper(observation.edges.to(device).float(), self.max_rooms)
        return nodes, pairs  # (B, N, F), (B, N, N, 3)

    def observation_config(self) -> dict | None:
        """The observation layout stored with a conditional checkpoint (None: unconditional)."""
        return layout(self.latent_dim, self.reference) if self.observation else None

    def denoise(
        self, state: GraphState, model_t: Tensor, observation: Observation | None = None
    ) -> tuple[Tensor, Tensor, Tensor]:
        """Network outputs for G_t: label (B,N,18), geometry (B,N,2+D), edge (B,P,c) heads.

        ``model_t`` (B,) is the training-process timestep (0..T-1) of each sample;
        ``observation`` (conditional models only; None = nothing known) what is known.
        """
        X, E = self._network_inputs(state)
        t_in = model_t.to(X.device).float() / self.num_steps  # (B,) in [0, 1)
        cx, ce = self._observation_inputs(observation, X.shape[0], X.device)
        out_x, out_e = self.net(X, E, t_in, cond_x=cx, cond_e=ce)  # (B,N,18+G), (B,N,N,c)
        rows, cols = upper_triangle(self.max_rooms, X.device)
        K = NUM_LABEL_CLASSES
        return out_x[..., :K], out_x[..., K:], out_e[:, rows, cols]

    # ------------------------------------------------------------------ training
    def training_loss(
        self,
        batch: SlotBatch,
        generator: torch.Generator | None = None,
        observation: Observation | None = None,
    ) -> dict[str, Tensor]:
        """Joint loss of a batch: ``total`` and the per-domain means ``geometry``, ``labels``,
        ``edges`` (scalars). One t per sample, shared by all domains. ``observation``: what
        each example's network is told (conditional models; None = nothing known)."""
        v = self.variant
        x0 = self.clean_state(batch)
        B = batch.labels.shape[0]
        dev = batch.labels.device
        t = torch.randint(0, self.num_steps, (B,), generator=generator).to(dev)  # (B,)

        def gauss_noise(like: Tensor) -> Tensor:
            return torch.randn(like.shape, generator=generator).to(like.device)

        noise_g = gauss_noise(x0.geometry)
        xt_geom = self.gauss.q_sample(x0.geometry, t, noise_g)
        if v.discrete_labels:
            xt_lab = self.label_process.q_sample(x0.labels, t, generator)
        else:
            noise_l = gauss_noise(x0.labels)
            xt_lab = self.gauss.q_sample(x0.labels, t, noise_l)
        if v.discrete_edges:
            xt_edge = self.edge_process.q_sample(x0.edges, t, generator)
        else:
            noise_e = gauss_noise(x0.edges)
            xt_edge = self.gauss.q_sample(x0.edges, t, noise_e)
        out_lab, out_geom, out_edge = self.denoise(
            GraphState(xt_lab, xt_geom, xt_edge), t, observation
        )

        # Geometry: eps-MSE (or clamped-SNR x_0 MSE) per slot, padding slots weighted by
        # padding_geometry_weight.
        # Channel weights (G,): centres centre_loss_weight, codes 1, normalised to mean 1.
        channel_w = torch.ones(self.geometry_dim, device=dev)
        channel_w[:2] = self.centre_loss_weight
        channel_w = channel_w / channel_w.mean()
        if self.geometry_target == "eps":
            per_slot = ((out_geom - noise_g).pow(2) * channel_w).mean(dim=-1)  # (B, N)
        else:
            x0_hat = self.gauss.x0_from_output(xt_geom, t, out_geom, self.geometry_target)
            lo, hi = self.geometry_snr_clip
            snr_w = self.gauss.snr(t).clamp(lo, hi).to(x0_hat.dtype).to(dev)  # (B,)
            err = ((x0_hat - x0.geometry).pow(2) * channel_w).mean(dim=-1)  # (B, N)
            per_slot = err * snr_w[:, None]  # (B, N)
        w = torch.where(batch.occupied, 1.0, self.padding_geometry_weight)  # (B, N)
        loss_geom = (per_slot * w).sum(dim=1) / w.sum(dim=1).clamp_min(1e-8)  # (B,)
        if v.discrete_labels:
            loss_lab = self.label_process.training_loss(out_lab, x0.labels, xt_lab, t)  # (B,)
            if self.x0_loss_weight > 0:
                ce = F.cross_entropy(out_lab.transpose(1, 2), x0.labels, reduction="none")
                loss_lab = loss_lab + self.x0_loss_weight * ce.mean(dim=1)  # (B, N) -> (B,)
        else:
            loss_lab = masked_mean((out_lab - noise_l).pow(2), None)
        if v.discrete_edges:
            loss_edge = self.edge_process.training_loss(out_edge, x0.edges, xt_edge, t)
            if self.x0_loss_weight > 0:
                ce = F.cross_entropy(out_edge.transpose(1, 2), x0.edges, reduction="none")
                loss_edge = loss_edge + self.x0_loss_weight * ce.mean(dim=1)  # (B, P) -> (B,)
        else:
            loss_edge = masked_mean((out_edge[..., 0] - noise_e).pow(2), None)
        total = v.lambda_x * loss_geom + v.lambda_z * loss_lab + v.lambda_e * loss_edge  # (B,)
        return {
            "total": total.mean(),
            "geometry": loss_geom.mean().detach(),
            "labels": loss_lab.mean().detach(),
            "edges": loss_edge.mean().detach(),
        }

    def forward(
        self,
        batch: SlotBatch,
        generator: torch.Generator | None = None,
        observation: Observation | None = None,
    ) -> Tensor:
        """The scalar joint training loss (what data-parallel training differentiates)."""
        return self.training_loss(batch, generator, observation)["total"]

    # ------------------------------------------------------------------ sampling
    def processes(self, steps: int | None) -> dict[str, object]:
        """The (respaced) processes used for a ``steps``-step reverse chain."""
        n = self.num_steps if steps is None else int(steps)
        if n == self.num_steps:
            return {"gauss": self.gauss, "labels": self.label_process, "edges": self.edge_process}
        return {
            "gauss": self.gauss.respaced(n),
            "labels": None if self.label_process is None else self.label_process.respaced(n),
            "edges": None if self.edge_process is None else self.edge_process.respaced(n),
        }

    def prior(self, batch_size: int, generator: torch.Generator | None, device) -> GraphState:
        """G_T: all-MASK discrete parts and standard-normal continuous parts."""
        B, N, P, K = batch_size, self.max_rooms, self.num_pairs, NUM_LABEL_CLASSES

        def randn(*shape: int) -> Tensor:
            return torch.randn(shape, generator=generator).to(device)

        if self.variant.discrete_labels:
            labels = torch.full((B, N), K, dtype=torch.long, device=device)
        else:
            labels = randn(B, N, K)
        if self.variant.discrete_edges:
            edges = torch.full((B, P), EDGE_CLASSES, dtype=torch.long, device=device)
        else:
            edges = randn(B, P)
        return GraphState(labels, randn(B, N, self.geometry_dim), edges)

    def noised_like(
        self, clean: GraphState, level: int, procs: dict, generator: torch.Generator | None
    ) -> GraphState:
        """q(G_level | G_0 = clean) for conditioning, with discrete parts noised by replacement
        only (known entries are never masked, as MiDiffusion does); ``level`` < 0 = clean."""
        if level < 0:
            return clean
        B = clean.geometry.shape[0]
        t = torch.full((B,), level, dtype=torch.long)
        g = procs["gauss"]

        def q(x: Tensor) -> Tensor:
            noise = torch.randn(x.shape, generator=generator).to(x.device)
            return g.q_sample(x, t.to(x.device), noise)

        labels = (
            procs["labels"].q_sample_replace_only(clean.labels, t, generator)
            if self.variant.discrete_labels
            else q(clean.labels)
        )
        edges = (
            procs["edges"].q_sample_replace_only(clean.edges, t, generator)
            if self.variant.discrete_edges
            else q(clean.edges)
        )
        return GraphState(labels, q(clean.geometry), edges)

    @reverse_chain
    def sample(
        self,
        batch_size: int,
        steps: int | None = None,
        generator: torch.Generator | None = None,
        condition=None,
        device: torch.device | str = "cpu",
        geometry_eta: float = 1.0,
        geometry_eps_scale: float = 1.0,
        guidance: LayoutGuidance | None = None,
        init: GraphState | None = None,
        init_step: int | None = None,
        observation: Observation | None = None,
        cfg_scale: float = 1.0,
    ) -> SampleOutput:
        """Run the reverse chain (``steps`` respaced steps, default all T) for ``batch_size``
        graphs; with a :class:`~sgpredict.rooms.conditioning.Condition` the known parts are
        mixed in at every step (paper, Partial Conditioning). ``geometry_eta`` is the DDIM
        noise scale of the centres and shape codes (1: ancestral DDPM, 0: deterministic),
        ``geometry_eps_scale`` their epsilon scaling (1: none; see
        :meth:`GaussianDiffusion.p_sample_x0`). ``guidance`` (a
        :class:`~sgpredict.rooms.guidance.LayoutGuidance`) moves the clean geometry estimate of
        every step before the reverse step is taken from it. With ``init`` (a clean graph
        G_0 of ``batch_size`` scenes) the chain starts from q(G_s | init) at respaced step
        ``init_step`` = s instead of the prior (SDEdit, Meng et al. 2022): the network redraws
        the layout at that noise level (discrete parts noised by replacement only).

        ``observation`` (conditional models): what the network is told of each scene (B rows;
        None = nothing known, i.e. generation); ``cfg_scale`` w: classifier-free guidance,
        every output taken as null + w (conditional - null) (w = 1: the conditional output
        alone, one network call per step; otherwise two)."""
        if observation is not None and not self.observation:
            raise ValueError("this room model is unconditional: it takes no observation")
        if observation is not None and observation.batch_size != batch_size:
            raise ValueError(
                f"observation holds {observation.batch_size} scenes, batch_size is {batch_size}"
            )
        procs = self.processes(steps)
        g: GaussianDiffusion = procs["gauss"]  # type: ignore[assignment]
        n = g.num_steps
        first = n - 1
        if init is None:
            state = self.prior(batch_size, generator, device)
        else:
            first = n - 1 if init_step is None else int(init_step)
            if not 0 <= first < n:
                raise ValueError(f"init_step must lie in 0..{n - 1}, got {first}")
            state = self.noised_like(init, first, procs, generator)
        if condition is not None:
            state = condition.mix(self, state, first, procs, generator, final_steps=False)
        out_lab = torch.zeros(batch_size, self.max_rooms, NUM_LABEL_CLASSES, device=device)
        score_sum = torch.zeros(batch_size, self.max_rooms * (self.max_rooms - 1) // 2)
        score_sum = score_sum.to(device)  # (B, P)
        for i in reversed(range(first + 1)):
            t = torch.full((batch_size,), i, dtype=torch.long)
            model_t = g.model_timesteps[t]
            out_lab, out_geom, out_edge = self._guided_denoise(
                state, model_t, observation, cfg_scale
            )
            if i < EDGE_SCORE_STEPS:
                score_sum = score_sum + self._edge_probability(g, state.edges, t, out_edge)
            x0_geom = g.x0_from_output(state.geometry, t, out_geom, self.geometry_target)
            if guidance is not None and guidance.active(i, n):
                occupancy = 1.0 - self._empty_probability(g, state.labels, t, out_lab)
                belief = self._edge_probability(g, state.edges, t, out_edge)
                x0_geom = x0_geom.clamp(-GEOMETRY_CLIP, GEOMETRY_CLIP)
                fixed = held = None
                if condition is not None:  # input rooms at their clean geometry, never moved
                    fixed = (condition.known_rooms | condition.partial_rooms).to(x0_geom.device)
                    held = condition.known_rooms.to(x0_geom.device)
                    x0_geom = torch.where(held[..., None], condition.geometry0.to(x0_geom), x0_geom)
                    occupancy = torch.where(fixed, 1.0, occupancy)
                x0_geom = guidance(x0_geom, occupancy, belief, i, n, fixed=fixed, held=held)
            geom = g.p_sample_x0(
                state.geometry, t, x0_geom, generator, clip_x0=GEOMETRY_CLIP, eta=geometry_eta,
                eps_scale=geometry_eps_scale,
            )  # fmt: skip
            if self.variant.discrete_labels:
                labels = procs["labels"].p_sample(out_lab, state.labels, t, generator)
            else:
                labels = g.p_sample(state.labels, t, out_lab, generator, clip_x0=1.0)
            if self.variant.discrete_edges:
                edges = procs["edges"].p_sample(out_edge, state.edges, t, generator)
            else:
                edges = g.p_sample(state.edges, t, out_edge[..., 0], generator, clip_x0=1.0)
            state = GraphState(labels, geom, edges)
            if condition is not None:
                # rho in the last rho_steps of a 1000-step chain, by noise level (paper: 10).
                late = int(model_t[0]) < condition.rho_steps * self.num_steps / 1000.0
                state = condition.mix(
                    self, state, i - 1, procs, generator, final_steps=late or i == 0
                )
        if self.variant.discrete_labels:
            labels = state.labels.clamp_max(NUM_LABEL_CLASSES - 1)  # MASK never survives t = 0
            scores = torch.softmax(out_lab, dim=-1)
        else:
            labels = state.labels.argmax(dim=-1)
            scores = state.labels
        if self.variant.discrete_edges:
            e = state.edges.clamp_max(1)
        else:
            e = (state.edges > 0).long()
        return SampleOutput(
            labels=labels,
            label_scores=scores,
            geometry=state.geometry,
            edges=symmetric_from_upper(e, self.max_rooms),
            edge_scores=symmetric_from_upper(
                score_sum / min(first + 1, EDGE_SCORE_STEPS), self.max_rooms
            ),
        )

    def _guided_denoise(
        self,
        state: GraphState,
        model_t: Tensor,
        observation: Observation | None,
        cfg_scale: float,
    ) -> tuple[Tensor, Tensor, Tensor]:
        """:meth:`denoise`, with classifier-free guidance when ``cfg_scale`` != 1: the
        conditional and the null ("nothing known") outputs from one batched call of 2B, then
        null + w (cond - null) for each head (logits for discrete parts)."""
        if observation is None or float(cfg_scale) == 1.0:
            return self.denoise(state, model_t, observation)
        B = state.geometry.shape[0]
        both = GraphState(
            torch.cat([state.labels, state.labels]),
            torch.cat([state.geometry, state.geometry]),
            torch.cat([state.edges, state.edges]),
        )  # 2B graphs
        obs2 = Observation.concat([observation, observation.null_like()])
        outs = self.denoise(both, torch.cat([model_t, model_t]), obs2)
        w = float(cfg_scale)
        return tuple(o[B:] + w * (o[:B] - o[B:]) for o in outs)  # type: ignore[return-value]

    def _empty_probability(
        self, g: GaussianDiffusion, xt_labels: Tensor, t: Tensor, out_lab: Tensor
    ) -> Tensor:
        """p(slot empty | G_t) (B, N) from the label head's output (continuous labels: 1 where
        the clean estimate's largest entry is the empty class, else 0)."""
        if self.variant.discrete_labels:
            return torch.softmax(out_lab, dim=-1)[..., EMPTY_LABEL]
        x0 = g.x0_from_output(xt_labels, t, out_lab, "eps")  # (B, N, 18)
        return (x0.argmax(dim=-1) == EMPTY_LABEL).to(x0.dtype)

    def _edge_probability(
        self, g: GaussianDiffusion, xt_edges: Tensor, t: Tensor, out_edge: Tensor
    ) -> Tensor:
        """p(e_0 = 1 | G_t) (B, P) from the edge head's output (B, P, c); ``g`` the (respaced)
        Gaussian process of the chain (continuous edges: the clean estimate mapped to [0, 1])."""
        if self.variant.discrete_edges:
            return torch.softmax(out_edge, dim=-1)[..., 1]
        x0 = g.x0_from_output(xt_edges, t, out_edge[..., 0], "eps").clamp(-1.0, 1.0)
        return 0.5 * (x0 + 1.0)


#: Network config keys that RoomDiffusion derives itself (never taken from a stored config).
_COND_KEYS = ("cond_node_in", "cond_edge_in", "node_in", "edge_in", "node_out", "edge_out")


def with_replaced(state: GraphState, **fields: Tensor) -> GraphState:
    """A copy of ``state`` with some fields replaced."""
    return replace(state, **fields)


# ---------------------------------------------------------------------- configs
def room_model_config(model: RoomDiffusion, kind: str = "rooms", **extra) -> dict:
    """The JSON-like config that rebuilds ``model`` (what a checkpoint stores). A conditional
    model adds ``observation``: its feature layout (:func:`sgpredict.rooms.observation.layout`);
    an unconditional one's config is the same as before conditional models existed."""
    net = model.net.cfg.to_dict()
    for key in _COND_KEYS:
        net.pop(key, None)
    cfg = {
        "kind": kind,
        "variant": model.variant.name,
        "latent_dim": model.latent_dim,
        "max_rooms": model.max_rooms,
        "num_steps": model.num_steps,
        "padding_geometry_weight": model.padding_geometry_weight,
        "x0_loss_weight": model.x0_loss_weight,
        "geometry_target": model.geometry_target,
        "geometry_snr_clip": list(model.geometry_snr_clip),
        "pairwise_geometry": model.pairwise_geometry,
        "centre_loss_weight": model.centre_loss_weight,
        "net": net,
    }
    if model.observation:
        cfg["observation"] = model.observation_config()
    return {**cfg, **extra}


def room_model_from_config(cfg: dict) -> RoomDiffusion:
    """A freshly initialised :class:`RoomDiffusion` from a stored config (conditional when it
    records an ``observation`` layout, which must be the one this code builds)."""
    from .variants import get_variant

    obs = cfg.get("observation")
    model = RoomDiffusion(
        get_variant(str(cfg["variant"])),
        latent_dim=int(cfg["latent_dim"]),
        max_rooms=int(cfg.get("max_rooms", MAX_ROOMS)),
        num_steps=int(cfg.get("num_steps", 1000)),
        net=dict(cfg.get("net") or {}),
        padding_geometry_weight=float(cfg.get("padding_geometry_weight", 1.0)),
        x0_loss_weight=float(cfg.get("x0_loss_weight", 0.0)),
        geometry_target=str(cfg.get("geometry_target", "eps")),
        geometry_snr_clip=tuple(cfg.get("geometry_snr_clip", (1.0, 5.0))),
        pairwise_geometry=bool(cfg.get("pairwise_geometry", False)),
        centre_loss_weight=float(cfg.get("centre_loss_weight", 1.0)),
        observation=obs is not None,
        reference=obs is not None and layout_has_reference(dict(obs)),
    )
    if obs is not None and dict(obs) != model.observation_config():
        version = layout(model.latent_dim, model.reference)["version"]
        raise ValueError(
            "the stored observation layout is not the one this version builds "
            f"(version {dict(obs).get('version')!r}, this code {version})"
        )
    return model
