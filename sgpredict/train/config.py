"""Training configuration: TOML files read into pydantic models, with command-line overrides.

A config file is TOML whose tables match a pydantic model (unknown keys are errors, so a typo
is never silently ignored). Overrides are ``dotted.key=value`` strings whose value is parsed as
a TOML value (``train.steps=500``, ``model.widths=[64,128]``, ``device="cpu"``; a bare word that
is not valid TOML is taken as a string)::

    cfg = load_config("configs/shape_ae.toml", ShapeAEConfig, ["train.steps=200"])
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..errors import InputError

M = TypeVar("M", bound=BaseModel)


class StrictModel(BaseModel):
    """Base for config sections: unknown keys are rejected."""

    model_config = ConfigDict(extra="forbid")


class LoopConfig(StrictModel):
    """Options of the generic training loop (:func:`sgpredict.train.loop.train_loop`)."""

    steps: int = Field(1000, ge=1, description="optimizer steps in total")
    batch_size: int = Field(64, ge=1, description="global batch size (split across processes)")
    lr: float = Field(2e-4, gt=0, description="Adam learning rate")
    lr_decay_every: int = Field(
        0, ge=0, description="multiply lr by lr_decay every N steps (0: off)"
    )
    lr_decay: float = Field(0.5, gt=0, le=1)
    weight_decay: float = Field(0.0, ge=0)
    grad_clip: float | None = Field(1.0, description="max gradient norm (None: off)")
    val_every: int = Field(250, ge=0, description="validation every N steps (0: only at the end)")
    val_batches: int = Field(4, ge=1, description="batches per validation")
    checkpoint_every: int = Field(500, ge=0, description="resumable state every N steps (0: end)")
    log_every: int = Field(25, ge=1)
    ema_decay: float = Field(
        0.0, ge=0, lt=1, description="EMA of the weights, validated and exported (0: off)"
    )
    seed: int = 0
    max_minutes: float | None = Field(None, gt=0, description="stop after this wall time")
    num_threads: int | None = Field(1, ge=1, description="torch.set_num_threads (None: leave)")
    device: str = Field("auto", pattern="^(auto|cpu|cuda(:[0-9]+)?)$")


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        elif not isinstance(child, dict):
            raise InputError(f"override {key}: {part} is not a table")
        node = child
    node[parts[-1]] = value


def parse_override(text: str) -> tuple[str, Any]:
    """``"a.b=3"`` -> ``("a.b", 3)``; the value is read as TOML, else kept as a string."""
    if "=" not in text:
        raise InputError(f"override {text!r}: expected key=value")
    key, raw = text.split("=", 1)
    key, raw = key.strip(), raw.strip()
    if not key or any(not p for p in key.split(".")):
        raise InputError(f"override {text!r}: empty key")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def _format_errors(source: str, exc: ValidationError) -> list[str]:
    lines = []
    for err in exc.errors():
        loc = ".".join(str(x) for x in err["loc"]) or "(root)"
        lines.append(f"{source}: {loc}: {err['msg']}")
    return lines


def load_config(
    path: str | Path | None,
    model: type[M],
    overrides: list[str] | None = None,
) -> M:
    """Read a TOML file (or nothing: defaults) into ``model``, applying ``overrides`` on top.

    Errors (missing file, bad TOML, unknown or invalid keys) raise :class:`InputError` with one
    line per problem, each naming the file and the key.
    """
    data: dict[str, Any] = {}
    source = "defaults"
    if path is not None:
        p = Path(path)
        source = str(p)
        if not p.is_file():
            raise InputError(f"{p}: config file not found")
        try:
            data = tomllib.loads(p.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"{p}: invalid TOML ({exc})") from exc
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"{p}: cannot read ({exc})") from exc
    for text in overrides or []:
        key, value = parse_override(text)
        _set_dotted(data, key, value)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        lines = _format_errors(source, exc)
        raise InputError(lines[0], lines) from exc


def config_to_dict(cfg: BaseModel) -> dict[str, Any]:
    """A JSON-like dict of a config (for checkpoints and logs)."""
    return cfg.model_dump(mode="json")
