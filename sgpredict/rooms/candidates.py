"""Best-of-K: which of K candidate layouts to keep (ours).

**Generation** keeps the most compact of K cleaned-up candidates, for its room count.

A generated layout the clean-up could not make compact is a poor sample: apartments tile a
compact footprint (the synthetic ones cover 97 % of their bounding box, the bundled model's
cleaned samples 73 %). Sampling K layouts per scene and keeping the most compact one makes
the set look far more like real plans (docs/results.md, "Unconditioned generation"), but
compactness falls with the number of rooms, so keeping the plain maximum favours small
layouts (rooms per scene 7.07 -> 6.66 at K = 4, room-count KL 2.7 -> 8.2).

The score is therefore the candidate's compactness *ranked among the model's own samples with
as many rooms* (the empirical CDF per room count, from a calibration set of the same model and
clean-up, :class:`CandidateCalibration`): every candidate's rank is uniform whatever its room
count, so the kept candidate's room count has the model's distribution, and within a count the
most compact wins. Without a calibration only candidates with as many rooms as the first are
compared (also count-neutral, but fewer candidates take part).

The calibration is a small JSON file next to the room checkpoint (``rooms_candidates.json``),
bound to the checkpoint by its SHA-256 and made by ``python -m tools.calibrate_candidates``.

**Completion** chooses from the network's samples before any is decoded, by one of two rules
(:data:`SELECTIONS`):

* ``footprint`` (the default where a reference is at hand): of the candidates within
  :data:`COUNT_SLACK` rooms of the median room count, the one whose footprint agrees best
  with a reference footprint (:func:`footprint_agreement_candidate`). The product's
  reference is the footprint of the training layout that best fits the observed rooms,
  aligned to them (the retrieval index of the checkpoint folder,
  :meth:`sgpredict.baselines.retrieval.RetrievalCompleter.reference_footprint`): a real
  building around what was seen. A candidate's footprint is estimated from its slots before
  decoding (the box of each new or partial room's decoded boundary, with the input's rooms,
  :meth:`sgpredict.rooms.decoding.SlotDecoder.footprint_estimates`). The network's samples
  place the unseen rooms in very different places: on masked validation inputs the best of
  8 overlaps the true building far more than the first of median count (footprint IoU 0.61
  against 0.40), and the reference finds part of that (0.43 with 3 candidates, against 0.40
  for the median count; docs/results.md, "Best of 3 by footprint, the default");
* ``count``: the candidate whose room count is the median of the K samples' counts
  (:func:`median_count_candidate`). The samples' counts are right on average but spread,
  and the median of K minimises the expected absolute count error.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Literal, Protocol

import numpy as np
import shapely
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from ..geometry.footprint import footprint_compactness
from ..schema import SceneGraph

FORMAT = "sgpredict.candidate_calibration"
FILENAME = "rooms_candidates.json"

#: Candidates sampled per completion by default, whichever the rule.
COMPLETION_CANDIDATES = 3
#: Rooms a candidate's count may differ from the median of the K counts and still be kept by
#: the ``footprint`` rule.
COUNT_SLACK = 1
#: The completion selection rules (module docstring).
SELECTIONS = ("footprint", "count")


class FootprintReference(Protocol):
    """What the ``footprint`` rule needs: a reference footprint of a partial scene."""

    def reference_footprint(self, scene: SceneGraph) -> BaseGeometry | None:
        """The footprint (metres, the scene's frame) a completion of ``scene`` should cover,
        or None when there is none to give."""
        ...


class CandidateCalibration(BaseModel):
    """Quantiles of the compactness of a room model's cleaned samples, per room count."""

    model_config = ConfigDict(extra="forbid")

    format: Literal["sgpredict.candidate_calibration"] = FORMAT
    version: Literal[1] = 1
    checkpoint_sha256: str = Field(min_length=64, max_length=64)
    candidates: int = Field(ge=1, le=64, description="the default K of best-of-K generation")
    scenes: int = Field(ge=1, description="calibration samples")
    made_by: str
    settings: dict[str, float | int | bool | str | None] = {}
    #: room count -> ascending quantiles of the compactness (in [0, 1]) of samples with it
    compactness: dict[int, list[float]]

    @field_validator("compactness")
    @classmethod
    def _sorted(cls, v: dict[int, list[float]]) -> dict[int, list[float]]:
        if not v:
            raise ValueError("needs at least one room count")
        for count, q in v.items():
            if len(q) < 2 or any(b < a for a, b in zip(q, q[1:], strict=False)):
                raise ValueError(f"quantiles of room count {count} must be >= 2 ascending values")
            if q[0] < 0 or q[-1] > 1:
                raise ValueError(f"quantiles of room count {count} must lie in [0, 1]")
        return v

    def rank(self, count: int, compactness: float) -> float:
        """Share of the calibration samples with ``count`` rooms (the nearest count that has
        quantiles) that are less compact, ties counted half, in [0, 1]."""
        counts = np.array(sorted(self.compactness))
        nearest = int(counts[np.argmin(np.abs(counts - count))])
        q = np.asarray(self.compactness[nearest])
        return float(((q < compactness).sum() + 0.5 * (q == compactness).sum()) / len(q))


def build_calibration(
    scenes: Sequence[Sequence[np.ndarray]],
    checkpoint_sha256: str,
    candidates: int,
    made_by: str,
    settings: dict | None = None,
    quantiles: int = 41,
    min_samples: int = 20,
) -> CandidateCalibration:
    """A calibration from the room polygons of cleaned samples (one list of (V, 2) arrays per
    scene): ``quantiles`` evenly spaced quantiles of the compactness of each room count with
    at least ``min_samples`` samples."""
    by_count: dict[int, list[float]] = {}
    for polys in scenes:
        by_count.setdefault(len(polys), []).append(footprint_compactness(polys))
    table = {
        c: [round(float(x), 6) for x in np.quantile(v, np.linspace(0, 1, quantiles))]
        for c, v in sorted(by_count.items())
        if len(v) >= min_samples and c > 0
    }
    if not table:
        raise InputError(f"no room count has {min_samples} calibration samples")
    return CandidateCalibration(
        checkpoint_sha256=checkpoint_sha256,
        candidates=candidates,
        scenes=len(scenes),
        made_by=made_by,
        settings=dict(settings or {}),
        compactness=table,
    )


def load_calibration(path: str | Path) -> CandidateCalibration:
    """Read a calibration file (InputError with one line when it is not one)."""
    p = Path(path)
    try:
        return CandidateCalibration.model_validate_json(p.read_text())
    except OSError as exc:
        raise InputError(f"cannot read candidate calibration {p}: {exc.strerror}") from exc
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first["loc"])
        raise InputError(f"{p} is not a candidate calibration: {where}: {first['msg']}") from exc


