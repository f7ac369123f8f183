"""The ``query`` heat map (matplotlib, Agg backend): a probability grid over K completions.

The grid is drawn in metres over the completed layouts: every sample's room outlines faint,
the observed outline bold, with a colour bar, a metre scale bar and a title.
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..schema import SceneGraph  # noqa: E402
from .layout import observed_outlines  # noqa: E402

DPI = 100
SAMPLE_OUTLINE = "#4a4a4a"


def _closed(polygon) -> np.ndarray:
    pts = np.asarray(polygon, dtype=np.float64)  # (N, 2)
    return np.vstack([pts, pts[:1]])


def render_query_map(
    values: np.ndarray,
    extent: tuple[float, float, float, float],
    scenes: list[SceneGraph],
    title: str,
    colorbar_label: str,
    size: int = 900,
) -> bytes:
    """PNG bytes of ``values`` (H, W), row 0 at the top, covering ``extent`` =
    (x_min, x_max, y_min, y_max) in metres, drawn under ``scenes``' room outlines."""
    x0, x1, y0, y1 = extent
    fig, ax = plt.subplots(figsize=(size / DPI, size / DPI * 0.8), dpi=DPI)
    shown = np.ma.masked_less_equal(np.asarray(values, dtype=np.float64), 0.0)
    cmap = plt.get_cmap("YlOrRd").with_extremes(bad="white")
    image = ax.imshow(
        shown,
        extent=extent,
        origin="upper",
        cmap=cmap,
        vmin=0.0,
        vmax=1.0,
        interpolation="nearest",
        zorder=1,
    )
    alpha = max(0.08, min(0.5, 2.0 / max(1, len(scenes))))
    for scene in scenes:
        for room in scene.rooms:
            pts = _closed(room.polygon)
            ax.plot(
                pts[:, 0], pts[:, 1], color=SAMPLE_OUTLINE, linewidth=0.8, alpha=alpha, zorder=2
            )
    if scenes:
        for outline in observed_outlines(scenes[0]):
            pts = _closed(outline)
            ax.plot(pts[:, 0], pts[:, 1], color="black", linewidth=2.5, zorder=3)
    bar = fig.colorbar(image, ax=ax, fraction=0.04, pad=0.02)
    bar.set_label(colorbar_label)
    ax.set_aspect("equal")
    width = x1 - x0
    scale = 1.0 if width < 8 else 2.0 if width < 20 else 5.0
    pad = 0.04 * (y1 - y0) + 0.3
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0 - 2 * pad, y1)
    sx, sy = x0 + 0.3, y0 - 1.3 * pad
    ax.plot([sx, sx + scale], [sy, sy], color="black", linewidth=3, zorder=4)
    ax.text(sx + scale / 2, sy + 0.08, f"{scale:g} m", ha="center", va="bottom", fontsize=9)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI, metadata={"Software": None})
    plt.close(fig)
    return buffer.getvalue()
