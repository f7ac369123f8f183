"""Written files follow the umask like an ordinary ``open(..., "w")`` (not the temporary file's
0600), and a rewrite keeps the mode of the file it replaces."""

from __future__ import annotations

import os
import stat
import subprocess
import sys

import pytest

from sgpredict.data.splits import AtomicLineWriter
from sgpredict.io.files import atomic_write_bytes, atomic_write_text, current_umask
from sgpredict.io.json import dump_scene, load_scene

from .conftest import EXAMPLES, REPO

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")


def _mode(path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.fixture
def umask():
    old = os.umask(0o022)
    try:
        yield lambda mask: os.umask(mask)
    finally:
        os.umask(old)


@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_new_files_follow_the_umask(tmp_path, umask, mask, expected):
    umask(mask)
    assert current_umask() == mask
    atomic_write_bytes(tmp_path / "a.bin", b"x")
    atomic_write_text(tmp_path / "sub" / "b.txt", "y")
    dump_scene(load_scene(EXAMPLES / "apartment_partial.json"), tmp_path / "c.json")
    with AtomicLineWriter(tmp_path / "d.jsonl") as writer:
        writer.write("{}\n")
    for name in ("a.bin", "sub/b.txt", "c.json", "d.jsonl"):
        assert _mode(tmp_path / name) == expected, name
    assert not [p for p in tmp_path.rglob(".*") if p.is_file()]  # no temporary file left


def test_rewrite_keeps_the_replaced_files_mode(tmp_path, umask):
    umask(0o022)
    target = tmp_path / "out.json"
    atomic_write_text(target, "one")
    os.chmod(target, 0o640)
    atomic_write_text(target, "two")
    assert target.read_text() == "two"
    assert _mode(target) == 0o640


@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o077, 0o600)])
def test_cli_output_follows_the_umask(tmp_path, mask, expected):
    out = tmp_path / "partial.png"
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            "from sgpredict.cli import main; main()",
            "render",
            str(EXAMPLES / "apartment_partial.json"),
            "-o",
            str(out),
        ],
        capture_output=True,
        cwd=REPO,
        timeout=300,
        preexec_fn=lambda: os.umask(mask),
    )
    assert proc.returncode == 0, proc.stderr.decode()
    assert _mode(out) == expected
