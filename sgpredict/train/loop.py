"""A generic, resumable training loop shared by every sgpredict model.

What it does: Adam with a step-decay learning rate, gradient clipping, periodic validation
loss, a rich progress bar, a JSON-lines log, resumable state (model, optimizer, step, RNG), a
wall-time budget, an optional exponential moving average of the weights (``ema_decay``; then
validation uses the average and the model holds it when the loop returns), and data-parallel
training when launched by ``torchrun``.

What the caller provides (the model-specific part)::

    def collate(items: list, rng: np.random.Generator) -> batch      # augment + stack tensors
    def loss_fn(model, batch, generator: torch.Generator) -> Tensor   # scalar mean loss

Randomness: the data order and the augmentations of step ``s`` are drawn from generators
seeded by ``(seed, rank, s)``, so a resumed run sees exactly the batches an uninterrupted one
would; dropout uses torch's global RNG, whose state is saved with the checkpoint.

Data parallel: under ``torchrun --nproc_per_node P`` (environment WORLD_SIZE > 1) each process
takes a disjoint 1/P share of every global batch (``batch_size`` stays the *global* batch),
gradients are averaged by DistributedDataParallel (gloo on CPU, nccl on CUDA), and only rank 0
validates and writes files. Nothing else in the calling code changes.
"""

from __future__ import annotations

import io
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from torch import Tensor, nn

from ..errors import InputError
from ..io.files import atomic_write_bytes
from .config import LoopConfig
from .ema import ShadowWeights

STATE_FILE = "train_state.pt"
LOG_FILE = "log.jsonl"

Collate = Callable[[list[Any], np.random.Generator], Any]
LossFn = Callable[[nn.Module, Any, torch.Generator], Tensor]


