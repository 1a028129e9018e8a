"""Training throughput: agent-steps/s of population TD3 on the MJX walking env, against the peers.

    python benchmarks/train_throughput.py --pop 1 2 --steps 5 --reference-steps 0     # CPU, tiny
    python benchmarks/train_throughput.py --pop 1 10 64 256 --steps 200 --rejax --json train.json --plot scaling.png
    python benchmarks/train_throughput.py --bodies ant --pop 1 8 --breakdown --flops  # where a step's time goes

For every P bodies x E envs (the faithful recipe; ``--fast`` adds the fast one's rows at its own
envs) it times a jitted, vmapped ``train_chunk`` of ``--steps`` vector steps after a compile call
(:func:`measure_train`): agent-steps/s = P E steps / wall, one sequential step's ms (the
population's env step and its updates), compile s, device memory per body (the GPU's peak over the
configuration, else the compiled chunk's ``memory_analysis()``: ``mem_source``). The sides are rows
of one table and one ``--json`` at the same P and E: ``--reference-steps N`` and ``--rejax``, the peers
(peers.py; "x reference", "x rejax": ours over them); ``--breakdown``, our step's parts alone (``env``:
the env step under ``lax.scan`` with zero actions; ``learner``: ``train_chunk`` on :class:`LinearEnv`
at the env's sizes; with ``--rejax`` ``brax-env``); ``--flops``, XLA's cost of one update of one agent
and the TFLOP/s achieved. ``--bodies ant``: the Ant in its own fitted template (nv 14, the model Brax's
Ant and rejax step). A configuration that fails (out of memory at the largest P) keeps the rows
before it, printed and saved, then raises. benchmarks/README.md says more.
"""

from __future__ import annotations

import argparse
import importlib.util
import itertools
import json
import sys
import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
from flax import struct

import evojax_morph as em
from evojax_morph import EnvConfig, MorphEnv, TD3Config
from evojax_morph.body import template as T
from evojax_morph.sim.env import POPULATION
from evojax_morph.td3 import replay
from evojax_morph.td3.learner import Learner, Updates
from evojax_morph.td3.networks import init_agent, make_networks
from evojax_morph.td3.state import state_axes

from common import (compiled_cost, device_line, make_physics, parse_preset, physics_label, seeded_genomes, timed,
                    write_json)

# -- the learner alone: a linear env (--breakdown's learner row) ---------------------------------


@struct.dataclass
class LinearBody:
    action_mask: jax.Array
    gain: jax.Array


@struct.dataclass
class LinearState:
    obs: jax.Array
    reward: jax.Array
    done: jax.Array
    info: dict
    metrics: dict
    t: jax.Array


@dataclass(frozen=True)
class LinearEnv:
    """obs' = 0.9 obs + gain * pad(action); reward = obs'[0]; truncation every 1000."""

    observation_size: int = 100
    action_size: int = 18
    episode_length: int = 1000  # the truncation period, read by evaluations and eval lanes

    def reset(self, body, keys):
        e = keys.shape[0]
        obs = jax.vmap(lambda k: 0.1 * jax.random.normal(k, (self.observation_size,)))(keys)
        z = jnp.zeros((e,))
        return LinearState(obs, z, z, {"truncation": z, "final_obs": obs}, {}, jnp.zeros((e,), int))

    def step(self, body, s, action):
        a = jnp.zeros_like(s.obs).at[:, : self.action_size].set(action * body.action_mask)
        obs = 0.9 * s.obs + body.gain * a
        t = s.t + 1
        done = (t >= self.episode_length).astype(jnp.float32)
        return LinearState(jnp.where(done[:, None] > 0, 0.0, obs), obs[:, 0], done,
                           {"truncation": done, "final_obs": obs}, {}, jnp.where(done > 0, 0, t))


def linear_bodies(pop: int, action_size: int) -> LinearBody:
    """``pop`` bodies of ``LinearEnv``: every slot moves, gains 0.5 to 1.5."""
    return LinearBody(jnp.ones((pop, action_size)), jnp.linspace(0.5, 1.5, pop)[:, None])


