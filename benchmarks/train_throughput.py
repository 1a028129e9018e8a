"""The train benchmark: agent-steps/s of population TD3 on the MJX walking env, against the peers.

    python benchmarks/train_throughput.py --pop 1 2 --steps 5 --reference-steps 0 --flops   # CPU, tiny
    python benchmarks/train_throughput.py --pop 1 10 64 256 --steps 200 --rejax --json train.json
    python benchmarks/train_throughput.py --cohort paper --envs 256 --steps 100 --max-wall 500  # issue 41

For every P bodies x E envs (the faithful recipe; ``--fast`` adds the fast one's rows) it times the
trainer's chunk of ``--steps`` vector steps (``make_population_train``, as the train command runs
it) after a compile call: agent-steps/s, one sequential step's ms, compile s, device memory per body
(:func:`memory_per_body`). The peers are rows of the same ``--json`` at the same P and E
(``--reference-steps N``, ``--rejax``: peers.py; "x reference", "x rejax": ours over them). A
configuration that fails (out of memory at the largest P) keeps the rows before it, then raises.
``--cohort PRESET`` times instead a preset's generation 0 against as many Ants (:func:`cohort`; of the
other options it reads ``--envs``, ``--steps``, ``--set``, ``--max-wall`` and ``--json``).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import sys
import time

import jax
import jax.numpy as jnp

import evojax_morph as em
from evojax_morph.td3 import replay
from evojax_morph.td3.learner import Updates
from evojax_morph.td3.networks import init_agent, make_networks

from common import (ant_template, build_cohort, compiled_cost, device_line, parse_sets, rounded, seeded_genomes,
                    write_json)


def update_cost(cfg: em.TD3Config, obs_size: int, action_size: int) -> dict:
    """XLA's cost of one TD3 update of one agent, averaged over a policy_delay cycle: FLOPs, bytes, and
    the HLO instructions of the update with the delayed actor step. Any backend: no GPU needed."""
    nets = make_networks(cfg, action_size)
    agent, updates = init_agent(jax.random.PRNGKey(0), nets, obs_size), Updates(nets, cfg)
    buf = replay.init_buffer(cfg.buffer_size, obs_size, action_size, cfg.storage_dtype)
    buf = buf.replace(count=jnp.asarray(cfg.buffer_size, jnp.int32))
    mask, key = jnp.ones((action_size,)), jax.random.PRNGKey(1)

    def cost(actor_due: bool) -> dict:
        fn = jax.jit(lambda a, b, k: updates.update(a, b, k, mask, None, actor_due=actor_due))
        return compiled_cost(fn.lower(agent, buf, key).compile())

    d, plain, delayed = cfg.policy_delay, cost(False), cost(True)
    mean = {k: ((d - 1) * plain[k] + delayed[k]) / d for k in ("flops", "bytes")}
    return {**mean, "hlo_instructions": delayed["hlo_instructions"]}


def memory_per_body(compiled, pop: int, before: dict | None) -> dict:
    """MiB of device memory per body: on a GPU the peak over the configuration less what was in use
    before it (``mem_source`` "peak"), else the compiled chunk's ``memory_analysis()`` ("compiled")."""
    m, after = compiled.memory_analysis(), jax.devices()[0].memory_stats()  # memory_stats: None on CPU
    size = m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes - m.alias_size_in_bytes
    peak = bool(before and after and after["peak_bytes_in_use"] > before["peak_bytes_in_use"])
    used = after["peak_bytes_in_use"] - before["bytes_in_use"] if peak else size
    return {"mib_body": used / pop / 2**20, "mem_source": "peak" if peak else "compiled"}


