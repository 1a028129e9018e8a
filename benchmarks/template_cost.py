"""What the padded template costs, visible on any backend: size and XLA cost of one physics step.

For each template (capacity legs x segments) and for the Ant's own unpadded MJCF, one body
of the template is compiled by MuJoCo and put into MJX, then one ``mjx.step`` of one env is
compiled and XLA's cost analysis read off (FLOPs and bytes accessed; the solver's while
loops are counted once, so these are floors, and the ratio between rows is what to read),
with the optimised HLO's instruction count. Sizes: nv (degrees of freedom), nu (motors),
ncon (contact candidates MJX computes every step) and nefc (constraint rows the solver
carries: contacts x cone rows + limits).

    python benchmarks/template_cost.py                          # 6x4 (default capacity), fitted sizes, the Ant
    python benchmarks/template_cost.py --capacity 6x4 5x4 4x2 --json cost.json
    python benchmarks/template_cost.py --population paper large --generations 9

The last column is the 6 x 4 template's FLOPs over the row's: how much cheaper a
step gets if the template is fitted to that size.

``--population PRESET ...`` prices what a run of that preset trains in, under the preset's own
physics (printed where it is not the table's: the ``paper*`` presets' walk-ant-v4 steps RK4; a
control step is the preset's frame_skip of these steps): the preset's initial
population (drawn with its seed, as ``train`` draws it), the Ant baseline included, in its
fitted template (``evojax_morph.body.template.fit``: largest leg and segment counts, only the joint
kinds and torso shapes in use) against the preset's full capacity template, then the Ant
alone in its fitted template. ``--generations N`` also lists the template each of N
generations would train in (``template.grow``) when the evolution is run on the host with
random fitness (the preset's seed): how often a run's template grows, i.e. recompiles.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import jax
import numpy as np

from evojax_morph.body import padded as batch
from evojax_morph.evolve import evolver as evolve
from evojax_morph import config as C
from evojax_morph.body import genome as G
from evojax_morph.body import mjcf
from evojax_morph.body import template as T
from evojax_morph.body._mjx import mjx
from evojax_morph.tasks.config import EnvConfig


def _capacity(text: str) -> G.Capacity:
    try:
        legs, segs = (int(v) for v in text.lower().split("x"))
        return G.Capacity(legs, segs)
    except (ValueError, G.GenomeError):
        raise argparse.ArgumentTypeError(f"--capacity: expected LEGSxSEGMENTS like 6x4, got {text!r}") from None


def step_cost(mj_model, repeats: int = 0) -> dict:
    """Sizes of ``mj_model`` in MJX and XLA's cost of one compiled mjx.step of one env; with
    ``repeats``, also that compiled step timed (median of ``repeats`` calls from the same state)."""
    m = mjx.put_model(mj_model)
    d = jax.jit(mjx.forward)(m, mjx.make_data(m))
    compiled = jax.jit(mjx.step).lower(m, d).compile()
    timed = {}
    if repeats:
        jax.block_until_ready(compiled(m, d))
        walls = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(compiled(m, d))
            walls.append(time.perf_counter() - t0)
        timed = {"step_us": 1e6 * statistics.median(walls)}
    ca = compiled.cost_analysis()
    ca = ca[0] if isinstance(ca, (list, tuple)) else ca
    hlo = sum(1 for line in compiled.as_text().splitlines() if " = " in line)
    impl = d._impl  # mujoco-mjx 3.17 keeps contacts and constraint rows in the JAX impl
    return {"nv": int(mj_model.nv), "nu": int(mj_model.nu), "ncon": int(impl.contact.dist.shape[0]),
            "nefc": int(impl.efc_J.shape[0]),
            "flops": float(ca["flops"]), "bytes": float(ca.get("bytes accessed", float("nan"))),
            "hlo_instructions": hlo, **timed}


_COSTS: dict = {}


def spec_cost(spec: T.TemplateSpec, physics, repeats: int = 0) -> dict:
    """step_cost of a template (any genome it holds gives the same structure), once per spec."""
    if (spec, physics) not in _COSTS:
        _COSTS[spec, physics] = step_cost(mjcf.compile_model(batch.probe(spec), physics, spec), repeats)
    return _COSTS[spec, physics]


def cohort(name: str) -> tuple[C.RunConfig, list[G.Genome], np.random.Generator, evolve.Evolver, object]:
    """A preset's first cohort as ``train`` draws it: the initial population and the baseline."""
    cfg = C.preset(name)
    evolver = evolve.Evolver(cfg.evolve, cfg.env.capacity)
    state = evolver.init(np.random.default_rng(cfg.run.seed))
    baseline = [G.ant()] if cfg.run.baseline == "ant" else []
    return cfg, list(state.population) + baseline, evolver, state, baseline


def grown_templates(name: str, generations: int) -> list[T.TemplateSpec]:
    """The templates ``generations`` generations of a preset would train in, the evolution run
    on the host with random fitness (numpy Generator of the preset's seed)."""
    cfg, first, evolver, state, baseline = cohort(name)
    rng = np.random.default_rng(cfg.run.seed)
    spec, out = None, []
    for _ in range(generations):
        spec = T.grow(spec, list(state.population) + baseline, cfg.env.capacity, cfg.run.template)
        out.append(spec)
        state = evolver.ask(evolver.tell(state, rng.normal(size=len(state.population))))[0]
    return out