def time_chunks(env, cfg: TD3Config, bodies, steps: int):
    """Init a population (one row per body of ``bodies``) and time ``train_chunk`` of ``steps``
    vector steps, vmapped and jitted (the state donated off CPU), as the trainer runs it.
    -> (chunk, state, compile s: init and the first call, wall s: the faster of the next two)."""
    learner, axes = Learner(env, cfg), state_axes()
    init_fn = jax.jit(jax.vmap(learner.init, out_axes=axes, axis_name=POPULATION))
    chunk = jax.jit(
        jax.vmap(lambda s, b: learner.train_chunk(s, b, steps), in_axes=(axes, 0), out_axes=(axes, 0),
                 axis_name=POPULATION),
        donate_argnums=(0,) if jax.default_backend() != "cpu" else (),
    )
    t = time.perf_counter()
    state = init_fn(jax.random.split(jax.random.key(0), jax.tree.leaves(bodies)[0].shape[0]), bodies)
    init_s = time.perf_counter() - t
    _, walls, state, first_s = timed(lambda s: chunk(s, bodies)[0], state, 2)
    return chunk, state, init_s + first_s, min(walls)


def update_cost(cfg: TD3Config, obs_size: int, action_size: int) -> dict:
    """XLA's cost of one TD3 update of one agent, averaged over a policy_delay cycle:
    FLOPs, bytes accessed, and the optimised HLO's instruction count (of the update with the
    delayed actor/target step). Visible on any backend, so a change shows without a GPU."""
    nets = make_networks(cfg, action_size)
    agent = init_agent(jax.random.PRNGKey(0), nets, obs_size)
    updates = Updates(nets, cfg)
    buf = replay.init_buffer(cfg.buffer_size, obs_size, action_size, cfg.storage_dtype)
    buf = buf.replace(count=jnp.asarray(cfg.buffer_size, jnp.int32))
    mask, key = jnp.ones((action_size,)), jax.random.PRNGKey(1)

    def cost(actor_due: bool) -> dict:
        fn = jax.jit(lambda a, b, k: updates.update(a, b, k, mask, None, actor_due=actor_due))
        return compiled_cost(fn.lower(agent, buf, key).compile())

    d = cfg.policy_delay
    plain, delayed = cost(False), cost(True)
    mean = {k: ((d - 1) * plain[k] + delayed[k]) / d for k in ("flops", "bytes")}
    return {**mean, "hlo_instructions": delayed["hlo_instructions"]}


# -- a training chunk: throughput and memory (every row of ours) -------------------------------


def memory_stats() -> dict | None:
    try:
        return jax.devices()[0].memory_stats()
    except Exception:  # noqa: BLE001 - backends without it (CPU) return None or raise
        return None


def memory_per_body(chunk, state, bodies, pop: int, before: dict | None) -> dict:
    """MiB of device memory per body, and how it was measured (the module's docstring)."""
    m = chunk.lower(state, bodies).compile().memory_analysis()  # cached from the timed calls: no compile
    compiled = m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes - m.alias_size_in_bytes
    after, peak = memory_stats(), "peak_bytes_in_use"
    if before and after and after.get(peak, 0) > before.get(peak, 0):
        used, source = after[peak] - before["bytes_in_use"], "peak"
    else:
        used, source = compiled, "compiled"
    return {"mib_body": used / pop / 2**20, "mem_source": source, "mib_body_compiled": compiled / pop / 2**20}


def population(n: int, bodies: str = "mixed") -> list[em.Genome]:
    """``n`` bodies: the Ant ``n`` times, or a mixed population (the seed's initial
    distribution, seeds 0, 1, ... in turn)."""
    return [em.ant()] * n if bodies == "ant" else seeded_genomes(n)


def train_env(bodies: str, template: str | None, pops, physics: dict | None = None) -> MorphEnv:
    """The env the bodies are timed in: ``template`` fit (the template fitted to the largest
    population's bodies: the Ant's own 4 x 2 hinges, nv 14, for ``--bodies ant``) or full (the
    6 x 4 capacity template); default fit for the Ant, full for mixed bodies."""
    cfg = EnvConfig(physics=make_physics(physics or {}))  # a preset's evojax_morph.Physics overrides (PRESETS)
    template = template or ("fit" if bodies == "ant" else "full")
    return MorphEnv(cfg, T.grow(None, population(max(pops), bodies), cfg.capacity, template))


