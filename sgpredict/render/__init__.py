"""Renderings of scene graphs.

* ``layout`` and ``overlay`` (:mod:`.layout`): pixel-exact Pillow images for evaluation and
  figures;
* ``graph`` and ``layered`` (:mod:`.figures`): matplotlib figures for people.
"""

from __future__ import annotations

from ..errors import InputError
from ..schema import SceneGraph

STYLES = ("layout", "overlay", "graph", "layered")


def render_png(
    scene: SceneGraph, style: str = "layout", size: int | None = None, **kwargs
) -> bytes:
    """PNG bytes of ``scene`` drawn in ``style`` (one of ``STYLES``)."""
    from .layout import png_bytes, render_layout, render_overlay

    if style == "layout":
        return png_bytes(render_layout(scene, size=size or 256, **kwargs))
    if style == "overlay":
        return png_bytes(render_overlay(scene, size=size or 256, **kwargs))
    if style in ("graph", "layered"):
        from .figures import render_graph_png, render_layered_png

        fn = render_graph_png if style == "graph" else render_layered_png
        return fn(scene, size=size or 900, **kwargs)
    raise InputError(f"unknown render style {style!r}; choose one of {', '.join(STYLES)}")


def __getattr__(name: str):
    """``render_layout``, ``render_overlay`` and ``png_bytes`` of :mod:`.layout`, imported on
    first use (Pillow is not needed to parse the command line)."""
    if name in ("png_bytes", "render_layout", "render_overlay"):
        from . import layout

        return getattr(layout, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["STYLES", "render_png", "render_layout", "render_overlay", "png_bytes"]
