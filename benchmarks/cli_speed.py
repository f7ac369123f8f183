"""Start-up and throughput of the `sgpredict complete` command, measured from outside.

1. start-to-exit wall time of a one-scene `sgpredict complete` (the bundled models, default
   settings, objects included), median of --repeat runs, next to `python -c "import torch"`
   on the same machine (goal: at most 2 s, or at most 1.6x the torch import);
2. throughput of N inputs through one `sgpredict complete DIR -o OUT.jsonl` call with objects
   (default: the first 1,024 masked synthetic test inputs, data/synth/test_masked/partial;
   goal: at least 1.5 scenes/s), wall time of the whole command, start-up included, with the
   command's own --json timings (loading, room layer, object layer).

Run: .venv/bin/python benchmarks/cli_speed.py [--n 1024] [--repeat 5] [--skip-throughput]
(needs the bundled checkpoints; part 2 needs data/synth/test_masked from `sgpredict data mask`)
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-c", "from sgpredict.cli import main; main()"]


def wall(cmd: list[str], env: dict) -> float:
    """Seconds from start to exit of ``cmd`` (which must succeed)."""
    t0 = time.perf_counter()
    res = subprocess.run(cmd, env=env, cwd=REPO, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{res.stderr}")
    return seconds


def startup(repeat: int, env: dict, out_dir: Path) -> None:
    torch_cmd = [sys.executable, "-c", "import torch"]
    complete_cmd = [*CLI, "complete", str(REPO / "examples" / "apartment_partial.json"),
                    "-o", str(out_dir / "one.json")]  # fmt: skip
    wall(torch_cmd, env)  # warm the file cache for both
    wall(complete_cmd, env)
    t_torch, t_complete = [], []
    for _ in range(repeat):  # interleaved, so a change in the machine's load hits both
        t_torch.append(wall(torch_cmd, env))
        t_complete.append(wall(complete_cmd, env))
    m_torch, m_complete = statistics.median(t_torch), statistics.median(t_complete)
    print(f"python -c 'import torch'            median of {repeat}: {m_torch:.2f} s "
          f"(min {min(t_torch):.2f}, max {max(t_torch):.2f})")  # fmt: skip
    print(f"sgpredict complete, one scene       median of {repeat}: {m_complete:.2f} s "
          f"(min {min(t_complete):.2f}, max {max(t_complete):.2f})")  # fmt: skip
    ratio = m_complete / m_torch
    ok = m_complete <= 2.0 or ratio <= 1.6
    print(f"  ratio {ratio:.2f}x the torch import; goal <= 2 s or <= 1.6x: "
          f"{'met' if ok else 'NOT met'}")  # fmt: skip


#: One scene in one process, the stages of a `complete` call timed one after the other.
STAGES = """
import json, sys, time
t = [time.perf_counter()]
import sgpredict.cli  # the command line and what it imports at start-up
t.append(time.perf_counter())
import torch
t.append(time.perf_counter())
from sgpredict.io.json import load_scene
from sgpredict.pipeline import Completer
completer = Completer()
completer.rooms  # the room checkpoint, the shape autoencoder, their modules
t.append(time.perf_counter())
completer.objects
t.append(time.perf_counter())
completer.complete(load_scene(sys.argv[1]), samples=1, seed=0)
t.append(time.perf_counter())
names = ["cli_import", "torch_import", "room_model_load", "object_model_load", "complete"]
print(json.dumps({n: b - a for n, a, b in zip(names, t, t[1:])}))
"""


def stages(repeat: int, env: dict) -> None:
    """Median seconds of each start-up stage of a one-scene completion, in one process."""
    runs = []
    for _ in range(repeat):
        res = subprocess.run([sys.executable, "-c", STAGES,
                              str(REPO / "examples" / "apartment_partial.json")],
                             env=env, cwd=REPO, capture_output=True, text=True)  # fmt: skip
        if res.returncode != 0:
            raise SystemExit(res.stderr)
        runs.append(json.loads(res.stdout))
    parts = ", ".join(f"{k} {statistics.median(r[k] for r in runs):.2f} s" for k in runs[0])
    print(f"  one scene in one process, median of {repeat}: {parts}")


def throughput(partial: Path, n: int, env: dict, out_dir: Path, batch_size: int) -> None:
    files = sorted(partial.glob("*.json"))
    if not files:
        raise SystemExit(f"no inputs in {partial}: run `sgpredict data mask` first")
    if len(files) < n:
        print(f"  ({partial} holds {len(files)} inputs; using them all, not {n})")
        n = len(files)
    inputs = out_dir / "inputs"
    inputs.mkdir()
    for f in files[:n]:
        os.symlink(f, inputs / f.name)
    out = out_dir / "completed.jsonl"
    cmd = [*CLI, "complete", str(inputs), "-o", str(out), "--json",
           "--batch-size", str(batch_size)]  # fmt: skip
    t0 = time.perf_counter()
    res = subprocess.run(cmd, env=env, cwd=REPO, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{res.stderr}")
    report = json.loads(res.stdout)
    rate = report["completed"] / seconds
    t = report["timings_s"]
    print(f"sgpredict complete DIR -o OUT.jsonl, N = {n} inputs with objects, batch {batch_size}:"
          f" {seconds:.1f} s wall, {rate:.2f} scenes/s; goal >= 1.5: "
          f"{'met' if rate >= 1.5 else 'NOT met'}")  # fmt: skip
    stages = ", ".join(f"{k} {v:.1f} s" for k, v in t.items() if k != "total")
    print(f"  the command's own timings: {stages}")
    print(f"  per scene: room layer {t.get('rooms_s', 0) / n:.3f} s (its network "
          f"{t.get('room_network_s', 0) / n:.3f} s, the rest decoding and clean-up), "
          f"object layer {t.get('objects_s', 0) / n:.3f} s")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1024, help="inputs of the throughput run")
    parser.add_argument("--repeat", type=int, default=5, help="runs of the start-up timing")
    parser.add_argument("--partial", type=Path, default=REPO / "data/synth/test_masked/partial")
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--skip-startup", action="store_true")
    parser.add_argument("--skip-throughput", action="store_true")
    args = parser.parse_args()
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    threads = env.get("OMP_NUM_THREADS", "default")
    print(f"{os.cpu_count()} CPU cores, OMP_NUM_THREADS={threads}, python {sys.version.split()[0]}")
    out_dir = Path(tempfile.mkdtemp(prefix="sgpredict-cli-speed-"))
    try:
        if not args.skip_startup:
            startup(args.repeat, env, out_dir)
            stages(args.repeat, env)
        if not args.skip_throughput:
            throughput(args.partial, args.n, env, out_dir, args.batch_size)
    finally:
        shutil.rmtree(out_dir, ignore_errors=True)


if __name__ == "__main__":
    main()
