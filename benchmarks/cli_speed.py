"""Start-up and throughput of the `sgpredict complete` command, measured from outside.

1. start-to-exit wall time of a one-scene `sgpredict complete` (the bundled models, default
   settings, objects included), median of --repeat runs, next to `python -c "import torch"`
   on the same machine (goal: at most 2 s, or at most 1.6x the torch import);
2. throughput of N inputs through one `sgpredict complete DIR -o OUT.jsonl` call with objects
   (default: the first 1,024 masked synthetic test inputs, data/synth/test_masked/partial;
   goal: at least 1.5 scenes/s), wall time of the whole command, start-up included, with the
   command's own --json timings (loading, room layer, object layer).

Before timing, the package's bytecode is compiled (``compileall``, into the gitignored
``__pycache__`` folders), as an installed wheel has it (pip compiles at install) and a checkout
gets on its first run, unless PYTHONDONTWRITEBYTECODE is set; ``--cold-bytecode`` skips that,
removing them instead, so that with PYTHONDONTWRITEBYTECODE every run compiles the package's
sources.

Run: .venv/bin/python benchmarks/cli_speed.py [--n 1024] [--repeat 5] [--skip-throughput]
(needs the bundled checkpoints; part 2 needs data/synth/test_masked from `sgpredict data mask`)
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: what the installed ``sgpredict`` executable runs
CLI = [sys.executable, "-c", "from sgpredict.cli import console; console()"]


def _child_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_timed(cmd: list[str], env: dict) -> tuple[subprocess.CompletedProcess, float, float]:
    """Run ``cmd`` (which must succeed): its result, wall seconds from start to exit, and CPU
    seconds (user + system) of the process and its children."""
    cpu0, t0 = _child_cpu(), time.perf_counter()
    res = subprocess.run(cmd, env=env, cwd=REPO, capture_output=True, text=True)
    seconds, cpu = time.perf_counter() - t0, _child_cpu() - cpu0
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{res.stderr}")
    return res, seconds, cpu


def wall(cmd: list[str], env: dict) -> tuple[float, float]:
    """Wall and CPU seconds from start to exit of ``cmd`` (which must succeed)."""
    _, seconds, cpu = run_timed(cmd, env)
    return seconds, cpu


def startup(repeat: int, env: dict, out_dir: Path) -> None:
    torch_cmd = [sys.executable, "-c", "import torch"]
    complete_cmd = [*CLI, "complete", str(REPO / "examples" / "apartment_partial.json"),
                    "-o", str(out_dir / "one.json")]  # fmt: skip
    wall(torch_cmd, env)  # warm the file cache for both
    wall(complete_cmd, env)
    t_torch, t_complete, c_torch, c_complete = [], [], [], []
    for _ in range(repeat):  # interleaved, so a change in the machine's load hits both
        for walls, cpus, cmd in ((t_torch, c_torch, torch_cmd),
                                 (t_complete, c_complete, complete_cmd)):  # fmt: skip
            seconds, cpu = wall(cmd, env)
            walls.append(seconds)
            cpus.append(cpu)
    m_torch, m_complete = statistics.median(t_torch), statistics.median(t_complete)
    cpu_torch, cpu_complete = statistics.median(c_torch), statistics.median(c_complete)
    print(f"python -c 'import torch'            median of {repeat}: {m_torch:.2f} s wall "
          f"(min {min(t_torch):.2f}, max {max(t_torch):.2f}), {cpu_torch:.2f} s CPU")  # fmt: skip
    print(f"sgpredict complete, one scene       median of {repeat}: {m_complete:.2f} s wall "
          f"(min {min(t_complete):.2f}, max {max(t_complete):.2f}), "
          f"{cpu_complete:.2f} s CPU")  # fmt: skip
    ratio = m_complete / m_torch
    ok = m_complete <= 2.0 or ratio <= 1.6
    print(f"  ratio {ratio:.2f}x the torch import (wall), {cpu_complete / cpu_torch:.2f}x (CPU); "
          f"goal <= 2 s or <= 1.6x: {'met' if ok else 'NOT met'}")  # fmt: skip


#: One scene in one process, the stages of a `complete` call timed one after the other.
STAGES = """
import json, sys, time
t, c = [time.perf_counter()], [time.process_time()]
import sgpredict.cli  # the command line and what it imports at start-up
t.append(time.perf_counter()); c.append(time.process_time())
import torch
t.append(time.perf_counter()); c.append(time.process_time())
from sgpredict.io.json import load_scene
from sgpredict.pipeline import Completer
completer = Completer()
completer.rooms  # the room checkpoint, the shape autoencoder, their modules
t.append(time.perf_counter()); c.append(time.process_time())
completer.objects
t.append(time.perf_counter()); c.append(time.process_time())
completer.complete(load_scene(sys.argv[1]), samples=1, seed=0)
t.append(time.perf_counter()); c.append(time.process_time())
names = ["cli_import", "torch_import", "room_model_load", "object_model_load", "complete"]
print(json.dumps({n: [b - a, d - e] for n, a, b, e, d in zip(names, t, t[1:], c, c[1:])}))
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
    parts = ", ".join(
        f"{k} {statistics.median(r[k][0] for r in runs):.2f} s "
        f"({statistics.median(r[k][1] for r in runs):.2f} s CPU)"
        for k in runs[0]
    )
    print(f"  one scene in one process, median of {repeat} (wall, CPU): {parts}")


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
    res, seconds, cpu = run_timed(cmd, env)
    report = json.loads(res.stdout)
    rate = report["completed"] / seconds
    t = report["timings_s"]
    print(f"sgpredict complete DIR -o OUT.jsonl, N = {n} inputs with objects, batch {batch_size}:"
          f" {seconds:.1f} s wall, {cpu:.1f} s CPU, {rate:.2f} scenes/s; goal >= 1.5: "
          f"{'met' if rate >= 1.5 else 'NOT met'}")  # fmt: skip
    print(f"  CPU per scene {cpu / report['completed']:.3f} s "
          f"({report['completed'] / cpu:.2f} scenes per CPU second)")  # fmt: skip
    stages = ", ".join(f"{k} {v:.1f} s" for k, v in t.items() if k != "total")
    print(f"  the command's own timings: {stages}")
    print(f"  per scene: room layer {t.get('rooms_s', 0) / n:.3f} s (its network "
          f"{t.get('room_network_s', 0) / n:.3f} s, the rest decoding and clean-up), "
          f"object layer {t.get('objects_s', 0) / n:.3f} s")  # fmt: skip