def measure_train(env, cfg: TD3Config, pop: int, steps: int, kind: str = "mixed") -> dict:
    """One row of ours: ``train_chunk`` of ``steps`` vector steps over ``pop``
    bodies (``population(pop, kind)``), timed after a compile call (the faster of two)."""
    before = memory_stats()
    bodies = env.bodies(population(pop, kind))
    chunk, state, compile_s, wall = time_chunks(env, cfg, bodies, steps)
    return {
        "pop": pop, "envs": cfg.num_envs, "batch": cfg.batch_size, "updates/vstep": cfg.updates_per_vector_step,
        "compile_s": compile_s, "seq_step_ms": 1e3 * wall / steps,
        "agent_steps_s": pop * cfg.num_envs * steps / wall,
        "agent_updates_s": pop * cfg.updates_per_vector_step * steps / wall,
        **memory_per_body(chunk, state, bodies, pop, before),
        "replay_mib_body": cfg.buffer_size * replay.bytes_per_transition(env.observation_size, env.action_size, cfg)
        / 2**20,
    }


COLUMNS = (  # header, key, width, format; a row without the key prints "-"
    ("side", "recipe", 9, ""), ("P", "pop", 5, "d"), ("E", "envs", 4, "d"), ("batch", "batch", 6, "d"),
    ("upd/vs", "updates/vstep", 6, "d"), ("compile s", "compile_s", 10, ".1f"), ("seq step ms", "seq_step_ms", 12, ".2f"),
    ("agent-steps/s", "agent_steps_s", 14, ".0f"), ("agent-upd/s", "agent_updates_s", 12, ".0f"),
    ("x reference", "x_reference", 12, ".1f"), ("x rejax", "x_rejax", 8, ".2f"), ("MiB/body", "mib_body", 9, ".1f"),
    ("replay MiB/b", "replay_mib_body", 12, ".1f"), ("TFLOP/s", "tflops", 8, ".3f"))


def time_scan(step, state, steps: int) -> tuple[float, float]:
    """(compile s, ms a step) of ``lax.scan(step)`` over ``steps`` steps: the faster of two calls after one."""
    run = jax.jit(lambda s: jax.lax.scan(lambda c, _: (step(c), None), s, None, length=steps)[0])
    # committed as jit's outputs are, or the first timed call would be another cache entry (a compile)
    _, walls, _, compile_s = timed(run, jax.device_put(state, jax.devices()[0]), 2)
    return compile_s, 1e3 * min(walls) / steps


def part(name: str, pop: int, envs: int, compile_s: float, ms: float) -> dict:
    return {"recipe": name, "pop": pop, "envs": envs, "compile_s": compile_s, "seq_step_ms": ms,
            "agent_steps_s": pop * envs * 1e3 / ms}


def breakdown(env, cfg: TD3Config, pop: int, kind: str, steps: int, brax: bool):
    """The parts of our step alone, rows of the table as each is measured: the env, the learner, Brax's Ant's env."""
    E, bodies = cfg.num_envs, env.bodies(population(pop, kind))
    state = env.vmap_reset(bodies, jax.random.split(jax.random.key(0), pop * E).reshape(pop, E))
    zeros = jnp.zeros((pop, E, env.action_size))
    yield part("env", pop, E, *time_scan(lambda s: env.vmap_step(bodies, s, zeros), state, steps))
    lin = LinearEnv(observation_size=env.observation_size, action_size=env.action_size)
    _, _, compile_s, wall = time_chunks(lin, cfg, linear_bodies(pop, env.action_size), steps)
    yield {**part("learner", pop, E, compile_s, 1e3 * wall / steps), "batch": cfg.batch_size,
           "updates/vstep": cfg.updates_per_vector_step,
           "agent_updates_s": pop * cfg.updates_per_vector_step * steps / wall}
    if brax:
        from brax import envs

        ant = envs.get_environment("ant", backend="mjx")
        s = jax.vmap(ant.reset)(jax.random.split(jax.random.PRNGKey(0), pop))
        zeros = jnp.zeros((pop, ant.action_size))
        yield part("brax-env", pop, 1, *time_scan(lambda s: jax.vmap(ant.step)(s, zeros), s, steps))


