"""sgpredict: 3D scene graph prediction from partially observed environments.

The Python API (docs/api.md)::

    from sgpredict import Completer, load_scene, save_scene

    scene = load_scene("examples/apartment_partial.json")
    hypotheses = Completer().complete(scene, samples=8, seed=0)
    save_scene(hypotheses[0], "completed.json")

The names below are imported on first use (module ``__getattr__``), so ``import sgpredict``
loads neither torch nor the models.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_EXPORTS: dict[str, str] = {
    "Completer": "sgpredict.pipeline",
    "SceneGraph": "sgpredict.schema",
    "check_scene": "sgpredict.schema",
    "InputError": "sgpredict.errors",
    "SgpredictError": "sgpredict.errors",
    "load_scene": "sgpredict.io.json",
    "load_scenes": "sgpredict.io.json",
    "parse_scene": "sgpredict.io.json",
    "dumps_scene": "sgpredict.io.json",
    "save_scene": "sgpredict.api",
    "render_scene": "sgpredict.api",
    "evaluate": "sgpredict.api",
    "query_scenes": "sgpredict.api",
}

__all__ = [
    "Completer",
    "InputError",
    "SceneGraph",
    "SgpredictError",
    "__version__",
    "check_scene",
    "dumps_scene",
    "evaluate",
    "load_scene",
    "load_scenes",
    "parse_scene",
    "query_scenes",
    "render_scene",
    "save_scene",
]

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from .api import evaluate, query_scenes, render_scene, save_scene
    from .errors import InputError, SgpredictError
    from .io.json import dumps_scene, load_scene, load_scenes, parse_scene
    from .pipeline import Completer
    from .schema import SceneGraph, check_scene


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'sgpredict' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