def measure_train(env, cfg: em.TD3Config, bodies, steps: int, deadline: float | None = None) -> dict:
    """One row of ours: the trainer's chunk of ``steps`` vector steps over ``bodies`` (``env.bodies``'s,
    one key each, seeds 0, 1, ...), timed after a compile call: the faster of two, the second only
    where it would end by ``deadline`` (time.time()); the state donated off CPU, each call taking the
    last one's. Compile s: init, first call."""
    before, pop = jax.devices()[0].memory_stats(), int(bodies.action_mask.shape[0])
    cfg = dataclasses.replace(cfg, eval_every=steps * cfg.num_envs)  # one chunk: ``steps`` vector steps
    trainer = em.make_population_train(env, cfg, memory_check=False)
    t = time.perf_counter()
    state, walls = trainer.init_fn(jax.random.split(jax.random.key(0), pop), bodies), []
    init_s = time.perf_counter() - t
    for i in range(3):  # a call to compile, then two timed: the second only where it would end in time
        if i == 2 and deadline is not None and time.time() + walls[-1] > deadline:
            break
        t = time.perf_counter()
        state = jax.block_until_ready(trainer.step_fn(state, bodies)[0])
        walls.append(time.perf_counter() - t)
    E, U, wall = cfg.num_envs, cfg.updates_per_vector_step, min(walls[1:])
    compiled = trainer.step_fn.lower(state, bodies).compile()  # cached from the timed calls: no compile
    return {"pop": pop, "envs": E, "batch": cfg.batch_size, "updates/vstep": U,
            "compile_s": init_s + walls[0], "seq_step_ms": 1e3 * wall / steps,
            "agent_steps_s": pop * E * steps / wall, "agent_updates_s": pop * U * steps / wall,
            **memory_per_body(compiled, pop, before)}


COLUMNS = (  # what a row's line shows, where the row has it: label, key, format
    ("P", "pop", "d"), ("E", "envs", "d"), ("batch", "batch", "d"), ("upd/vs", "updates/vstep", "d"),
    ("compile s", "compile_s", ".1f"), ("seq step ms", "seq_step_ms", ".2f"),
    ("agent-steps/s", "agent_steps_s", ".0f"), ("agent-upd/s", "agent_updates_s", ".0f"),
    ("x reference", "x_reference", ".1f"), ("x rejax", "x_rejax", ".2f"), ("MiB/body", "mib_body", ".1f"),
    ("TFLOP/s", "tflops", ".3f"))


def show(row: dict) -> dict:
    print(f"{row['recipe']:9}", ", ".join(f"{h} {row[k]:{f}}" for h, k, f in COLUMNS if k in row), flush=True)
    return row


def measure(a, env, peers, ref: float | None) -> tuple[list[dict], Exception | None, dict]:
    """Every row, side by side as they are measured (a line each, so a run cut short keeps whole
    sets); ``ref``: the paper's loop's steps/s (for "x reference")."""
    rows, costs = [], {}
    add = lambda row: rows.append(show(row))  # noqa: E731
    faithful = (em.TD3Config(warmup_steps=0, num_envs=E, buffer_size=a.buffer) for E in a.envs or [1])
    recipes = [("faithful", cfg) for cfg in faithful]
    recipes += [("fast", em.TD3Config.fast(warmup_steps=0, buffer_size=a.buffer))] if a.fast else []
    try:
        for recipe, cfg in recipes:
            E = cfg.num_envs
            if a.flops:  # per recipe: the cost of an update does not depend on P or E
                c = costs[recipe] = update_cost(cfg, env.observation_size, env.action_size)
                print(f"{recipe}: one update of one agent (XLA's cost analysis): {c['flops'] / 1e6:.1f} "
                      f"MFLOP, {c['bytes'] / 1e6:.1f} MB, {c['hlo_instructions']} HLO instructions")
            for P in a.pop:
                bodies = env.bodies([em.ant()] * P if a.bodies == "ant" else seeded_genomes(P))
                row = {"recipe": recipe, **measure_train(env, cfg, bodies, a.steps)}
                row.update({"x_reference": row["agent_steps_s"] / ref} if ref else {})
                add({**row, "tflops": row["agent_updates_s"] * c["flops"] / 1e12} if a.flops else row)
                if a.rejax and recipe == "faithful" and E == recipes[0][1].num_envs:
                    peer = peers.rejax_measure(P, a.rejax_steps or a.steps * E, E, a.buffer)
                    rows[-1]["x_rejax"] = rows[-1]["agent_steps_s"] / peer["agent_steps_s"]  # ours over rejax
                    add({"recipe": "rejax", **peer, "x_rejax": rows[-1]["x_rejax"]})
        failed = None
    except Exception as e:  # noqa: BLE001 - e.g. out of memory at the largest P: keep the rows measured
        failed = e
        print(f"stopped: {type(e).__name__}: {' '.join(str(e).split())[:400]}", flush=True)
    return rows, failed, costs


