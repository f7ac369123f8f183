"""Completion with only some clean-up steps bounded by the reference footprint (a measurement).

``complete --footprint-prior bound`` keeps the new rooms inside the reference footprint (the
nearest training layout aligned to the input, with it) with four clean-up steps of the
``completion`` preset (:mod:`sgpredict.rooms.cleanup`): ``confine`` (new rooms cut to it,
one that would keep under a quarter of its area first moved), ``dock``, ``snap`` and
``fill`` (docking, wall snapping and notch filling that never take a room out of it). This
runs ``benchmarks/exp_completion.py --footprint-prior bound`` in this process with only the
steps named in ``--bounded`` bounded (``confine`` left out of the preset when not named; the
others then act as under ``guide``), every other argument passed through to it, so that
what each step gives and costs can be measured.

Usage:
    .venv/bin/python -m experiments.footprint_prior --bounded confine,fill -- synthetic \\
        --masked runs/val_masked --n 500 --threads 1 --methods diffusion --out runs/v500_NAME
"""

from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

from sgpredict.rooms import cleanup

ROOT = Path(__file__).resolve().parents[1]
STEPS = ("confine", "dock", "snap", "fill")


def bounded_preset(bounded: set[str]) -> tuple[cleanup.Step, ...]:
    """The ``completion`` preset with only the ``bounded`` steps reading the reference."""
    fill = cleanup.find(cleanup.PRESETS["completion"], cleanup.FillNotches)
    steps = cleanup.replace(
        "completion",
        cleanup.Dock(within_reference="dock" in bounded),
        cleanup.SnapWalls(within_reference="snap" in bounded),
        cleanup.FillNotches(max_area=fill.max_area, within_reference="fill" in bounded),
    )
    return steps if "confine" in bounded else cleanup.without(steps, cleanup.Confine)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bounded", default=",".join(STEPS), help=f"a subset of {STEPS}")
    parser.add_argument("rest", nargs=argparse.REMAINDER, help="-- then exp_completion's arguments")
    args = parser.parse_args()
    bounded = {s for s in args.bounded.split(",") if s}
    if bounded - set(STEPS):
        parser.error(f"--bounded: unknown step(s) {sorted(bounded - set(STEPS))}; use {STEPS}")
    cleanup.PRESETS["completion"] = bounded_preset(bounded)
    rest = args.rest[1:] if args.rest[:1] == ["--"] else args.rest
    sys.argv = ["exp_completion.py", *rest, "--footprint-prior", "bound"]
    runpy.run_path(str(ROOT / "benchmarks" / "exp_completion.py"), run_name="__main__")


if __name__ == "__main__":
    main()
