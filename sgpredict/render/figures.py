"""Figures for people (matplotlib, Agg backend): ``graph`` and ``layered``.

* ``graph``: rooms filled by category and labelled, traversability drawn between room
  centres (solid observed, dashed predicted), objects as oriented boxes filled with a colour
  per object category (:func:`object_colour`), observed ones with a solid black outline,
  predicted ones hatched with a dashed outline; legends of the room and the object categories
  shown, and a metre scale bar.
* ``layered``: a 3D view of the hierarchy like the paper's Figure 1c: floor plan at the bottom,
  object footprints above it (category colours; observed solid outline, predicted dashed
  outline and a cross at the centre), room nodes above them and the building node on top,
  with parent edges; a legend of the object categories shown.
"""

from __future__ import annotations

import io
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.patches import Polygon as PolygonPatch  # noqa: E402

from ..schema import SceneGraph, SceneObject  # noqa: E402
from ..vocab import OBJECT_INDEX  # noqa: E402
from .layout import room_colour  # noqa: E402

DPI = 100
PREDICTED_HATCH = "////"


def object_colour(label: str) -> tuple[float, float, float]:
    """A distinct colour per object category (matplotlib's tab20 then tab20b, by category
    index in :data:`sgpredict.vocab.OBJECT_LABELS`)."""
    i = OBJECT_INDEX.get(label, 0)
    cmap = plt.get_cmap("tab20" if i < 20 else "tab20b")
    return tuple(cmap(i % 20)[:3])  # type: ignore[return-value]


def _object_legend(scene: SceneGraph) -> list:
    """Legend handles: one per object category in ``scene``, then observed vs predicted."""
    labels = sorted({o.label for o in scene.objects}, key=lambda k: OBJECT_INDEX.get(k, 0))
    handles: list = [
        Patch(facecolor=object_colour(k), edgecolor="black", label=k.replace("_", " "))
        for k in labels
    ]
    if scene.objects:
        handles += [
            Patch(facecolor="white", edgecolor="black", linewidth=1.2, label="observed object"),
            Patch(
                facecolor="white",
                edgecolor="black",
                hatch=PREDICTED_HATCH,
                linestyle="--",
                label="predicted object",
            ),
        ]
    return handles


def _rgb(colour: tuple[int, int, int]) -> tuple[float, float, float]:
    return tuple(c / 255.0 for c in colour)  # type: ignore[return-value]


def object_corners(obj: SceneObject) -> np.ndarray:
    """The 4 floor corners (4, 2) of an object's oriented box."""
    hx, hy = obj.size[0] / 2.0, obj.size[1] / 2.0
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])  # (4, 2)
    c, s = math.cos(obj.yaw), math.sin(obj.yaw)
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.asarray(obj.position[:2])


def _room_centres(scene: SceneGraph) -> dict[str, tuple[float, float]]:
    from shapely.geometry import Polygon

    centres = {}
    for room in scene.rooms:
        poly = Polygon(room.polygon)
        p = poly.representative_point() if poly.is_valid else poly.centroid
        centres[room.id] = (p.x, p.y)
    return centres


def _finish(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI, metadata={"Software": None})
    plt.close(fig)
    return buffer.getvalue()


def render_graph_png(scene: SceneGraph, size: int = 900) -> bytes:
    """The ``graph`` style as PNG bytes (``size`` x ``size`` pixels)."""
    fig, ax = plt.subplots(figsize=(size / DPI, size / DPI), dpi=DPI)
    centres = _room_centres(scene)
    labels_seen: dict[str, tuple[int, int, int]] = {}
    # paler floors when objects are drawn on them, so the object colours stand out
    alpha = {False: 0.4, True: 0.25} if scene.objects else {False: 0.75, True: 0.45}
    for room in scene.rooms:
        colour = room_colour(room.label)
        labels_seen[room.label or "unknown"] = colour
        predicted = room.status == "predicted"
        ax.add_patch(
            PolygonPatch(
                room.polygon,
                closed=True,
                facecolor=(*_rgb(colour), alpha[predicted]),
                edgecolor="black",
                linewidth=1.0,
                linestyle="--" if predicted else "-",
            )
        )
        if room.observed_polygon is not None:
            ax.add_patch(
                PolygonPatch(
                    room.observed_polygon, closed=True, fill=False, edgecolor="black", linewidth=2
                )
            )
        cx, cy = centres[room.id]
        name = (room.label or "unknown").replace("_", " ")
        ax.text(cx, cy, f"{name}\n{room.id}", ha="center", va="center", fontsize=7, zorder=5)
    for edge in scene.connections:
        if edge.source in centres and edge.target in centres:
            (x0, y0), (x1, y1) = centres[edge.source], centres[edge.target]
            ax.plot(
                [x0, x1],
                [y0, y1],
                color="black",
                linewidth=1.5,
                linestyle="-" if edge.status == "observed" else "--",
                marker="o",
                markersize=4,
                zorder=4,
            )
    # observed first, predicted on top; within each the lowest box top first
    order = sorted(
        scene.objects,
        key=lambda o: (o.status != "observed", o.position[2] + o.size[2] / 2.0, o.id),
    )
    for obj in order:
        predicted = obj.status != "observed"
        ax.add_patch(
            PolygonPatch(
                object_corners(obj),
                closed=True,
                facecolor=(*object_colour(obj.label), 0.9),
                edgecolor="black",
                hatch=PREDICTED_HATCH if predicted else None,
                linewidth=0.6 if predicted else 1.2,
                linestyle="--" if predicted else "-",
                zorder=3,
            )
        )
    ax.set_aspect("equal")
    ax.autoscale_view()
    if scene.rooms:
        pts = np.concatenate([np.asarray(r.polygon) for r in scene.rooms])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        pad = 0.05 * max(hi - lo) + 0.5
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad * 2, hi[1] + pad)
        # Metre scale bar, bottom left.
        bar = 1.0 if (hi - lo).max() < 8 else 2.0
        x0, y0 = lo[0], lo[1] - pad * 1.4
        ax.plot([x0, x0 + bar], [y0, y0], color="black", linewidth=3)
        ax.text(x0 + bar / 2, y0 + 0.1, f"{bar:g} m", ha="center", va="bottom", fontsize=8)
    handles = [
        Patch(facecolor=(*_rgb(c), alpha[False]), edgecolor="black", label=name.replace("_", " "))
        for name, c in sorted(labels_seen.items())
    ]
    handles += [
        Line2D([], [], color="black", linestyle="-", label="connection (observed)"),
        Line2D([], [], color="black", linestyle="--", label="connection (predicted)"),
    ]
    rooms_legend = ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, title="rooms"
    )
    ax.add_artist(rooms_legend)
    object_handles = _object_legend(scene)
    if object_handles:
        ax.legend(
            handles=object_handles,
            loc="lower left",
            bbox_to_anchor=(1.0, 0.0),
            fontsize=6,
            title="objects",
            ncol=1 if len(object_handles) <= 18 else 2,
        )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    title = scene.building.name or scene.building.id
    ax.set_title(f"{title}: {len(scene.rooms)} rooms, {len(scene.objects)} objects")
    fig.tight_layout()
    return _finish(fig)


