"""Human-readable rendering of an evaluation report (rich tables, protocol header)."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.table import Table


def _fmt(v: float | None, digits: int = 4) -> str:
    if v is None:
        return "n/a"
    if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
        return f"{v:.3e}"
    return f"{v:.{digits}f}"


def _fmt_table(v: float | None) -> str:
    """Table units: 3 decimals, or 3 significant digits for small non-zero values."""
    if v is None:
        return "n/a"
    if v == 0 or abs(v) >= 0.01:
        return f"{v:.3f}"
    return f"{v:.3g}"


def protocol_lines(report: dict[str, Any]) -> list[str]:
    """The protocol header as lines of text."""
    p = report["protocol"]
    r, g = p["reference"], p["generated"]
    lines = [
        f"sgpredict {report['sgpredict_version']} evaluate, layer {report['layer']}, "
        f"seed {p['seed']}",
        f"reference: {r['path']}: {r['scenes']} scenes, {r['rooms']} rooms, "
        f"{r['connections']} connections, {r['objects']} objects",
        f"generated: {g['path']}: {g['scenes']} scenes, {g['rooms']} rooms, "
        f"{g['connections']} connections, {g['objects']} objects",
    ]
    render = p.get("render")
    if render:
        lines.append(
            f"render: {render['style']} {render['size_px']}x{render['size_px']} px over "
            f"{render['extent_m']} x {render['extent_m']} m, {render.get('centre', '')}"
        )
    f = p.get("features", {})
    if f.get("available"):
        lines.append(
            f"features: {f['extractor']}; weights {f['weights_path']} sha256 "
            f"{f['weights_sha256']}" + ("" if f["weights_are_standard"] else " (NOT standard)")
        )
        lines.append(f"preprocessing: {f['preprocessing']}")
        lines.append(f"KID: {f['kid_kernel']}, {f['kid_subsets']} subsets")
    else:
        lines.append(f"features: unavailable ({f.get('reason')})")
    gk = p.get("graph")
    if gk:
        lines.append(
            f"graph MMD: {gk['kernel_text']}; {gk['estimator']}; sigma degree "
            f"{gk['degree_sigma']}, clustering {gk['clustering_sigma']} "
            f"({gk['clustering_bins']} bins)"
        )
    lab = p.get("labels")
    if lab:
        lines.append(f"KL: {lab['kl']}, eps {lab['eps']}")
    return lines


def metrics_table(report: dict[str, Any]) -> Table:
    """The metrics as a rich table (table units first, then raw values)."""
    table = Table(title=f"sgpredict evaluate ({report['layer']} layer)")
    table.add_column("metric")
    table.add_column("table value", justify="right")
    table.add_column("unit")
    table.add_column("raw", justify="right")
    table.add_column("reference set", justify="right")
    for entry in report["metrics"].values():
        tv = _fmt_table(entry["table_value"])
        if entry.get("table_std") is not None:
            tv += f" ± {_fmt_table(entry['table_std'])}"
        ref = ""
        if "reference_table_value" in entry:
            ref = _fmt_table(entry["reference_table_value"])
        raw = _fmt(entry["value"], 6)
        table.add_row(entry["name"], tv, entry["table_unit"], raw, ref)
    return table


def objects_per_category_table(entry: dict[str, Any]) -> Table:
    """Objects per room per room category (the ``objects_per_category_error`` entry)."""
    table = Table(title="objects per room by room category")
    for name in ("room category", "rooms (ref / gen)", "reference", "generated", "error"):
        table.add_column(name, justify="left" if name == "room category" else "right")
    for label, row in entry["per_room_category"].items():
        rel = row["relative_error"]
        table.add_row(
            label.replace("_", " "),
            f"{row['reference_rooms']} / {row['generated_rooms']}",
            _fmt(row["reference"], 2),
            _fmt(row["generated"], 2),
            "n/a" if rel is None else f"{100 * rel:+.1f} %",
        )
    return table


def partial_table(block: dict[str, Any]) -> Table:
    table = Table(title="completion consistency (--partial)")
    table.add_column("figure")
    table.add_column("value", justify="right")
    for key, value in block.items():
        table.add_row(key, _fmt(value) if isinstance(value, float) else str(value))
    return table


def accuracy_table(block: dict[str, Any]) -> Table:
    """The ``accuracy`` block (``--partial`` with ``--truth``): one row per figure."""
    table = Table(
        title=f"accuracy against the truth ({block['evaluated_inputs']} inputs, "
        f"{block['samples']} samples)"
    )
    for column in ("figure", "mean over samples", "best of K", "input only", "inputs"):
        table.add_column(column, justify="left" if column == "figure" else "right")
    for key, entry in block["figures"].items():
        table.add_row(
            key,
            _fmt(entry["mean"]),
            _fmt(entry.get("best_of_k")) if "best_of_k" in entry else "",
            _fmt(entry["input_only"]),
            str(entry["inputs"]),
        )
    return table


def print_report(report: dict[str, Any], console: Console | None = None) -> None:
    """Print the protocol header and the tables (stdout by default)."""
    console = console or Console()
    for line in protocol_lines(report):
        console.print(line, markup=False, highlight=False, soft_wrap=True)
    console.print(metrics_table(report))
    per_category = report["metrics"].get("objects_per_category_error")
    if per_category and per_category.get("per_room_category"):
        console.print(objects_per_category_table(per_category))
    for entry in report["metrics"].values():
        if not entry["available"]:
            console.print(
                f"{entry['name']}: n/a: {entry['reason']}",
                markup=False,
                highlight=False,
                soft_wrap=True,
            )
    if "partial" in report:
        console.print(partial_table(report["partial"]))
    if "accuracy" in report:
        console.print(accuracy_table(report["accuracy"]))
    t = report.get("timings_s", {})
    if t:
        console.print(
            "time: " + ", ".join(f"{k} {v:.2f}s" for k, v in t.items()),
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