def candidate_scores(
    layouts: Sequence[Sequence[np.ndarray]], calibration: CandidateCalibration | None
) -> tuple[list[float], list[float], str]:
    """(scores, compactness, rule) of candidate layouts (room polygons each): the higher the
    score the better; rule ``count_rank`` with a calibration, else ``same_count`` (-1 for a
    candidate with another room count than the first)."""
    comp = [footprint_compactness(p) for p in layouts]
    if calibration is not None:
        return (
            [calibration.rank(len(p), c) for p, c in zip(layouts, comp, strict=True)],
            comp,
            ("count_rank"),
        )
    first = len(layouts[0]) if layouts else 0
    scores = [c if len(p) == first else -1.0 for p, c in zip(layouts, comp, strict=True)]
    return scores, comp, "same_count"


def pick_candidate(
    tried: Sequence[SceneGraph], calibration: CandidateCalibration | None
) -> SceneGraph:
    """The best of the candidate layouts ``tried`` of one scene (:func:`candidate_scores`; the
    first on ties), its ``metadata.room_predictor.candidates`` saying how it was chosen."""
    if len(tried) == 1:
        return tried[0]
    layouts = [[np.asarray(r.polygon, dtype=np.float64) for r in s.rooms] for s in tried]
    scores, comp, rule = candidate_scores(layouts, calibration)
    best = max(range(len(tried)), key=lambda j: (scores[j], comp[j], -j))
    chosen = tried[best]
    meta = dict(chosen.metadata)
    info = dict(meta.get("room_predictor", {}))
    info["candidates"] = {
        "count": len(tried),
        "chosen": best,
        "rule": rule,
        "score": [round(float(x), 4) for x in scores],
        "compactness": [round(float(x), 4) for x in comp],
    }
    meta["room_predictor"] = info
    return chosen.model_copy(update={"metadata": meta})


def median_count_candidate(room_counts: Sequence[int]) -> int:
    """Index of the candidate to keep among completions with ``room_counts`` rooms: the first
    whose count is the median (the lower median for an even number of candidates)."""
    if not room_counts:
        raise ValueError("no candidates")
    counts = np.asarray(room_counts)
    median = np.sort(counts)[(len(counts) - 1) // 2]
    return int(np.flatnonzero(counts == median)[0])


def footprint_agreement(estimates: Sequence[BaseGeometry], reference: BaseGeometry) -> list[float]:
    """IoU of each candidate's footprint estimate with the reference footprint."""
    out = []
    for est in estimates:
        union = shapely.union(est, reference).area
        inter = shapely.intersection(est, reference).area
        out.append(0.0 if union <= 1e-12 else float(inter / union))
    return out


def footprint_agreement_candidate(
    estimates: Sequence[BaseGeometry],
    reference: BaseGeometry,
    room_counts: Sequence[int] | None = None,
) -> tuple[int, list[float]]:
    """(index, agreements): the candidate whose footprint estimate has the highest IoU with
    ``reference`` (the first on ties) and every candidate's IoU. With ``room_counts``, only
    candidates within :data:`COUNT_SLACK` rooms of the median count
    (:func:`median_count_candidate`) take part."""
    if not estimates:
        raise ValueError("no candidates")
    agree = footprint_agreement(estimates, reference)
    eligible = list(range(len(estimates)))
    if room_counts is not None:
        median = room_counts[median_count_candidate(room_counts)]
        eligible = [j for j in eligible if abs(room_counts[j] - median) <= COUNT_SLACK]
    return max(eligible, key=lambda j: (agree[j], -j)), agree