@dataclass
class DistInfo:
    """Where this process sits in a (possibly single-process) run."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))
    initialized_here: bool = False

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1


def resolve_device(option: str, local_rank: int = 0) -> torch.device:
    """``auto`` -> CUDA (this process's local GPU) when available, else CPU."""
    if option == "auto":
        option = "cuda" if torch.cuda.is_available() else "cpu"
    if option.startswith("cuda"):
        if not torch.cuda.is_available():
            raise InputError("--device cuda: no CUDA device is available")
        if option == "cuda":
            return torch.device("cuda", local_rank % max(1, torch.cuda.device_count()))
    return torch.device(option)


def setup_distributed(device_option: str = "auto") -> DistInfo:
    """Initialise the process group when launched by torchrun (WORLD_SIZE > 1)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local = int(os.environ.get("LOCAL_RANK", str(rank)))
    device = resolve_device(device_option, local)
    info = DistInfo(rank=rank, world_size=world, local_rank=local, device=device)
    if world > 1 and not dist.is_initialized():
        backend = "nccl" if device.type == "cuda" else "gloo"
        if device.type == "cuda":
            torch.cuda.set_device(device)
        dist.init_process_group(backend=backend, rank=rank, world_size=world)
        info.initialized_here = True
    return info


def seed_everything(seed: int) -> None:
    """Seed torch's global RNGs (call before building a model so all ranks start equal)."""
    torch.manual_seed(seed)
    np.random.seed(seed % (2**32))


def move_to(batch: Any, device: torch.device) -> Any:
    """``batch`` with every tensor inside (dicts, lists, tuples) moved to ``device``."""
    if isinstance(batch, Tensor):
        return batch.to(device, non_blocking=True)
    if isinstance(batch, dict):
        return {k: move_to(v, device) for k, v in batch.items()}
    if isinstance(batch, (list, tuple)):
        return type(batch)(move_to(v, device) for v in batch)
    return batch


def step_generators(seed: int, rank: int, step: int) -> tuple[np.random.Generator, torch.Generator]:
    """The numpy (augmentation) and torch (noise, timesteps) generators of one step."""
    rng = np.random.default_rng([seed, rank, step, 17])
    g = torch.Generator()
    g.manual_seed(int(np.random.default_rng([seed, rank, step, 29]).integers(0, 2**62)))
    return rng, g


def batch_indices(n_items: int, global_batch: int, step: int, seed: int) -> np.ndarray:
    """Item indices of the global batch of ``step``: epochs of seeded permutations.

    When the data set is smaller than a batch, several permutations are concatenated.
    """
    per_epoch = max(1, n_items // global_batch)
    epoch, pos = divmod(step, per_epoch)
    reps = max(1, math.ceil(global_batch / n_items))
    rng = np.random.default_rng([seed, epoch, 5])
    order = np.concatenate([rng.permutation(n_items) for _ in range(reps)])
    return order[pos * global_batch : (pos + 1) * global_batch]


def lr_at(cfg: LoopConfig, step: int) -> float:
    """Step-decay learning rate: lr * lr_decay ** (step // lr_decay_every)."""
    if cfg.lr_decay_every <= 0:
        return cfg.lr
    return cfg.lr * cfg.lr_decay ** (step // cfg.lr_decay_every)


@dataclass
class TrainResult:
    """What a finished (or budget-stopped) run reports."""

    steps: int
    train_loss: float
    val_loss: float | None
    wall_seconds: float
    stopped_by_budget: bool
    history: list[dict[str, Any]]
    out_dir: Path
    world_size: int = 1
    ema: bool = False  # the model holds the EMA of its weights (the last iterate is in the state)


def _unwrap(model: nn.Module) -> nn.Module:
    return model.module if hasattr(model, "module") else model


@torch.no_grad()
def evaluate_loss(
    model: nn.Module,
    loss_fn: LossFn,
    items: Sequence[Any],
    collate: Collate,
    batch_size: int,
    n_batches: int,
    seed: int,
    device: torch.device,
) -> float:
    """Mean loss over ``n_batches`` fixed batches of ``items`` (same batches every call)."""
    was_training = model.training
    model.eval()
    losses = []
    n = len(items)
    for b in range(n_batches):
        idx = batch_indices(n, batch_size, b, seed + 1_000_003)
        rng, g = step_generators(seed + 7, 0, b)
        batch = move_to(collate([items[i] for i in idx], rng), device)
        losses.append(float(loss_fn(model, batch, g)))
    model.train(was_training)
    return float(np.mean(losses))


def _save_state(
    path: Path,
    model: nn.Module,
    opt: torch.optim.Optimizer,
    extra: dict,
    ema: ShadowWeights | None = None,
) -> None:
    payload = {
        "model": {k: v.detach().cpu() for k, v in _unwrap(model).state_dict().items()},
        "optimizer": opt.state_dict(),
        "torch_rng": torch.get_rng_state(),
        **extra,
    }
    if ema is not None:
        payload["ema"] = ema.state_dict()
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def train_loop(
    model: nn.Module,
    loss_fn: LossFn,
    train_items: Sequence[Any],
    collate: Collate,
    cfg: LoopConfig,
    out_dir: str | Path,
    val_items: Sequence[Any] | None = None,
    resume: bool = False,
    description: str = "training",
    show_progress: bool = True,
    dist_info: DistInfo | None = None,
) -> TrainResult:
    """Train ``model`` for ``cfg.steps`` optimizer steps (or until ``cfg.max_minutes``).

    Writes (rank 0 only) ``out_dir/train_state.pt`` (resumable: pass ``resume=True``) every
    ``cfg.checkpoint_every`` steps and at the end, and ``out_dir/log.jsonl`` (one JSON row per
    log/validation event). The caller exports the final network (e.g. with
    :func:`sgpredict.checkpoints.save_checkpoint`) from ``model`` afterwards. With
    ``cfg.ema_decay > 0`` the validation loss is that of the averaged weights, ``model`` holds
    them on return, and the last iterate stays in ``train_state.pt`` (key ``model``; the
    average under ``ema``).
    """
    if len(train_items) == 0:
        raise InputError("no training items")
    if cfg.num_threads is not None:
        torch.set_num_threads(cfg.num_threads)
    info = dist_info or setup_distributed(cfg.device)
    out = Path(out_dir)
    if info.is_main:
        out.mkdir(parents=True, exist_ok=True)
    model.to(info.device)
    model.train()
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    ema = ShadowWeights(model, cfg.ema_decay) if cfg.ema_decay > 0 else None

    start_step, elapsed_before, history = 0, 0.0, []
    state_path = out / STATE_FILE
    if resume:
        if not state_path.is_file():
            raise InputError(f"{state_path}: nothing to resume (no training state)")
        try:
            state = torch.load(state_path, map_location="cpu", weights_only=True)
            model.load_state_dict(state["model"])
            opt.load_state_dict(state["optimizer"])
            if ema is not None:
                if "ema" not in state:
                    raise KeyError("the saved run kept no EMA of its weights (ema_decay was 0)")
                ema.load_state_dict(state["ema"])
        except Exception as exc:
            raise InputError(f"{state_path}: cannot resume ({type(exc).__name__}: {exc})") from exc
        torch.set_rng_state(state["torch_rng"])
        start_step = int(state["step"])
        elapsed_before = float(state.get("elapsed", 0.0))
        history = list(state.get("history", []))

    net: nn.Module = model
    if info.distributed:
        ids = [info.device.index] if info.device.type == "cuda" else None
        net = nn.parallel.DistributedDataParallel(model, device_ids=ids)

    world, rank = info.world_size, info.rank
    if cfg.batch_size % world != 0:
        raise InputError(f"batch_size {cfg.batch_size} is not divisible by {world} processes")
    t0 = time.monotonic()
    budget = None if cfg.max_minutes is None else cfg.max_minutes * 60.0
    window: list[float] = []
    last_train, last_val = float("nan"), None
    stopped = False
    step = start_step

    def log(row: dict[str, Any]) -> None:
        history.append(row)
        if info.is_main:
            with open(out / LOG_FILE, "a", encoding="utf-8") as handle:
                handle.write(json.dumps(row) + "\n")

    def save(step_now: int) -> None:
        if info.is_main:
            extra = {
                "step": step_now,
                "elapsed": elapsed_before + time.monotonic() - t0,
                "history": history,
                "config": cfg.model_dump(mode="json"),
            }
            _save_state(state_path, net, opt, extra, ema)

    def validate() -> float:
        """Validation loss of the weights that will be exported (the EMA when kept)."""
        assert val_items is not None
        target = _unwrap(net)
        args = (loss_fn, val_items, collate, max(1, cfg.batch_size // world), cfg.val_batches,
                cfg.seed, info.device)  # fmt: skip
        if ema is None:
            return evaluate_loss(target, *args)
        with ema.applied(target):
            return evaluate_loss(target, *args)

    console = Console(stderr=True)
    enabled = show_progress and info.is_main and console.is_terminal
    bar = Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("loss {task.fields[loss]}  val {task.fields[val]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        disable=not enabled,
    )
    with bar:
        task = bar.add_task(description, total=cfg.steps, completed=start_step, loss="-", val="-")
        while step < cfg.steps:
            # ---- stop on the wall-time budget (rank 0 decides for everyone)
            over = budget is not None and elapsed_before + time.monotonic() - t0 > budget
            if info.distributed:
                flag = torch.tensor([1.0 if over else 0.0], device=info.device)
                dist.broadcast(flag, src=0)
                over = bool(flag.item() > 0)
            if over:
                stopped = True
                break
            lr = lr_at(cfg, step)
            for group in opt.param_groups:
                group["lr"] = lr
            idx = batch_indices(len(train_items), cfg.batch_size, step, cfg.seed)
            idx = idx[rank::world]  # (batch_size / world,) this process's share
            rng, g = step_generators(cfg.seed, rank, step)
            batch = move_to(collate([train_items[i] for i in idx], rng), info.device)
            loss = loss_fn(net, batch, g)
            if not torch.isfinite(loss):
                raise RuntimeError(f"non-finite loss at step {step}")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip is not None:
                nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip)
            opt.step()
            step += 1
            if ema is not None:
                ema.update(_unwrap(net), step)
            window.append(float(loss.detach()))
            if step % cfg.log_every == 0 or step == cfg.steps:
                last_train = float(np.mean(window))
                window = []
                log({"step": step, "loss": last_train, "lr": lr,
                     "time": round(elapsed_before + time.monotonic() - t0, 2)})  # fmt: skip
            do_val = val_items is not None and (
                (cfg.val_every > 0 and step % cfg.val_every == 0) or step == cfg.steps
            )
            if do_val and info.is_main:
                last_val = validate()
                log({"step": step, "val_loss": last_val})
                if not enabled:
                    console.print(
                        f"{description}: step {step}/{cfg.steps} loss {last_train:.4f} "
                        f"val {last_val:.4f}", highlight=False,
                    )  # fmt: skip
            if cfg.checkpoint_every > 0 and step % cfg.checkpoint_every == 0:
                save(step)
            bar.update(
                task, completed=step, loss=f"{window[-1] if window else last_train:.4f}",
                val="-" if last_val is None else f"{last_val:.4f}",
            )  # fmt: skip
    if window:
        last_train = float(np.mean(window))
    if val_items is not None and info.is_main and (last_val is None or stopped):
        last_val = validate()
        log({"step": step, "val_loss": last_val})
    save(step)
    if ema is not None:
        ema.copy_to(_unwrap(net))
    wall = elapsed_before + time.monotonic() - t0
    if info.distributed:
        dist.barrier()
    if info.initialized_here:
        dist.destroy_process_group()
    return TrainResult(
        steps=step,
        train_loss=last_train,
        val_loss=last_val,
        wall_seconds=wall,
        stopped_by_budget=stopped,
        history=history,
        out_dir=out,
        world_size=world,
        ema=ema is not None,
    )