def cohort(a, knobs: dict) -> tuple[list[dict], float]:
    """``--cohort PRESET`` (issue 41): generation 0 of ``train --preset PRESET`` (row "mixed": its evolved
    bodies and the Ant in the template fitted to them) and as many Ants in their own template ("ants"),
    both under the preset's env, TD3Config.parallel and the preset's envs a body (common.build_cohort;
    ``knobs`` over both), each chunk with its evaluation in lanes. -> (rows, mixed / Ants agent-steps/s)."""
    deadline, rows = None if a.max_wall is None else time.time() + a.max_wall, []
    for side in ("ants", "mixed"):  # the Ants first: their compile is short, the padded one is not
        env, _, bodies, _, cfg = build_cohort(a.cohort, side, "parallel", knobs)
        print(f"{side}: template {env.spec} (nv {env.layout.nv}, observation {env.observation_size}, action "
              f"{env.action_size}), {cfg.num_envs} envs a body", flush=True)
        row = measure_train(env, cfg, bodies, a.steps, deadline)
        rows.append(show({"recipe": side, "spec": str(env.spec), "nv": int(env.layout.nv), **row}))
    ratio = rows[1]["agent_steps_s"] / rows[0]["agent_steps_s"]
    print(f"ratio mixed / ants agent-steps/s: {ratio:.3f} (issue 41: >= 0.5)", flush=True)
    return rows, ratio