def bytecode(cold: bool, env: dict) -> str:
    """Compile the package's bytecode (or, ``cold``, remove it); says which was done."""
    if not cold:
        compileall.compile_dir(REPO / "sgpredict", quiet=1)
        return "compiled before timing"
    for cache in (REPO / "sgpredict").rglob("__pycache__"):
        shutil.rmtree(cache)
    if env.get("PYTHONDONTWRITEBYTECODE"):
        return "cold: caches removed, PYTHONDONTWRITEBYTECODE set (sources compiled every run)"
    return "cold: caches removed (the warm-up run writes them again)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1024, help="inputs of the throughput run")
    parser.add_argument("--repeat", type=int, default=5, help="runs of the start-up timing")
    parser.add_argument("--partial", type=Path, default=REPO / "data/synth/test_masked/partial")
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--skip-startup", action="store_true")
    parser.add_argument("--skip-throughput", action="store_true")
    parser.add_argument("--cold-bytecode", action="store_true",
                        help="do not compile the package's bytecode first")  # fmt: skip
    args = parser.parse_args()
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    threads = env.get("OMP_NUM_THREADS", "default")
    print(f"{os.cpu_count()} CPU cores, OMP_NUM_THREADS={threads}, python {sys.version.split()[0]}")
    print(f"bytecode: {bytecode(args.cold_bytecode, env)}")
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