def measure(a, env, peers) -> tuple[list[dict], Exception | None, dict]:
    """Every row, side by side as they are measured, so a run cut short keeps whole sets."""
    rows, costs = [], {}

    def add(row):
        rows.append(row)
        print(row, flush=True)

    def ours(recipe, cfg, P):
        first = {"recipe": recipe, **measure_train(env, cfg, P, a.steps, a.bodies)}
        for r in itertools.chain([first], breakdown(env, cfg, P, a.bodies, a.steps, a.rejax) if a.breakdown else []):
            if recipe in costs and r["recipe"] in (recipe, "learner"):  # the learner's FLOP/s achieved
                r["tflops"] = r["agent_updates_s"] * costs[recipe]["flops"] / 1e12
            add(r)

    recipes = [("faithful", TD3Config(warmup_steps=0, num_envs=E, buffer_size=a.buffer)) for E in a.envs]
    recipes += [("fast", TD3Config.fast(warmup_steps=0, buffer_size=a.buffer))] if a.fast else []
    try:
        for recipe, cfg in recipes:
            if a.flops:  # per recipe: the cost of an update does not depend on P or E
                costs[recipe] = update_cost(cfg, env.observation_size, env.action_size)
                print(f"{recipe}: one update of one agent (XLA's cost analysis): {costs[recipe]['flops'] / 1e6:.1f} "
                      f"MFLOP, {costs[recipe]['bytes'] / 1e6:.1f} MB, {costs[recipe]['hlo_instructions']} HLO "
                      "instructions", flush=True)
            for P in a.pop:
                ours(recipe, cfg, P)
                if a.rejax and recipe == "faithful" and cfg.num_envs == a.envs[0]:
                    add({"recipe": "rejax", **peers.rejax_measure(P, a.rejax_steps or a.steps * cfg.num_envs,
                                                                  cfg.num_envs, a.buffer)})
        failed = None
    except Exception as e:  # noqa: BLE001 - e.g. out of memory at the largest P: keep the rows measured
        failed = e
        print(f"stopped: {type(e).__name__}: {' '.join(str(e).split())[:400]}", flush=True)
    return rows, failed, costs


def ratios(rows: list[dict], ref: float | None) -> None:
    """Ours over the reference loop (every recipe) and over rejax (the faithful rows at rejax's P and E)."""
    peer = {(r["pop"], r["envs"]): r for r in rows if r["recipe"] == "rejax"}
    for r in rows:
        if r["recipe"] in ("faithful", "fast") and ref:
            r["x_reference"] = r["agent_steps_s"] / ref
        if r["recipe"] == "faithful" and (r["pop"], r["envs"]) in peer:
            r["x_rejax"] = r["agent_steps_s"] / peer[r["pop"], r["envs"]]["agent_steps_s"]


def table(rows: list[dict]) -> None:
    cols = [c for c in COLUMNS if any(c[1] in r for r in rows)]
    print("\n" + " ".join(f"{h:<{w}}" if not f else f"{h:>{w}}" for h, _, w, f in cols))
    for r in rows:
        print(" ".join(f"{r[k]:{w}{f}}" if k in r and f else f"{r.get(k, '-'):{'<' if not f else '>'}{w}}"
                       for _, k, w, f in cols))


