"""Build hook: the wheel carries the top-level checkpoints/ and examples/ as package data.

The source tree keeps them at the top level; ``build_py`` copies the files that
``sgpredict.resources.PATTERNS`` names into ``sgpredict/_bundled/<folder>/`` of the build, where
:func:`sgpredict.resources.bundled_dir` finds them after a regular install. An editable
install copies nothing: it reads the source tree's folders.
"""

from __future__ import annotations

import ast
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent


def _literal(module: Path, name: str):
    """A module-level literal assignment of ``module`` (read without importing the package)."""
    for node in ast.parse(module.read_text(encoding="utf-8")).body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and t.id == name for t in targets):
                return ast.literal_eval(node.value)
    raise RuntimeError(f"{module}: no {name} assignment")


RESOURCES = ROOT / "sgpredict" / "resources.py"
PATTERNS: dict[str, tuple[str, ...]] = _literal(RESOURCES, "PATTERNS")
PACKAGE_FOLDER: str = _literal(RESOURCES, "PACKAGE_FOLDER")


def bundled_files() -> list[tuple[Path, str]]:
    """(source file, destination relative to the package) for every bundled file."""
    out = []
    for folder, patterns in PATTERNS.items():
        names = {p.name for pattern in patterns for p in (ROOT / folder).glob(pattern)}
        for name in sorted(names):
            out.append((ROOT / folder / name, f"{PACKAGE_FOLDER}/{folder}/{name}"))
    return out


class BuildPyWithBundled(build_py):
    """``build_py`` that also copies the bundled checkpoints and examples into the package."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        files = bundled_files()
        if not any(dest.endswith(".pt") for _, dest in files):
            raise RuntimeError("checkpoints/*.pt not found: the wheel would carry no models")
        for src, dest in files:
            target = Path(self.build_lib) / "sgpredict" / dest
            self.mkpath(str(target.parent))
            self.copy_file(str(src), str(target), preserve_mode=False)

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        outputs = super().get_outputs(include_bytecode=include_bytecode)
        if getattr(self, "editable_mode", False):
            return outputs
        return outputs + [
            str(Path(self.build_lib) / "sgpredict" / dest) for _, dest in bundled_files()
        ]


if __name__ == "__main__":  # how setuptools runs it; importing it (the tests) builds nothing
    setup(cmdclass={"build_py": BuildPyWithBundled})