def render_layered_png(scene: SceneGraph, size: int = 900) -> bytes:
    """The ``layered`` style: building over rooms over objects over the floor plan."""
    fig = plt.figure(figsize=(size / DPI, size / DPI), dpi=DPI)
    ax = fig.add_subplot(projection="3d")
    ax.computed_zorder = False  # draw in layer order: floor, objects, edges and nodes
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    extent = 1.0
    if scene.rooms:
        pts = np.concatenate([np.asarray(r.polygon) for r in scene.rooms])
        extent = float(max(pts.max(axis=0) - pts.min(axis=0)))
    z_objects, z_rooms, z_building = 0.15 * extent, 0.45 * extent, 0.75 * extent
    centres = _room_centres(scene)
    polys, colours = [], []
    for room in scene.rooms:
        polys.append([(x, y, 0.0) for x, y in room.polygon])
        alpha = 0.45 if room.status == "predicted" else 0.8
        colours.append((*_rgb(room_colour(room.label)), alpha))
    if polys:
        ax.add_collection3d(
            Poly3DCollection(
                polys, facecolors=colours, edgecolors="black", linewidths=0.5, zorder=1
            )
        )
    feet, face, edge_styles = [], [], []
    for obj in scene.objects:
        feet.append([(x, y, z_objects) for x, y in object_corners(obj)])
        face.append((*object_colour(obj.label), 0.9))
        edge_styles.append("-" if obj.status == "observed" else "--")
    if feet:
        ax.add_collection3d(
            Poly3DCollection(
                feet,
                facecolors=face,
                edgecolors="black",
                linewidths=[1.0 if st == "-" else 0.6 for st in edge_styles],
                linestyles=edge_styles,
                shade=False,
                zorder=2,
            )
        )
    for obj in scene.objects:
        x, y = obj.position[0], obj.position[1]
        if obj.status != "observed":
            ax.scatter([x], [y], [z_objects], color="black", marker="x", s=10, depthshade=False)
        if obj.room in centres:
            rx, ry = centres[obj.room]
            ax.plot([x, rx], [y, ry], [z_objects, z_rooms], color="grey", linewidth=0.4)
    bx = by = 0.0
    if centres:
        bx = float(np.mean([c[0] for c in centres.values()]))
        by = float(np.mean([c[1] for c in centres.values()]))
    for room in scene.rooms:
        rx, ry = centres[room.id]
        ax.scatter(
            [rx],
            [ry],
            [z_rooms],
            color=_rgb(room_colour(room.label)),
            s=60,
            edgecolors="black",
            depthshade=False,
        )
        ax.plot([rx, rx], [ry, ry], [0.0, z_rooms], color="lightgrey", linewidth=0.4, linestyle=":")
        ax.plot([rx, bx], [ry, by], [z_rooms, z_building], color="black", linewidth=0.6)
    for edge in scene.connections:
        if edge.source in centres and edge.target in centres:
            (x0, y0), (x1, y1) = centres[edge.source], centres[edge.target]
            ax.plot(
                [x0, x1],
                [y0, y1],
                [z_rooms, z_rooms],
                color="black",
                linewidth=1.2,
                linestyle="-" if edge.status == "observed" else "--",
            )
    ax.scatter([bx], [by], [z_building], color="black", s=90, marker="s", depthshade=False)
    ax.text(bx, by, z_building * 1.05, scene.building.name or scene.building.id, fontsize=8)
    if scene.rooms:
        pts = np.concatenate([np.asarray(r.polygon) for r in scene.rooms])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(0, z_building * 1.1)
    ax.set_box_aspect((1, 1, 0.7))
    ax.view_init(elev=22, azim=-60)
    ax.set_axis_off()
    ax.set_title("building / rooms / objects")
    object_handles = _object_legend(scene)
    if object_handles:
        object_handles[-1] = Line2D(
            [], [], color="black", marker="x", linestyle="--", label="predicted object"
        )
        ax.legend(handles=object_handles, loc="upper left", fontsize=6, title="objects")
    return _finish(fig)