def plot(rows: list[dict], path: str, ref: float | None, title: str) -> None:
    """agent-steps/s and ms per sequential step / P against P, one line per (side, E), log axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for side, E in sorted({(r["recipe"], r["envs"]) for r in rows}):
        rs = sorted((r for r in rows if (r["recipe"], r["envs"]) == (side, E)), key=lambda r: r["pop"])
        axes[0].plot([r["pop"] for r in rs], [r["agent_steps_s"] for r in rs], "o-", label=f"{side} E={E}")
        axes[1].plot([r["pop"] for r in rs], [r["seq_step_ms"] / r["pop"] for r in rs], "o-", label=f"{side} E={E}")
    pops = sorted({r["pop"] for r in rows})
    for ax, ylabel, y in ((axes[0], "agent-steps/s", ref), (axes[1], "ms per sequential step / P", ref and 1e3 / ref)):
        if y:
            ax.axhline(y, color="gray", ls="--", label="reference (1 body)")
        ax.set(xscale="log", yscale="log", xlabel="P (bodies)", ylabel=ylabel)
        ax.set_xticks(pops, [str(p) for p in pops], minor=False)  # the measured P, not powers of ten
        ax.minorticks_off()
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pop", type=int, nargs="+", default=[1, 4])
    p.add_argument("--envs", type=int, nargs="+", default=[1])
    p.add_argument("--steps", type=int, default=20, help="vector steps per timed chunk")
    p.add_argument("--bodies", choices=("mixed", "ant"), default="mixed", help="the seed's initial bodies or the Ant")
    p.add_argument("--physics", default="default", metavar="PRESET", help="common.PRESETS' name or NAME=k=v,k=v")
    p.add_argument("--template", choices=("fit", "full"), help="default: fit for the Ant, full for mixed bodies")
    p.add_argument("--buffer", type=int, default=100_000, help="replay size per body")
    p.add_argument("--fast", action="store_true", help="also the fast recipe (TD3Config.fast)")
    p.add_argument("--reference-steps", type=int, default=500, help="0 skips the paper's loop")
    p.add_argument("--reference-device", default="cuda" if jax.default_backend() == "gpu" else "cpu")
    p.add_argument("--rejax", action="store_true", help="also the rejax peer, at the first E")
    p.add_argument("--rejax-steps", type=int, help="env steps per agent of a timed rejax call (default --steps x E)")
    p.add_argument("--breakdown", action="store_true", help="also the env and the learner alone")
    p.add_argument("--flops", action="store_true", help="XLA's cost of an update, and the TFLOP/s achieved")
    p.add_argument("--json", metavar="PATH", help="write the rows and the run's metadata")
    p.add_argument("--plot", metavar="PATH.png", help="plot throughput and per-body cost against P")
    p.add_argument("--from-json", metavar="PATH", help="only plot (--plot) the rows of an earlier --json")
    return p


def main(argv=None) -> int:
    a = parser().parse_args(argv)
    if a.from_json:
        with open(a.from_json) as f:
            saved = json.load(f)
        plot(saved["rows"], a.plot or "scaling.png", saved["meta"]["reference_steps_s"], saved["meta"]["title"])
        return 0
    import peers  # the peers' sides; their own packages are imported where they run

    for flag, package, extra in (("reference_steps", "torch", "bench"), ("rejax", "rejax", "peer")):
        if getattr(a, flag) and importlib.util.find_spec(package) is None:  # skipped before anything compiles
            print(f"skipped: --{flag.replace('_', '-')} needs {package} (pip install -e .[{extra}])")
            setattr(a, flag, 0)

    device = jax.devices()[0].device_kind
    print(device_line())
    env = train_env(a.bodies, a.template, a.pop, parse_preset(a.physics)[1])
    title = (f"{device}, jax {jax.__version__}: {a.bodies} bodies in {env.spec}, {physics_label(env.cfg.physics)}, "
             f"{a.steps} vector steps per chunk, replay {a.buffer:,}")
    print(f"bodies: {a.bodies}, template {env.spec} (nv {env.layout.nv}, observation {env.observation_size}, "
          f"action {env.action_size}), physics {physics_label(env.cfg.physics)}")
    rows, failed, costs = measure(a, env, peers)
    ref = peers.reference_steps_per_s(a.reference_steps, a.reference_device) if a.reference_steps else None
    ratios(rows, ref)
    table(rows)
    if ref:
        print(f"reference: the paper's loop (peers.py, torch on {a.reference_device}): {ref:.1f} steps/s")
    print("MiB/body: device memory per body (peak, else compiled: the docstring); replay MiB/b: --buffer x "
          "bytes_per_transition")
    if a.json:
        write_json(a.json, argv, {"rows": rows}, reference_steps_s=ref, reference_device=a.reference_device,
                   title=title, update_cost=costs)
    if a.plot:
        try:
            plot(rows, a.plot, ref, title)
            print(f"wrote {a.plot}")
        except ImportError as e:  # a bare GPU image: the JSON has the rows, re-plot with --from-json
            print(f"plot skipped: {e}")
    if failed is not None:
        raise failed
    return 0


if __name__ == "__main__":
    sys.exit(main())
