"""Helpers shared by the room-layer benchmarks and experiments (import as a package:
``python -m benchmarks.NAME`` or ``python -m experiments.NAME`` from the repository root).

:data:`CLEANUPS` names the clean-ups ``benchmarks/cleanup_ablation.py`` compares; the other
helpers measure decoded scenes and read the layout-guidance flags.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import torch
from scipy.sparse.csgraph import connected_components

from sgpredict.geometry.compact import connected_gaps
from sgpredict.geometry.polygons import to_shapely
from sgpredict.metrics.graph import adjacency
from sgpredict.rooms.cleanup import (
    PRESETS,
    Align,
    BeliefFilter,
    Clip,
    Compact,
    FillNotches,
    JoinGraph,
    Separate,
    SnapWalls,
    Step,
    replace,
)
from sgpredict.rooms.model import SampleOutput

#: The clean-ups the ablation compares, by name: ordered lists of clean-up steps
#: (:mod:`sgpredict.rooms.cleanup`), each adding to the one before.
_SNAP = (Separate(), Compact(), Separate(), Clip(), SnapWalls())
CLEANUPS: dict[str, tuple[Step, ...]] = {
    "raw": (),
    "clip": (Clip(),),
    "separate": (Separate(), Clip()),
    "compact": (Separate(), Compact(), Separate(), Clip()),
    "snap": _SNAP,
    "belief": (BeliefFilter(), *_SNAP),
    "connect": PRESETS["completion"],
}
CLEANUPS.update({f"{k}+align": (Align(), *v) for k, v in list(CLEANUPS.items())})
CLEANUPS.update(
    {
        f"connect+align-clip{f}": replace(CLEANUPS["connect+align"], Separate(min_push_fraction=f))
        for f in (0.1, 0.3, 0.5)
    }
)
CLEANUPS.update(
    {
        f"connect+fill{a}": replace("generation", FillNotches(max_area=float(a)), JoinGraph())
        for a in (6, 8, 10, 20, 40)
    }
)
CLEANUPS["generate"] = PRESETS["generation"]  # notches filled, cycles broken, wall-first joins


def mean_connected_gap(scenes) -> float:
    gaps = []
    for s in scenes:
        index = {r.id: i for i, r in enumerate(s.rooms)}
        pairs = [(index[c.source], index[c.target]) for c in s.connections]
        gaps += connected_gaps([np.asarray(r.polygon) for r in s.rooms], pairs)
    return float(np.mean(gaps)) if gaps else float("nan")


def share_connected(scenes) -> float:
    """Share of scenes with rooms whose room graph is one component."""
    graphs = [adjacency(s) for s in scenes if s.rooms]
    return float(np.mean([connected_components(a)[0] == 1 for a in graphs]))


def mean_room_area(scenes) -> float:
    areas = [to_shapely(np.asarray(r.polygon)).area for s in scenes for r in s.rooms]
    return float(np.mean(areas)) if areas else float("nan")


def add_guidance_arguments(ap: argparse.ArgumentParser) -> None:
    """The ``--guide-*`` flags of layout guidance (all off by default)."""
    ap.add_argument(
        "--guide-overlap",
        type=float,
        default=0.0,
        help="layout guidance: share of box overlaps removed per step (0: off)",
    )
    ap.add_argument(
        "--guide-attract",
        type=float,
        default=0.0,
        help="layout guidance: share of gaps of believed connections closed per step",
    )
    ap.add_argument(
        "--guide-gravity",
        type=float,
        default=0.0,
        help="layout guidance: pull towards the layout's mean centre per step",
    )
    ap.add_argument(
        "--guide-last",
        type=float,
        default=1.0,
        help="layout guidance acts in this last fraction of the reverse steps",
    )
    ap.add_argument(
        "--guide-free",
        type=float,
        default=0.0,
        help="layout guidance stops for this last fraction of the reverse steps",
    )
    ap.add_argument("--guide-iters", type=int, default=1)
    ap.add_argument(
        "--guide-contact",
        type=float,
        default=0.0,
        help="layout guidance: attraction also between rooms facing across a gap below this (m)",
    )


def guidance_settings(args: argparse.Namespace) -> dict | None:
    """The :class:`LayoutGuidance` fields of the ``--guide-*`` flags (None: unguided)."""
    if not (args.guide_overlap > 0 or args.guide_attract > 0 or args.guide_gravity > 0):
        return None
    return {"overlap": args.guide_overlap, "attract": args.guide_attract,
            "gravity": args.guide_gravity, "last_fraction": args.guide_last,
            "free_fraction": args.guide_free, "iterations": args.guide_iters,
            "contact_range": args.guide_contact}  # fmt: skip


def concat_samples(parts: list[SampleOutput]) -> SampleOutput:
    """One :class:`SampleOutput` from batches of them, in order."""
    return SampleOutput(
        **{
            f.name: torch.cat([getattr(p, f.name) for p in parts])
            for f in dataclasses.fields(SampleOutput)
        }
    )
