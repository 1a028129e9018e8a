"""What the benchmark scripts share: the one module of ``benchmarks/`` that the others import
(``from common import ...``: a script's own folder is on ``sys.path`` when it runs as ``python
benchmarks/X.py``), never another script's names. Every name here is public, and it imports no script
(``tests/test_layers.py`` holds both). Sections: the device line, a --json and timing; physics presets;
XLA's cost; mixed populations; one genome in CPU MuJoCo (fidelity.py); our side of the learning parity
(parity.py ours and share) and a preset's first cohort against as many Ants (build_cohort).
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import itertools
import json
import statistics
import sys
import time

import jax
import mujoco
import numpy as np

import evojax_morph as em
from evojax_morph import EnvConfig, TD3Config, fields, tasks
from evojax_morph.body import genome as G
from evojax_morph.body import template as T
from evojax_morph.sim.cpu import CpuEnv, init_qpos


def versions() -> str:
    names = ("jax", "jaxlib", "mujoco", "mujoco-mjx", "numpy")  # "jax 0.10.2  jaxlib 0.10.2  mujoco ..."
    return "  ".join(f"{p} {importlib.metadata.version(p)}" for p in names)


def device_line() -> str:
    """Two lines: the device, then ``versions()``; what a script prints first."""
    d = jax.devices()[0]
    return f"device: {d.device_kind} ({d.platform}, {jax.device_count()} device(s), using 1)\n{versions()}"


def rounded(x, digits: int = 1):
    """``x`` rounded for a benchmark row's figures (None, a figure the run did not make, stays None)."""
    return None if x is None else round(float(x), digits)


def write_json(path: str, argv: list[str] | None, data: dict, **meta) -> None:
    """A script's --json: ``{"meta": {device, platform, versions, argv (default sys.argv[1:]), **meta},
    **data}`` (``python -m benchmarks add`` reads the meta); says where it wrote."""
    d = jax.devices()[0]
    meta = {"device": d.device_kind, "platform": d.platform, "versions": versions(),
            "argv": sys.argv[1:] if argv is None else list(argv), **meta}
    with open(path, "w", encoding="utf-8") as f:
        json.dump({"meta": meta, **data}, f, indent=1)
    print(f"wrote {path}")


def timed(run, carry, repeats: int):
    """``run(carry) -> carry`` once untimed (compiles, warms), then ``repeats`` times, each to the
    end of its device work: (median wall s, walls, last carry, first call s)."""
    t0 = time.perf_counter()
    carry = jax.block_until_ready(run(carry))
    first, walls = time.perf_counter() - t0, []
    for _ in range(repeats):
        t0 = time.perf_counter()
        carry = jax.block_until_ready(run(carry))
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), walls, carry, first


# Each preset is a set of evojax_morph.Physics overrides on top of EnvConfig's default physics.
PRESETS: dict[str, dict] = {
    "default": {},  # EnvConfig's (at the time of writing: Euler, Newton 4/8, elliptic cones)
    "rk4": {"integrator": "RK4"},
    "newton1": {"solver": "Newton", "iterations": 1, "ls_iterations": 4},
    "newton8": {"solver": "Newton", "iterations": 8, "ls_iterations": 16},
    "cg4": {"solver": "CG", "iterations": 4, "ls_iterations": 8},
}


def unique_physics(specs: list[str], impl: str | None = None) -> list[tuple[str, em.Physics]]:
    """[(name, Physics)] of ``specs``, each physics once (a preset identical to an earlier one is said
    and left out): a PRESETS name, or ``NAME=k=v,k=v`` of evojax_morph.Physics fields over EnvConfig's
    physics, each value read as the train command reads ``--env.physics.k v``; ``impl`` over each.
    ValueError, one line (the config's ConfigError among them): an unknown preset or a bad knob."""
    default = EnvConfig().physics
    hints = {path: hint for path, _, hint in fields.leaf_fields(default)}
    out, seen = [], {}
    for spec in specs:
        name, custom, body = spec.partition("=")
        if not custom and name not in PRESETS:
            raise ValueError(f"no preset {name!r} (known: {', '.join(PRESETS)}, or NAME=k=v)")
        knobs = {} if custom else dict(PRESETS[name])
        for k, eq, v in (map(str.strip, item.partition("=")) for item in body.split(",") if item.strip()):
            if not eq:
                raise ValueError(f"preset {name!r}: expected k=v, got {k!r}")
            knobs[k] = fields.parse_cli_value(v, hints.get(k), f"physics.{k}")
        physics = fields.from_dict(em.Physics, knobs | ({"impl": impl} if impl else {}), default, "physics")
        if physics in seen:
            print(f"note: {name} is the same physics as {seen[physics]}; not run twice")
            continue
        seen[physics] = name
        out.append((name, physics))
    return out


