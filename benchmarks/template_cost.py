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

``--cohort PRESET`` prices one step of the preset's first cohort (its population and the Ant
baseline) against the plain Ant measured in the same run, per env and physics step, with
the ratios over the Ant's FLOPs and bytes:

    python benchmarks/template_cost.py --cohort paper --json cost.json
    python benchmarks/template_cost.py --cohort paper --each --lowered   # fast: no XLA compile

rows: the plain Ant (its own MJCF); the cohort's fitted template as it was before slot
patterns (every slot a hinge and a ball, the unused one held by limits); the fitted
template of today (``template.fit``: per slot only the joint kinds some body uses there, the
slots no body uses left out); with ``--each``, every body in the template fitted to it alone
(its own model: what the cohort would cost as one program per body), the mean over the
bodies (sizes: the largest). ``--programs K ...``: the cohort split into K groups of similar bodies, one
program (template) each (``partition``: greedy, by a FLOP estimate from the template's nv and
constraint rows), the mean over the bodies of their group's step. ``--lowered`` reads the
cost of the HLO before XLA's passes
(seconds instead of a minute a template; FLOPs about 0.8 x the compiled ones, bytes not
comparable): for quick comparisons only. ``--self-collision``: every row with segments that
collide with everything (``Physics.self_collision``, the seed's code) instead of the
default's floor only (contype 1 / conaffinity 0 on every body geom: the only contact
candidates are against the floor).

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
import dataclasses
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
import evojax_morph as em
from evojax_morph.body import template as T
from evojax_morph.body._mjx import mjx
from evojax_morph import EnvConfig


def _capacity(text: str) -> G.Capacity:
    try:
        legs, segs = (int(v) for v in text.lower().split("x"))
        return G.Capacity(legs, segs)
    except (ValueError, G.GenomeError):
        raise argparse.ArgumentTypeError(f"--capacity: expected LEGSxSEGMENTS like 6x4, got {text!r}") from None


def step_cost(mj_model, repeats: int = 0, lowered: bool = False) -> dict:
    """Sizes of ``mj_model`` in MJX and XLA's cost of one compiled mjx.step of one env; with
    ``repeats``, also that compiled step timed (median of ``repeats`` calls from the same state);
    ``lowered``: the cost of the HLO before XLA's passes, nothing compiled."""
    m = mjx.put_model(mj_model)
    # the cost depends on shapes only; a forward first is for the timed calls' state
    d = jax.jit(mjx.forward)(m, mjx.make_data(m)) if repeats else mjx.make_data(m)
    low = jax.jit(mjx.step).lower(m, d)
    if lowered:
        ca = low.cost_analysis()
        impl = d._impl
        return {"nv": int(mj_model.nv), "nu": int(mj_model.nu), "ncon": int(impl.contact.dist.shape[0]),
                "nefc": int(impl.efc_J.shape[0]), "flops": float(ca["flops"]),
                "bytes": float(ca.get("bytes accessed", float("nan"))), "hlo_instructions": 0}
    compiled = low.compile()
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
        _COSTS[spec, physics] = step_cost(em.compile_model(batch.probe(spec), physics, spec), repeats)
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


def cohort_rows(name: str, each: bool, lowered: bool, physics) -> list[dict]:
    """The plain Ant, then the preset's first cohort in its fitted template before and after
    slot patterns, then (``each``) the mean over its bodies, each in its own fitted template;
    all under ``physics``."""
    cfg, genomes, *_ = cohort(name)
    cap = cfg.env.capacity
    fitted = T.fit(genomes, cap)
    print(f"{name}: {len(genomes)} bodies (seed {cfg.run.seed}, the Ant included); fitted template {fitted}")
    cost = lambda g, spec: step_cost(em.compile_model(g, physics, spec), lowered=lowered)  # noqa: E731
    rows = [{"model": "plain Ant (own MJCF)", **step_cost(em.compile_model(G.ant(), physics), lowered=lowered)},
            {"model": f"{name} before patterns", "template": str(dataclasses.replace(fitted, pattern=None)),
             **cost(genomes[0], dataclasses.replace(fitted, pattern=None))},
            {"model": f"{name} slot pattern", "template": str(fitted), **cost(genomes[0], fitted)}]
    if each:
        own = [cost(g, T.fit([g], cap)) for g in genomes]
        mean = {k: (max if k in ("nv", "nu", "ncon", "nefc") else statistics.mean)(r[k] for r in own) for k in own[0]}
        rows.append({"model": f"{name} each its own", "template": "one per body", **mean,
                     "bodies": [{"template": str(T.fit([g], cap)), **r} for g, r in zip(genomes, own)]})
    return rows


def _sizes(spec: T.TemplateSpec, genome: G.Genome, physics) -> tuple[int, int]:
    """(nv, nefc) of a template in MJX (no program compiled)."""
    if (spec, physics) not in _SIZES:
        m = em.compile_model(genome, physics, spec)
        _SIZES[spec, physics] = (int(m.nv), int(mjx.make_data(mjx.put_model(m))._impl.efc_J.shape[0]))
    return _SIZES[spec, physics]


_SIZES: dict = {}


def proxy(nv: int, nefc: int) -> float:
    """A step's FLOPs from its sizes: Newton's nv x nv Hessian over the constraint rows and a
    per-row term (fitted to this script's --lowered rows of 2026-12-24: the Ant, the paper
    cohort's 5 x 4 before and after patterns and its bodies alone, within 15 %)."""
    return nefc * (13.4 * nv * nv + 4600.0)


