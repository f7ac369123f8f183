"""Behaviour pin: the same seed gives the same ``complete`` and ``generate`` output files.

A tiny untrained room model (``tests/data/pinned/rooms_tiny.pt``: one transformer layer, 10
slots, weights fixed in the file) with the bundled shape autoencoder, object model and
retrieval index. Its samples are chaotic layouts, so every clean-up step of the room layer
(belief filter, separation, connection, compaction, clipping, wall snapping, notch filling,
graph joining, best-of-K) has work to do. The outputs are compared with the golden files of
``tests/data/pinned/`` after timing metadata (any key naming seconds or time) is removed. The
objects of a case are compared only on a CPU whose object-network float results match those the
goldens were recorded with (``object_float_path.txt``); its rooms are compared everywhere.

To re-record after an intended change of behaviour: ``SGPREDICT_RECORD_PINNED=1 python -m
pytest tests/test_pinned_outputs.py`` (and say in the commit why the outputs changed).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
from pathlib import Path

import pytest

from sgpredict.checkpoints import bundled_checkpoint_dir

from .conftest import EXAMPLES, run_cli_inprocess

DATA = Path(__file__).parent / "data" / "pinned"
BUNDLED = bundled_checkpoint_dir()
SHARED = ("shape_ae.pt", "objects.pt", "retrieval_index.jsonl.gz")
RECORD = os.environ.get("SGPREDICT_RECORD_PINNED") == "1"

pytestmark = pytest.mark.skipif(
    not all((BUNDLED / name).is_file() for name in SHARED), reason="bundled checkpoints absent"
)

PARTIAL = str(EXAMPLES / "apartment_partial.json")
#: name -> (command line, output file name); ``{ck}`` is the checkpoint folder.
CASES = {
    "complete_diffusion": (
        ["complete", PARTIAL, "-k", "2", "--seed", "1", "--steps", "3", "--no-objects"],
        "out.jsonl",
    ),
    "complete_diffusion_count": (
        [
            "complete",
            PARTIAL,
            "-k",
            "2",
            "--seed",
            "1",
            "--steps",
            "3",
            "--no-objects",
            "--selection",
            "count",
        ],
        "out.jsonl",
    ),  # fmt: skip
    "complete_diffusion_raw": (
        ["complete", PARTIAL, "--seed", "2", "--steps", "3", "--no-objects", "--raw"],
        "out.json",
    ),
    "complete_diffusion_objects": (
        ["complete", PARTIAL, "--seed", "4", "--steps", "2"],
        "out.json",
    ),
    "complete_retrieval": (
        ["complete", PARTIAL, "-k", "2", "--seed", "1", "--steps", "2", "--method", "retrieval"],
        "out.jsonl",
    ),
    "generate": (
        "generate -n 3 --seed 1 --steps 3 --candidates 2 --no-objects".split(),
        "out.jsonl",
    ),
    "generate_raw": (
        ["generate", "-n", "2", "--seed", "3", "--steps", "3", "--no-objects", "--raw"],
        "out.jsonl",
    ),
}


#: Cases whose output holds predicted objects. The object network's float results differ in
#: the last bits between kinds of CPU (their vector units), and its reverse chain amplifies
#: that into other objects. Their rooms and connections are compared on every machine; their
#: objects only where :func:`object_float_path` matches the one recorded with the goldens.
WITH_OBJECTS = {"complete_diffusion_objects", "complete_retrieval"}
FLOAT_PATH = DATA / "object_float_path.txt"


@functools.cache
def object_float_path() -> str:
    """SHA-256 of a short reverse chain of the bundled object network on fixed input (computed
    once per test session)."""
    import torch

    from sgpredict.objects.predictor import ObjectPredictor

    predictor = ObjectPredictor.from_checkpoint(BUNDLED / "objects.pt")
    generator = torch.Generator().manual_seed(0)
    boundary = torch.rand(2, 256, 4, generator=generator) * 2 - 1  # (B, P, 4)
    out = predictor.model.sample(boundary, torch.tensor([0, 1]), steps=4, generator=generator)
    digest = hashlib.sha256(out.labels.numpy().tobytes())
    digest.update(out.geometry.numpy().tobytes())
    return digest.hexdigest()


def _rooms_only(text: str) -> str:
    """The scenes of :func:`normalised` text without their objects."""
    scenes = [json.loads(line) for line in text.splitlines() if line.strip()]
    for scene in scenes:
        scene.pop("objects", None)
        scene["metadata"].pop("objects_raw", None)
    return "\n".join(json.dumps(s, sort_keys=True) for s in scenes) + "\n"


def _without_timings(value):
    if isinstance(value, dict):
        return {
            k: _without_timings(v)
            for k, v in value.items()
            if "seconds" not in k.lower() and "time" not in k.lower()
        }
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def normalised(path: Path) -> str:
    """The scenes of an output file (.json or .jsonl), timing metadata removed, as JSON text."""
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".jsonl":
        scenes = [json.loads(line) for line in text.splitlines() if line.strip()]
    else:
        scenes = [json.loads(text)]
    return "\n".join(json.dumps(_without_timings(s), sort_keys=True) for s in scenes) + "\n"


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("pinned_checkpoints")
    shutil.copy(DATA / "rooms_tiny.pt", folder / "rooms.pt")
    for name in SHARED:
        (folder / name).symlink_to(BUNDLED / name)
    return folder


@pytest.mark.parametrize("case", list(CASES))
def test_outputs_are_pinned(case, checkpoints, tmp_path):
    args, name = CASES[case]
    out = tmp_path / name
    result = run_cli_inprocess(*args, "--checkpoints", str(checkpoints), "-o", str(out))
    assert result.returncode == 0, result.stderr
    got = normalised(out)
    assert '"predicted"' in got  # something was predicted
    golden = DATA / f"{case}.jsonl"
    if RECORD:
        golden.write_text(got, encoding="utf-8")
    assert golden.is_file(), f"no golden file {golden.name}: record with SGPREDICT_RECORD_PINNED=1"
    want = golden.read_text(encoding="utf-8")
    if case in WITH_OBJECTS:
        if RECORD:
            FLOAT_PATH.write_text(object_float_path() + "\n", encoding="utf-8")
        assert _rooms_only(got) == _rooms_only(want), f"{case}: rooms differ from {golden.name}"
        if object_float_path() != FLOAT_PATH.read_text(encoding="utf-8").strip():
            pytest.skip("objects recorded on a CPU whose float results differ; rooms compared")
    assert got == want, f"{case}: output differs from {golden.name}"


def test_batched_completion_is_pinned(checkpoints):
    from sgpredict.io.json import dumps_scene, load_scene
    from sgpredict.pipeline import Completer

    completer = Completer(checkpoints=checkpoints, steps=3, with_objects=False)
    scenes = completer.complete_many([load_scene(PARTIAL)] * 2, seed=5)
    got = "".join(
        json.dumps(_without_timings(json.loads(dumps_scene(s))), sort_keys=True) + "\n"
        for s in scenes
    )
    golden = DATA / "complete_many.jsonl"
    if RECORD:
        golden.write_text(got, encoding="utf-8")
    assert got == golden.read_text(encoding="utf-8"), "batched completion differs"