def physics_label(p: em.Physics) -> str:
    s = f"{p.integrator} {p.solver} {p.iterations}/{p.ls_iterations}"
    if p.integrator == "Euler" and not p.eulerdamp:
        s += " nodamp"
    return s + (" ell" if p.cone == "elliptic" else " pyr")


def compiled_cost(compiled) -> dict:
    """XLA's cost analysis (FLOPs, bytes accessed) and the optimised HLO's instruction count."""
    ca = compiled.cost_analysis()
    ca = ca[0] if isinstance(ca, (list, tuple)) else (ca or {})
    hlo = compiled.as_text() or ""
    n = sum(1 for x in hlo.splitlines() if " = " in x and not x.lstrip().startswith(("//", "HloModule")))
    return {"flops": float(ca.get("flops", "nan")), "bytes": float(ca.get("bytes accessed", "nan")),
            "hlo_instructions": n}


def mixed_genomes(pop: int, seed: int) -> list[G.Genome]:
    """init_population on one generator, called again until there are ``pop`` genomes."""
    return drawn(itertools.repeat(np.random.default_rng(seed)), pop)


def seeded_genomes(n: int, cfg: em.EvolveConfig | None = None) -> list[G.Genome]:
    """``n`` initial genomes: init_population of default_rng(0), then of default_rng(1), ... in turn
    (train_throughput.py's bodies; ``mixed_genomes`` draws from one generator)."""
    return drawn(map(np.random.default_rng, itertools.count()), n, cfg)


def drawn(rngs, n: int, cfg: em.EvolveConfig | None = None) -> list[G.Genome]:
    """The first ``n`` genomes of init_population on each generator of ``rngs`` in turn."""
    populations = (em.init_population(rng, cfg or em.EvolveConfig()) for rng in rngs)  # drawn as needed
    return list(itertools.islice(itertools.chain.from_iterable(populations), n))


# tests/test_env.py's mixed population (genome.examples()), the five- and six-legged examples
GENOMES = dict(zip(("ant", "capsule-ball", "sphere-hinge", "ball-only", "five-legs", "six-legs"),
                   G.examples() + G.examples_many_legs()))


def padded_cpu(g: G.Genome, cfg: EnvConfig):
    """(data, step(action)) of the genome in its padded template's MJCF in CPU MuJoCo, from
    the initial pose; ``step``: the slots' actions (clipped to [-1, 1]) on the motors of the same
    names, frame_skip mj_step calls."""
    m = em.compile_model(g, cfg.physics, cfg.capacity)
    d = mujoco.MjData(m)
    d.qpos[:] = init_qpos(m)
    mujoco.mj_forward(m, d)
    names = {i * cfg.capacity.max_segments + j: f"leg{i}_seg{j}_{seg.joint}"  # slot: its actuator
             for i, leg in enumerate(g.legs) for j, seg in enumerate(leg.segments)}
    slot = np.array(list(names), dtype=int)
    actuator = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, x) for x in names.values()], int)

    def step(a):
        d.ctrl[:] = 0.0
        d.ctrl[actuator] = np.clip(a[slot], -1, 1)
        for _ in range(cfg.frame_skip):
            mujoco.mj_step(m, d)

    return d, step


def run_cpu(g: G.Genome, cfg: EnvConfig, actions: np.ndarray, padded: bool = False):
    """The genome from its initial pose in CPU MuJoCo: its own model via CpuEnv, or (``padded``)
    ``padded_cpu``'s. actions (T, slots) -> torso positions (T+1, 3), ok (never non-finite nor reset
    by MuJoCo C for a bad acceleration)."""
    if padded:
        d, step = padded_cpu(g, cfg)
    else:
        w = CpuEnv(g, cfg)
        w.reset()
        d, step = w.data, w.step
    pos, ok, reset = [d.qpos[:3].copy()], True, d.warning[mujoco.mjtWarning.mjWARN_BADQACC]
    for a in actions:
        step(a)
        pos.append(d.qpos[:3].copy())
        ok = ok and bool(np.all(np.isfinite(d.qpos))) and not reset.number
    return np.array(pos), ok


def build(task: str, recipe: str, template: str, seeds: list[int], knobs: dict):
    """(env, trainer, bodies, keys, cfg) of one Ant per seed; ``knobs``: TD3Config fields and
    the env's episode_length, only to check the script at tiny sizes."""
    env_cfg, cfg = configs(task, recipe, knobs)
    env = em.MorphEnv(env_cfg, ant_template(env_cfg, template))
    keys = jax.numpy.stack([jax.random.key(s) for s in seeds])
    return env, em.make_population_train(env, cfg), env.bodies([G.ant()] * len(seeds)), keys, cfg


