"""The e2e benchmark: a whole run of a preset by the train command, against the paper's loop.

    python benchmarks/end_to_end.py --preset smoke --generations 1 --reference-steps 0     # CPU, minutes
    python3 benchmarks/end_to_end.py --preset paper --reference-steps 1000 --max-wall 480   # one GPU call

``python -m evojax_morph.train --preset NAME`` runs in a process of its own, with ``--generations N`` and
every option this script does not know (``--max-wall S``: it stops between chunks). Its metrics.csv gives
each completed generation's wall and steps, its line after each chunk (stamped here) the chunks' times.
Compile s (an estimate) = generation 0's first chunk less generation 1's (or its own second). The
reference = env steps of all bodies trained / the paper's loop's steps/s (peers.py), against our wall,
which counts everything. A run stopped or shorter than its preset is PARTIAL; its full schedule is
extrapolated: the compile, every chunk at the median learning chunk (past the warm-up), and the mean
overhead a completed generation had beyond its chunks.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

import jax

import evojax_morph as em

import peers  # the paper's loop, measured in this process
from common import device_line, rounded, write_json

# the train command's line after each evaluation chunk when it has no terminal (loop/progress.py)
CHUNK = re.compile(r"^gen (\d+) \(\d+ of \d+\): evaluation \d+/(\d+), .* best [^,]*, (\d+) s\b")
BUDGET = 3  # the train command's exit code at its --max-wall (errors.EXIT_BUDGET)


def run_preset(name: str, options: list[str], run_dir: str) -> tuple[int, list]:
    """The train command on ``name`` into ``run_dir``, its log echoed -> (exit code, per generation
    {"gen", "n_evals", "t": [start (to the second its lines give), end of chunk 1, ...]}: perf_counter s)."""
    cmd = [sys.executable, "-m", "evojax_morph.train", "--preset", name, "--run-dir", run_dir,
           "--run.pause_state", "false", *options]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    # the compile is part of the wall: XLA's persistent cache only where one is named
    env.setdefault("JAX_ENABLE_COMPILATION_CACHE", str("JAX_COMPILATION_CACHE_DIR" in env).lower())
    log = []
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env) as p:
        for line in p.stdout:
            now, m = time.perf_counter(), CHUNK.match(line)
            print(line, end="", flush=True)
            if m and (not log or log[-1]["gen"] != int(m[1])):
                log.append({"gen": int(m[1]), "n_evals": int(m[2]), "t": [now - int(m[3])]})
            if m:
                log[-1]["t"].append(now)
    return p.returncode, log


def n_bodies(cfg: em.RunConfig, generation: int) -> int:
    """Bodies trained in ``generation``: everyone in generation 0; afterwards, in keep mode, only the
    children and the Ant (kept survivors are not trained again, as in the published code)."""
    kept = generation > 0 and cfg.run.survivors == "keep"
    return (2 * cfg.evolve.breeds if kept else cfg.evolve.population) + (cfg.run.baseline == "ant")


def summarize(name: str, run_dir: str, log: list, ref: float | None, stopped: bool) -> dict:
    """Everything the report and the JSON give of one run (the module docstring)."""
    with open(os.path.join(run_dir, "config.json"), encoding="utf-8") as f:
        cfg = em.resolve(name, json.load(f), {})  # what ran, as the command resolved it
    path = os.path.join(run_dir, "metrics.csv")
    with open(path if os.path.exists(path) else os.devnull, newline="") as f:  # none: no generation ended
        done = {int(r["generation"]): (int(r["env_steps"]), float(r["wall_s"])) for r in csv.DictReader(f)}
    chunk, gens = cfg.td3.vector_steps_per_eval * cfg.td3.num_envs, []  # env steps a body a chunk
    for g, t in ((g, g["t"]) for g in log):  # a stopped generation: its steps and wall to its last chunk
        steps, wall = done.get(g["gen"]) or (min((len(t) - 1) * chunk, cfg.run.steps(g["gen"])), t[-1] - t[0])
        gens.append({"gen": g["gen"], "bodies": n_bodies(cfg, g["gen"]), "chunks": len(t) - 1,
                     "n_evals": g["n_evals"], "complete": g["gen"] in done, "steps": steps, "wall_s": wall,
                     "first_chunk_s": t[1] - t[0], "chunk_s": [b - a for a, b in zip(t[1:], t[2:])]})
    firsts = [g["first_chunk_s"] for g in gens[:2]] + (gens[0]["chunk_s"][:1] if gens else [])
    compile_s = firsts[0] - firsts[1] if len(firsts) > 1 else None  # gen 1's first chunk, else gen 0's 2nd
    learn = [d for g in gens for i, d in enumerate(g["chunk_s"], 2) if i * chunk > cfg.td3.warmup_steps]
    t_chunk = statistics.median(learn) if learn else None
    full, per, c = em.preset(name).run.generations, cfg.td3.eval_every, compile_s or 0.0
    over = [g["wall_s"] - -(-g["steps"] // per) * t_chunk - c * (g["gen"] == 0)
            for g in gens if g["complete"] and t_chunk]  # each generation's time beyond its chunks
    overhead = statistics.mean(over) if over else 0.0
    ours = t_chunk and c + sum(-(-cfg.run.steps(g) // per) * t_chunk + overhead for g in range(full))
    steps_all, total = sum(g["steps"] * g["bodies"] for g in gens), sum(g["wall_s"] for g in gens)
    full_all = sum(cfg.run.steps(g) * n_bodies(cfg, g) for g in range(full))
    return {"preset": name, "generations": gens, "stopped": stopped,
            "partial": stopped or sum(g["complete"] for g in gens) < full, "preset_generations": full,
            "compile_s_est": compile_s, "gen0_s": gens[0]["wall_s"] if gens else None, "total_s": total,
            "env_steps_all": steps_all, "reference_s": ref and steps_all / ref,
            "full_env_steps_all": full_all, "full_reference_s": ref and full_all / ref,
            "full_ours_s_extrapolated": ours}


def e2e_figures(d: dict) -> dict:
    """The first preset: what ran, its wall and throughput, and its full schedule extrapolated."""
    if not (rows := d["rows"]):
        return {}
    x = rows[0]
    total, ref, done = x["total_s"], x["reference_s"], sum(g["complete"] for g in x["generations"])
    full = x["full_ours_s_extrapolated"] if x["partial"] else total
    steps, ref_full = x["env_steps_all"], x["full_reference_s"]
    return {"preset": x["preset"], "generations": f"{done}/{x['preset_generations']}",
            "stopped": x["stopped"], "gen0_s": rounded(x["gen0_s"]),
            "compile_s_est": rounded(x["compile_s_est"]), "total_s": rounded(total),
            "env_steps_all": steps, "agent_steps_s": rounded(total and steps / total),
            "full_h_extrapolated": rounded(full and full / 3600, 3),
            "x_reference": rounded(ref and ref / total, 2),
            "x_reference_full": rounded(ref_full and full and ref_full / full, 2)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                                allow_abbrev=False)  # what it does not know goes to the train command
    p.add_argument("--preset", default="smoke", help="the preset to run (smoke, paper, paper-fast, ...)")
    p.add_argument("--generations", type=int, help="= --run.generations (cut the run short)")
    p.add_argument("--reference-steps", type=int, default=500, help="0 skips the reference loop")
    p.add_argument("--reference-device", default="cuda" if jax.default_backend() == "gpu" else "cpu")
    p.add_argument("--json", metavar="OUT", help="write the row (and the call's metadata) as JSON")
    a, options = p.parse_known_args(argv)  # --max-wall S: the train command's own
    options += ["--run.generations", str(a.generations)] if a.generations else []
    if a.reference_steps and importlib.util.find_spec("torch") is None:
        print("skipped: --reference-steps needs torch (pip install -e .[bench])")
        a.reference_steps = 0
    print(device_line(), flush=True)
    ref = peers.reference_steps_per_s(a.reference_steps, a.reference_device) if a.reference_steps else None
    with tempfile.TemporaryDirectory(prefix="end_to_end-") as tmp:
        rc, log = run_preset(a.preset, options, os.path.join(tmp, a.preset))
        if rc not in (0, BUDGET):
            return rc  # bad input (2: the command's line says why) or a failed run
        row = summarize(a.preset, os.path.join(tmp, a.preset), log, ref, rc == BUDGET)
    shown = {k: v for k, v in row.items() if k != "generations"}  # each generation: the command's log above
    print("\n" + ", ".join(f"{k} {v:,.1f}" if isinstance(v, float) else f"{k} {v}" for k, v in shown.items()))
    if a.json:
        out = {"rows": [row], "figures": e2e_figures({"rows": [row]})}
        write_json(a.json, argv, out, options=options, reference_steps_per_s=ref,
                   reference_device=a.reference_device)
    return 0


if __name__ == "__main__":
    sys.exit(main())