def populations(names: list[str], generations: int, physics, repeats: int = 0) -> list[dict]:
    rows = []
    for name in names:
        cfg, genomes, *_ = cohort(name)
        full, fitted = T.TemplateSpec.full(cfg.env.capacity), T.grow(None, genomes, cfg.env.capacity)
        n_legs = sorted({len(g.legs) for g in genomes})
        print(f"{name}: {len(genomes)} bodies (seed {cfg.run.seed}, {cfg.run.baseline} baseline), legs {n_legs}, "
              f"at most {max(len(leg.segments) for g in genomes for leg in g.legs)} segments -> fitted template {fitted}")
        own = cfg.env.physics  # what the preset trains under (the paper presets: walk-ant-v4's RK4)
        if own != physics:
            print(f"  {name}'s physics (its rows): {own}; a control step is {cfg.env.frame_skip} of its steps")
        for kind, spec in (("full", full), ("fitted", fitted)):
            rows.append({"model": f"{name} {kind} {spec.legs}x{spec.segments}", "preset": name, "template": str(spec),
                         **spec_cost(spec, own, repeats)})
        if generations:
            specs = grown_templates(name, generations)
            steps = [f"gen {g}: {s.legs}x{s.segments} {'+'.join(s.joints)}" for g, s in enumerate(specs)
                     if g == 0 or s != specs[g - 1]]
            print(f"  {generations} generations, random fitness: {len(set(specs))} template(s), "
                  f"{len(set(specs)) - 1} growth(s): {'; '.join(steps)}")
    ant = T.fit([G.ant()], G.Capacity())
    rows.append({"model": f"Ant fitted {ant.legs}x{ant.segments}", "preset": "", "template": str(ant),
                 **spec_cost(ant, physics, repeats)})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--capacity", type=_capacity, nargs="+",
                    default=[G.Capacity(6, 4), G.Capacity(5, 4), G.Capacity(4, 4), G.Capacity(4, 2)],
                    help="templates to price, LEGSxSEGMENTS (default: 6x4 5x4 4x4 4x2)")
    ap.add_argument("--population", nargs="+", choices=sorted(C.PRESETS), metavar="PRESET",
                    help=f"instead, price the template fitted to a preset's first cohort ({', '.join(C.PRESETS)}) "
                         "against its full template")
    ap.add_argument("--generations", type=int, default=0,
                    help="with --population: list the templates of N generations (host evolution, random fitness)")
    ap.add_argument("--time", type=int, default=0, metavar="N",
                    help="also time each compiled one-env step: median of N calls (a CPU latency figure)")
    ap.add_argument("--json", metavar="OUT", help="write the rows as JSON")
    args = ap.parse_args(argv)
    physics = EnvConfig().physics
    if args.population:
        rows = populations(args.population, args.generations, physics, args.time)
        rows.append({"model": "plain Ant (own MJCF)", **step_cost(mjcf.compile_model(G.ant(), physics), args.time)})
        return _table(rows, physics, args.json)
    rows = []
    for cap in args.capacity:
        # any genome that fits gives the same padded structure; the Ant fits every template >= 4x2
        probe = G.ant() if cap.max_legs >= 4 and cap.max_segments >= 2 else G.examples()[0]
        rows.append({"model": f"template {cap.max_legs}x{cap.max_segments}",
                     **step_cost(mjcf.compile_model(probe, physics, cap), args.time)})
    rows.append({"model": "plain Ant (own MJCF)", **step_cost(mjcf.compile_model(G.ant(), physics), args.time)})
    return _table(rows, physics, args.json)


def _table(rows: list[dict], physics, json_path: str | None) -> int:
    base = rows[0]["flops"]
    print(f"device: {jax.devices()[0].device_kind}  jax {jax.__version__}  physics: {physics}")
    timed = all("step_us" in r for r in rows)
    h = (f"{'model':<24} {'nv':>4} {'nu':>4} {'ncon':>5} {'nefc':>5} {'MFLOP':>8} {'MB':>7} {'hlo':>6} "
         f"{'x fewer FLOPs':>14}" + (f" {'us/step':>8} {'steps/s':>8}" if timed else ""))
    print(h)
    print("-" * len(h))
    for r in rows:
        print(f"{r['model']:<24} {r['nv']:>4} {r['nu']:>4} {r['ncon']:>5} {r['nefc']:>5} {r['flops'] / 1e6:>8.3f} "
              f"{r['bytes'] / 1e6:>7.3f} {r['hlo_instructions']:>6} {base / r['flops']:>14.2f}"
              + (f" {r['step_us']:>8.0f} {1e6 / r['step_us']:>8.0f}" if timed else ""))
    print(f"(one mjx.step of one env; the last column is {rows[0]['model']}'s FLOPs over the row's"
          + ("; us/step: median wall of the compiled step, one env, this machine)" if timed else ")"))
    if json_path:
        with open(json_path, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