def partition(genomes: list[G.Genome], k: int, capacity: G.Capacity, physics) -> list[list[int]]:
    """The cohort in ``k`` groups, one program each (``template.partition``: greedy merging),
    priced by ``proxy`` of each group's fitted template's measured sizes. Indices into ``genomes``."""
    return T.partition(genomes, k, capacity,
                       cost=lambda spec, members: len(members) * proxy(*_sizes(spec, members[0], physics)))


def program_rows(name: str, ks: list[int], lowered: bool, physics) -> list[dict]:
    """The preset's first cohort split into k programs (:func:`partition`), per k: the FLOPs and
    bytes of a body's env step averaged over the bodies, each in its group's template."""
    cfg, genomes, *_ = cohort(name)
    cap = cfg.env.capacity
    rows = []
    for k in ks:
        groups = partition(genomes, k, cap, physics)
        parts = []
        for group in groups:
            spec = T.fit([genomes[i] for i in group], cap)
            parts.append((len(group), spec, step_cost(em.compile_model(genomes[group[0]], physics, spec),
                                                      lowered=lowered)))
        n = len(genomes)
        mean = {key: sum(w * c[key] for w, _, c in parts) / n for key in ("flops", "bytes", "hlo_instructions")}
        big = {key: max(c[key] for _, _, c in parts) for key in ("nv", "nu", "ncon", "nefc")}
        rows.append({"model": f"{name} in {len(groups)} programs", "template": "; ".join(str(s) for _, s, _ in parts),
                     "groups": groups, **big, **mean})
        print(f"  {len(groups)} programs: " + "; ".join(f"{len(g)} bodies in {s.legs}x{s.segments} (nv {c['nv']})"
                                                      for g, (_, s, c) in zip(groups, parts)), flush=True)
    return rows


def _cohort_table(rows: list[dict], lowered: bool, json_path: str | None, physics) -> int:
    ant = rows[0]
    print(f"device: {jax.devices()[0].device_kind}  jax {jax.__version__}  physics: {physics}")
    h = (f"{'model':<28} {'nv':>4} {'nu':>4} {'ncon':>5} {'nefc':>5} {'MFLOP':>8} {'MB':>7} {'hlo':>6} "
         f"{'FLOPs/Ant':>10} {'bytes/Ant':>10}")
    print(h)
    print("-" * len(h))
    for r in rows:
        print(f"{r['model']:<28} {r['nv']:>4} {r['nu']:>4} {r['ncon']:>5} {r['nefc']:>5} {r['flops'] / 1e6:>8.3f} "
              f"{r['bytes'] / 1e6:>7.3f} {r['hlo_instructions']:>6.0f} {r['flops'] / ant['flops']:>10.2f} "
              f"{r['bytes'] / ant['bytes']:>10.2f}")
    print("(one mjx.step of one env, XLA cost analysis" + (" of the HLO before XLA's passes" if lowered else "")
          + "; each its own: the mean over the bodies, sizes the largest)")
    if json_path:
        with open(json_path, "w") as f:
            json.dump({"lowered": lowered, "physics": str(physics), "rows": rows}, f, indent=1)
    return 0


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
    ap.add_argument("--cohort", choices=sorted(C.PRESETS), metavar="PRESET",
                    help="instead, price the preset's first cohort against the plain Ant (module docstring)")
    ap.add_argument("--each", action="store_true", help="with --cohort: also every body in its own template")
    ap.add_argument("--programs", type=int, nargs="+", metavar="K", default=[],
                    help="with --cohort: also the cohort split into K programs of similar bodies (greedy, by "
                         "template size), the mean over its bodies")
    ap.add_argument("--lowered", action="store_true",
                    help="with --cohort: the cost of the HLO before XLA's passes (no compile; quick comparisons)")
    ap.add_argument("--self-collision", action="store_true",
                    help="with --cohort: every row under Physics(self_collision=True) (segments collide with "
                         "everything; the default's segments touch only the floor)")
    args = ap.parse_args(argv)
    if (args.each or args.lowered or args.programs or args.self_collision) and not args.cohort:
        ap.error("--each, --programs, --lowered and --self-collision go with --cohort")
    if any(k < 1 for k in args.programs):
        ap.error("--programs: counts must be >= 1")
    if args.cohort:
        physics = dataclasses.replace(EnvConfig().physics, self_collision=args.self_collision)
        rows = (cohort_rows(args.cohort, args.each, args.lowered, physics)
                + program_rows(args.cohort, args.programs, args.lowered, physics))
        return _cohort_table(rows, args.lowered, args.json, physics)
    physics = EnvConfig().physics
    if args.population:
        rows = populations(args.population, args.generations, physics, args.time)
        rows.append({"model": "plain Ant (own MJCF)", **step_cost(em.compile_model(G.ant(), physics), args.time)})
        return _table(rows, physics, args.json)
    rows = []
    for cap in args.capacity:
        # any genome that fits gives the same padded structure; the Ant fits every template >= 4x2
        probe = G.ant() if cap.max_legs >= 4 and cap.max_segments >= 2 else G.examples()[0]
        rows.append({"model": f"template {cap.max_legs}x{cap.max_segments}",
                     **step_cost(em.compile_model(probe, physics, cap), args.time)})
    rows.append({"model": "plain Ant (own MJCF)", **step_cost(em.compile_model(G.ant(), physics), args.time)})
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