def ant_template(env_cfg, template: str):
    """The padded template the Ant trains in: ``fit`` its own, ``full`` the capacity's, or a
    preset's name (``paper``): the template that preset fits to its generation 0, in which its
    Ant trains among the evolved bodies (the Ant alone there, to tell what the template does to
    its learning from what sharing the population does)."""
    if template in ("fit", "full"):
        return T.grow(None, [G.ant()], env_cfg.capacity, template)
    run_cfg, genomes = first_cohort(template)
    return T.grow(None, genomes, env_cfg.capacity, run_cfg.run.template)


def first_cohort(preset: str):
    """(RunConfig, genomes) of ``train --preset PRESET``'s generation 0: the evolved population
    of the preset's run.seed, then its baselines (the Ant), the rows evolution.run trains."""
    cfg = em.preset(preset)
    state = em.Evolver(cfg.evolve, cfg.env.capacity).init(np.random.default_rng(cfg.run.seed))
    return cfg, list(state.population) + ([G.ant()] if cfg.run.baseline == "ant" else [])


def build_cohort(preset: str, side: str, recipe: str, knobs: dict):
    """(env, trainer, bodies, keys, cfg) of ``preset``'s first cohort (``side`` "mixed": its
    bodies in the template the preset fits to them) or as many Ants in the Ant's own fitted
    template (``side`` "ants"), both under the preset's env and ``recipe``'s TD3 at the preset's
    envs a body (``knobs`` over both, as :func:`configs`); one key per body, seeds 0, 1, ..."""
    run_cfg, genomes = first_cohort(preset)
    if not {"num_envs", "td3.num_envs"} & set(knobs):  # the preset's envs a body (paper: 256), not recipe's
        knobs = {**knobs, "td3.num_envs": run_cfg.td3.num_envs}
    env_cfg, cfg = configs(run_cfg.env.task, recipe, knobs, base_env=run_cfg.env)
    mixed = side == "mixed"
    env = em.MorphEnv(env_cfg, ant_template(env_cfg, preset if mixed else "fit"))
    keys = jax.numpy.stack([jax.random.key(s) for s in range(len(genomes))])
    bodies = env.bodies(genomes if mixed else [G.ant()] * len(genomes))
    return env, em.make_population_train(env, cfg), bodies, keys, cfg


def configs(task: str, recipe: str, knobs: dict, base_env: EnvConfig | None = None):
    """(EnvConfig, TD3Config) of a run of :func:`build`: the task's env (or ``base_env``, e.g.
    a preset's) and the recipe's TD3 with ``knobs`` ({"td3.FIELD" or "env.FIELD" or a bare TD3
    field: value}) over them."""
    env_keys = [k for k in knobs if k.startswith("env.") or k == "episode_length"]
    # nested fields (env.physics.integrator) through the config's own reader, its errors included
    env_fields = fields.nest({k.removeprefix("env."): knobs[k] for k in env_keys})
    env_cfg = fields.from_dict(EnvConfig, env_fields, base_env or tasks.get(task).default_config(), "env")
    knobs = {k.removeprefix("td3."): tuple(v) if isinstance(v, list) else v  # the config's tuples
             for k, v in knobs.items() if k not in env_keys}
    allowed = [f.name for f in dataclasses.fields(TD3Config)]
    unknown = sorted(set(knobs) - set(allowed))
    if unknown:  # the recipes take **overrides: a TypeError, not the config's one-line error, otherwise
        raise em.ConfigError(f"td3.{unknown[0]}", f"unknown field (allowed: {', '.join(allowed)})")
    cfg = {"fast": TD3Config.fast, "parallel": TD3Config.parallel}.get(recipe, TD3Config)(**knobs)
    return env_cfg, cfg


def parse_sets(parser, items: list[str]) -> dict:
    """``["td3.tau=0.005", "env.physics.integrator=RK4"]`` -> {"td3.tau": 0.005, ...}, each VALUE read
    as the train command reads ``--td3.tau 0.005`` (JSON where it parses, by the field's type; a name
    that is no field as JSON or text, for :func:`configs` to refuse). env fields may nest; td3's do not."""
    hints = {path: hint for path, _, hint in fields.leaf_fields(em.RunConfig())}
    out = {}
    for item in items:
        name, eq, text = item.partition("=")
        section, depth = name.split(".")[0], name.count(".")
        if not eq or not ((section == "td3" and depth == 1) or (section == "env" and depth >= 1)):
            parser.error(f"--set {item!r}: expected td3.FIELD=VALUE or env.FIELD=VALUE (env.physics.X=VALUE)")
        out[name] = fields.parse_cli_value(text, hints.get(name), name)
    return out