def plot(rows: list[dict], path: str, ref: float | None, title: str) -> None:
    """agent-steps/s against P, one line per (side, E), log axes; the paper's loop dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for side, E in sorted({(r["recipe"], r["envs"]) for r in rows}):
        rs = sorted((r for r in rows if (r["recipe"], r["envs"]) == (side, E)), key=lambda r: r["pop"])
        plt.loglog([r["pop"] for r in rs], [r["agent_steps_s"] for r in rs], "o-", label=f"{side} E={E}")
    if ref:
        plt.axhline(ref, color="gray", ls="--", label="reference (1 body)")
    plt.gca().set(xlabel="P (bodies)", ylabel="agent-steps/s")
    plt.title(title, fontsize=8)
    plt.legend(fontsize=8)
    plt.savefig(path, dpi=120)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pop", type=int, nargs="+", default=[1, 4])
    p.add_argument("--envs", type=int, nargs="+", help="envs a body (default 1; --cohort: the preset's)")
    p.add_argument("--steps", type=int, default=20, help="vector steps per timed chunk")
    p.add_argument("--bodies", choices=("mixed", "ant"), default="mixed", help="the seed's bodies or the Ant")
    p.add_argument("--buffer", type=int, default=100_000, help="replay size per body")
    p.add_argument("--fast", action="store_true", help="also the fast recipe (TD3Config.fast)")
    p.add_argument("--reference-steps", type=int, default=500, help="0 skips the paper's loop")
    p.add_argument("--reference-device", default="cuda" if jax.default_backend() == "gpu" else "cpu")
    p.add_argument("--rejax", action="store_true", help="also the rejax peer, at the first E")
    p.add_argument("--rejax-steps", type=int, help="env steps an agent a rejax call (default --steps x E)")
    p.add_argument("--flops", action="store_true", help="XLA's cost of an update, and the TFLOP/s achieved")
    p.add_argument("--json", metavar="PATH", help="write the rows and the run's metadata")
    p.add_argument("--plot", metavar="PATH.png", help="plot agent-steps/s against P")
    p.add_argument("--cohort", metavar="PRESET", help="time PRESET's gen 0 against as many Ants instead")
    p.add_argument("--max-wall", type=float, metavar="S", help="--cohort: no second timed chunk past S s")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="--cohort: a td3.* or env.* field on both sides (VALUE as JSON); repeatable")
    return p


def train_figures(d: dict) -> dict:
    """Ours (faithful) at the largest P of the first E, with rejax at that P where it ran."""
    if not (ours := [x for x in d["rows"] if x["recipe"] == "faithful"]):
        return {}
    E = ours[0]["envs"]
    x = max((x for x in ours if x["envs"] == E), key=lambda x: x["pop"])
    peer = [p["agent_steps_s"] for p in d["rows"] if (p["recipe"], p["pop"]) == ("rejax", x["pop"])]
    rejax, ref, steps = (peer or [None])[0], d["meta"].get("reference_steps_s"), x["agent_steps_s"]
    return {"P": x["pop"], "E": E, "agent_steps_s": rounded(steps, 0),
            "agent_updates_s": rounded(x["agent_updates_s"], 0),
            "seq_step_ms": rounded(x["seq_step_ms"], 2), "compile_s": rounded(x["compile_s"]),
            "mib_body": rounded(x.get("mib_body")), "rejax_agent_steps_s": rounded(rejax, 0),
            "x_rejax": rounded(rejax and steps / rejax, 2), "reference_steps_s": rounded(ref),
            "x_reference": rounded(ref and steps / ref)}


def main(argv=None) -> int:
    p = parser()
    a = p.parse_args(argv)
    if a.cohort:
        knobs = parse_sets(p, a.set) | ({"td3.num_envs": a.envs[0]} if a.envs else {})
        print(device_line())
        try:
            rows, ratio = cohort(a, knobs)
        except em.ConfigError as e:  # an unknown preset, a --set of no field or of a value it refuses
            p.error(str(e))
        if a.json:
            write_json(a.json, argv, {"rows": rows, "ratio": ratio}, preset=a.cohort, knobs=knobs)
        return 0
    if a.set or a.max_wall is not None:
        p.error("--set and --max-wall go with --cohort")
    import peers  # the peers' sides; their own packages are imported where they run

    for flag, package, extra in (("reference_steps", "torch", "bench"), ("rejax", "rejax", "peer")):
        if getattr(a, flag) and importlib.util.find_spec(package) is None:  # skipped before anything compiles
            print(f"skipped: --{flag.replace('_', '-')} needs {package} (pip install -e .[{extra}])")
            setattr(a, flag, 0)
    print(device_line())
    ref = peers.reference_steps_per_s(a.reference_steps, a.reference_device) if a.reference_steps else None
    if ref:
        print(f"reference: the paper's loop (peers.py, torch on {a.reference_device}): {ref:.1f} steps/s")
    # the Ant in its own fitted template (nv 14: the model Brax's Ant and rejax step), others in the full one
    env = em.MorphEnv(em.EnvConfig(), ant_template(em.EnvConfig(), "fit") if a.bodies == "ant" else None)
    title = (f"{jax.devices()[0].device_kind}: {a.bodies} bodies in {env.spec} (nv {env.layout.nv}, "
             f"observation {env.observation_size}), {a.steps} vector steps a chunk, replay {a.buffer:,}")
    print(title)
    rows, failed, costs = measure(a, env, peers, ref)
    if a.json:
        out = {"rows": rows, "figures": train_figures({"rows": rows, "meta": {"reference_steps_s": ref}})}
        write_json(a.json, argv, out, reference_steps_s=ref, reference_device=a.reference_device, title=title,
                   update_cost=costs)
    if a.plot:
        try:
            plot(rows, a.plot, ref, title)
            print(f"wrote {a.plot}")
        except ImportError as e:  # a bare GPU image: the JSON has the rows to plot elsewhere
            print(f"plot skipped: {e}")
    if failed is not None:
        raise failed
    return 0


if __name__ == "__main__":
    sys.exit(main())
