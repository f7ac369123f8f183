"""The bundled checkpoints and examples: found installed or in the source tree, carried by the
wheel's build hook, copied out by ``sgpredict examples``."""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sgpredict import resources
from sgpredict.checkpoints import bundled_checkpoint, bundled_checkpoint_dir
from sgpredict.errors import InputError
from sgpredict.io.json import load_scene
from sgpredict.objects.predictor import default_checkpoint

from .conftest import EXAMPLES, REPO, run_cli_inprocess


def _setup_module():
    spec = importlib.util.spec_from_file_location("sgpredict_setup", REPO / "setup.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # defines the hook; setup() only runs as __main__
    return module


def _manifest_names() -> list[str]:
    return list(json.loads((REPO / "checkpoints" / "manifest.json").read_text())["files"])


def test_source_tree_resolution(monkeypatch):
    monkeypatch.delenv("SGPREDICT_CHECKPOINTS", raising=False)
    assert resources.bundled_dir("checkpoints") == REPO / "checkpoints"
    assert bundled_checkpoint_dir() == REPO / "checkpoints"
    assert resources.bundled_dir("examples") == EXAMPLES
    assert default_checkpoint() == REPO / "checkpoints" / "objects.pt"
    names = [p.name for p in resources.bundled_examples()]
    assert "apartment_partial.json" in names
    for name in _manifest_names():
        assert bundled_checkpoint(name).is_file()
    with pytest.raises(ValueError):
        resources.bundled_dir("weights")


def test_installed_package_data_comes_first(tmp_path, monkeypatch):
    """An installed wheel's sgpredict/_bundled/ wins over the source tree."""
    monkeypatch.delenv("SGPREDICT_CHECKPOINTS", raising=False)
    package = tmp_path / "site-packages" / "sgpredict"
    (package / "_bundled" / "checkpoints").mkdir(parents=True)
    (package / "_bundled" / "examples").mkdir()
    (package / "_bundled" / "examples" / "only_here.json").write_text("{}")
    monkeypatch.setattr(resources.importlib.resources, "files", lambda name: package)
    assert bundled_checkpoint_dir() == package / "_bundled" / "checkpoints"
    assert [p.name for p in resources.bundled_examples()] == ["only_here.json"]
    with pytest.raises(InputError, match="bundled checkpoint missing"):
        bundled_checkpoint("rooms.pt")
    # the environment variable still overrides both
    monkeypatch.setenv("SGPREDICT_CHECKPOINTS", str(tmp_path))
    assert bundled_checkpoint_dir() == tmp_path


def test_build_hook_bundles_every_checkpoint_and_example():
    setup = _setup_module()
    assert setup.PATTERNS == resources.PATTERNS
    assert setup.PACKAGE_FOLDER == resources.PACKAGE_FOLDER
    dests = {dest for _, dest in setup.bundled_files()}
    for name in [*_manifest_names(), "manifest.json", "rooms_candidates.json"]:
        assert f"_bundled/checkpoints/{name}" in dests, name
    for example in EXAMPLES.glob("*.json"):
        assert f"_bundled/examples/{example.name}" in dests
    assert not any(dest.endswith(".py") for dest in dests)
    manifest_in = (REPO / "MANIFEST.in").read_text()
    for folder in resources.KINDS:  # the sdist carries them too
        assert f"recursive-include {folder}" in manifest_in


def test_one_version_source():
    import sgpredict

    pyproject = (REPO / "pyproject.toml").read_text()
    assert 'dynamic = ["version"]' in pyproject
    assert 'version = { attr = "sgpredict.__version__" }' in pyproject
    assert 'license = "MIT"' in pyproject
    assert isinstance(sgpredict.__version__, str) and sgpredict.__version__[0].isdigit()


def test_copy_examples(tmp_path):
    out = tmp_path / "ex"
    first = resources.copy_examples(out)
    assert {s for _, s in first} == {"written"}
    for path, _ in first:
        load_scene(path)  # a valid scene graph
        assert path.read_bytes() == (EXAMPLES / path.name).read_bytes()
    target = out / "apartment_partial.json"
    assert dict((p.name, s) for p, s in resources.copy_examples(out))[target.name] == "unchanged"
    target.write_text("mine")
    assert dict((p.name, s) for p, s in resources.copy_examples(out))[target.name] == "kept"
    assert target.read_text() == "mine"
    resources.copy_examples(out, force=True)
    assert target.read_bytes() == (EXAMPLES / target.name).read_bytes()
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="is a file"):
        resources.copy_examples(tmp_path / "file")


def test_examples_command(tmp_path):
    result = run_cli_inprocess("examples", str(tmp_path / "ex"), "--json")
    assert result.returncode == 0, result.stderr
    files = json.loads(result.stdout)["files"]
    assert {Path(f["path"]).name for f in files} == {p.name for p in EXAMPLES.glob("*.json")}
    assert all(f["status"] == "written" for f in files)


def _setuptools_major() -> int:
    try:
        import setuptools
    except ImportError:
        return 0
    return int(setuptools.__version__.split(".")[0])


@pytest.mark.slow
@pytest.mark.skipif(
    _setuptools_major() < 77, reason="needs setuptools>=77 here (scripts/wheel_check.sh builds)"
)
def test_wheel_carries_checkpoints_and_examples(tmp_path):
    """Build the real wheel (from a copy of the tree, no network) and read its file list."""
    import zipfile

    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "setup.py", "MANIFEST.in", "LICENSE", "README.md"):
        shutil.copy2(REPO / name, src / name)
    for folder in ("sgpredict", "checkpoints", "examples"):
        shutil.copytree(
            REPO / folder, src / folder, ignore=shutil.ignore_patterns("__pycache__", "_bundled")
        )
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            str(src),
            "--no-deps",
            "--no-build-isolation",
            "-w",
            str(tmp_path / "dist"),
            "-q",
        ],
        capture_output=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr.decode()[-2000:]
    wheel = next((tmp_path / "dist").glob("sgpredict-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for name in [*_manifest_names(), "manifest.json"]:
        assert f"sgpredict/_bundled/checkpoints/{name}" in names
    assert "sgpredict/_bundled/examples/apartment_partial.json" in names
    assert "sgpredict/resources.py" in names
    assert not any(n.startswith(("checkpoints/", "examples/", "tests/")) for n in names)


def test_missing_example_points_at_the_examples_command(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = run_cli_inprocess("render", "examples/apartment_partial.json", "-o", "x.png")
    assert result.returncode == 2
    assert "`sgpredict examples` copies the bundled examples" in result.stderr
    assert run_cli_inprocess("examples").returncode == 0
    result = run_cli_inprocess("render", "examples/apartment_partial.json", "-o", "x.png")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "x.png").stat().st_size > 0
