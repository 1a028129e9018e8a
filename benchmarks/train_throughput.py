"""Training throughput: agent-steps/s of population TD3 on the MJX walking env, updates included.

    python benchmarks/train_throughput.py                      # CPU, tiny sizes
    python benchmarks/train_throughput.py --pop 1 10 64 256 --envs 1 16 --steps 200 --fast
    python benchmarks/train_throughput.py --bodies ant --pop 1 8 --rejax     # the Ant in its own template vs rejax

For every P bodies x E envs per body (faithful recipe: one update of batch 256 per env
step, 256-256 nets) it times a jitted, vmapped ``train_chunk`` of ``--steps`` vector steps
after a compile run, and prints agent-steps/s (= P * E * steps / wall), the time of one
sequential step (env step of the whole population + its updates) and the ratio against
``benchmarks/reference_td3.py`` (one body, CPU MuJoCo + PyTorch TD3) measured in the same
run. Compile time is reported separately. ``--fast`` adds the FastTD3-style recipe rows.
``--bodies ant`` times the Ant P times in its own fitted template (4 x 2 hinges, nv 14: the
Ant's own model, the physics Brax's Ant and rejax step too); ``--bodies mixed`` (default) the
seed's initial bodies in the 6 x 4 capacity template; ``--template`` overrides either.

``--rejax`` also times the peer ``benchmarks/rejax_td3.py`` (rejax TD3 on Brax's Ant, MJX,
same learner settings; needs ``pip install -e .[peer]``) for every P at the first E, and
adds its rows and an "x rejax" column: ours / rejax agent-steps/s at the same P and E.
``--rejax-steps`` sets the env steps per agent of each timed rejax call (default: the same
as one of our chunks, ``--steps`` x E).

Memory: "MiB/body" is device memory per body of one configuration. On a GPU
(``memory_stats``) it is the process's ``peak_bytes_in_use`` after the configuration minus
``bytes_in_use`` before it, if the peak rose during it (a peak cannot be reset, so an
earlier, larger configuration would hide it). Otherwise, and on CPU (no ``memory_stats``),
it is the compiled chunk's ``memory_analysis()``: arguments + outputs + temporaries -
aliased (donated) bytes; without donation (CPU) the state is counted in and out, so about
twice the replay. The JSON's ``mem_source`` says which ("peak" or "compiled"). "replay
MiB/b" is ``--buffer`` x ``td3.replay.bytes_per_transition``, the figure ``check_memory``
uses. The JSON also keeps the compiled figure as ``mib_body_compiled``.

``--json PATH`` writes the rows; ``--plot PATH.png`` plots agent-steps/s and the per-body
cost (ms per sequential step / P) against P, one line per recipe and E (log axes);
``--from-json PATH`` re-plots the rows of an earlier ``--json`` without measuring (e.g. a
GPU run's rows, plotted where matplotlib is installed). If a configuration fails (out of
device memory at the largest P, say), the rows measured before it are still printed, saved
and plotted, and the error is raised after.
"""

from __future__ import annotations

import argparse
import json
import sys

import jax

from evojax_morph import TD3Config

from common import measure_train, parse_preset, physics_label, train_env


def plot(rows: list[dict], path: str, ref: float | None, title: str) -> None:
    """agent-steps/s and ms per sequential step / P against P, one line per (recipe, E)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    for recipe, envs in sorted({(r["recipe"], r["envs"]) for r in rows}):
        rs = sorted((r for r in rows if (r["recipe"], r["envs"]) == (recipe, envs)), key=lambda r: r["pop"])
        pops = [r["pop"] for r in rs]
        left.plot(pops, [r["agent_steps_s"] for r in rs], "o-", label=f"{recipe} E={envs}")
        right.plot(pops, [r["seq_step_ms"] / r["pop"] for r in rs], "o-", label=f"{recipe} E={envs}")
    if ref:  # one body of the reference pipeline: ref steps/s, 1000 / ref ms per step
        left.axhline(ref, color="gray", ls="--", label="reference (1 body)")
        right.axhline(1e3 / ref, color="gray", ls="--", label="reference (1 body)")
    pops = sorted({r["pop"] for r in rows})
    for ax, ylabel in ((left, "agent-steps/s"), (right, "ms per sequential step / P")):
        ax.set(xscale="log", yscale="log", xlabel="P (bodies)", ylabel=ylabel)
        ax.set_xticks(pops, [str(p) for p in pops])  # the measured P, not powers of ten
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pop", type=int, nargs="+", default=[1, 4])
    p.add_argument("--envs", type=int, nargs="+", default=[1])
    p.add_argument("--steps", type=int, default=20, help="vector steps per timed chunk")
    p.add_argument("--bodies", choices=("mixed", "ant"), default="mixed",
                   help="a mixed population (the seed's initial bodies) or the Ant P times")
    p.add_argument("--physics", default="default", metavar="PRESET",
                   help="a preset of common.PRESETS (default, newton1, ...) or NAME=k=v,k=v: mjcf.Physics overrides")
    p.add_argument("--template", choices=("fit", "full"), default=None,
                   help="the template fitted to the bodies or the 6x4 capacity one (default: fit for the Ant, "
                        "full for mixed bodies)")
    p.add_argument("--buffer", type=int, default=100_000, help="replay size per body (memory only)")
    p.add_argument("--fast", action="store_true", help="also the fast recipe (TD3Config.fast)")
    p.add_argument("--reference-steps", type=int, default=500, help="0 skips the reference loop")
    p.add_argument("--reference-device", default="cuda" if jax.default_backend() == "gpu" else "cpu")
    p.add_argument("--rejax", action="store_true", help="also time the rejax peer (rejax_td3.py) at the first E")
    p.add_argument("--rejax-steps", type=int, default=None,
                   help="env steps per agent of a timed rejax call (default: --steps x E)")
    p.add_argument("--json", metavar="PATH", help="write the rows (and run metadata) as JSON")
    p.add_argument("--plot", metavar="PATH.png", help="plot throughput and per-body cost against P")
    p.add_argument("--from-json", metavar="PATH", help="only plot (--plot) the rows of an earlier --json")
    args = p.parse_args()
    if args.from_json:
        with open(args.from_json) as f:
            saved = json.load(f)
        plot(saved["rows"], args.plot or "scaling.png", saved["meta"]["reference_steps_s"], saved["meta"]["title"])
        return

    import mujoco

    if args.rejax:
        import rejax_td3  # imported up front so a missing optional extra fails before any compile

    print(f"device: {jax.devices()[0].device_kind} | jax {jax.__version__} | mujoco {mujoco.__version__}")
    env = train_env(args.bodies, args.template, args.pop, parse_preset(args.physics)[1])
    print(f"bodies: {args.bodies}, template {env.spec} (nv {env.layout.nv}, observation {env.observation_size}, "
          f"action {env.action_size}), physics {physics_label(env.cfg.physics)}")
    rows = []
    peer = {}  # P -> rejax row, at E = args.envs[0]
    failed = None
    try:
        for E in args.envs:
            cfg = TD3Config(warmup_steps=0, num_envs=E, buffer_size=args.buffer)
            for P in args.pop:
                rows.append(("faithful", measure_train(env, cfg, P, args.steps, args.bodies)))
                print(rows[-1], flush=True)
                if args.rejax and E == args.envs[0]:
                    # right after ours, so a run cut short by a timeout still has whole pairs
                    peer[P] = rejax_td3.measure(P, args.rejax_steps or args.steps * E, E, args.buffer)
                    rows.append(("rejax", {**peer[P], "pop": P}))
                    print(rows[-1], flush=True)
        if args.fast:
            cfg = TD3Config.fast(warmup_steps=0, buffer_size=args.buffer)
            for P in args.pop:
                rows.append(("fast", measure_train(env, cfg, P, args.steps, args.bodies)))
                print(rows[-1], flush=True)
    except Exception as e:  # noqa: BLE001 - e.g. out of memory at the largest P: keep the rows measured
        failed = e
        print(f"stopped: {type(e).__name__}: {' '.join(str(e).split())[:400]}", flush=True)

    ref = None
    if args.reference_steps:
        import reference_td3

        ref = reference_td3.measure_steps_per_s(args.reference_steps, args.reference_device)

    print()
    print(f"{'recipe':9} {'P':>5} {'E':>4} {'batch':>6} {'upd/vs':>6} {'compile s':>10} {'seq step ms':>12} "
          f"{'agent-steps/s':>14} {'agent-upd/s':>12} {'x reference':>12} {'x rejax':>8} {'MiB/body':>9} "
          f"{'replay MiB/b':>12}")
    for recipe, r in rows:
        ratio = f"{r['agent_steps_s'] / ref:12.1f}" if ref else f"{'-':>12}"
        print(f"{recipe:9} {r['pop']:5d} {r['envs']:4d} {r['batch']:6d} {r['updates/vstep']:6d} {r['compile_s']:10.1f} "
              f"{r['seq_step_ms']:12.2f} {r['agent_steps_s']:14.0f} {r['agent_updates_s']:12.0f} {ratio} "
              f"{_rejax_ratio(recipe, r, peer)} {_cell(r, 'mib_body', 9)} {_cell(r, 'replay_mib_body', 12)}")
    if ref:
        print(f"reference loop (reference_td3.py, torch on {args.reference_device}): {ref:.1f} steps/s")
    if peer:
        steps = next(iter(peer.values()))["steps_per_call"]
        print(f"rejax: rejax_td3.py, Brax Ant on MJX, {steps} env steps per agent per timed call; "
              f"x rejax = ours / rejax agent-steps/s at the same P and E")
    sources = sorted({r["mem_source"] for _, r in rows if "mem_source" in r})
    print(f"MiB/body: device memory per body ({' / '.join(sources)}: see the module docstring); "
          f"replay MiB/b: --buffer {args.buffer:,} x bytes_per_transition (td3/replay.py)")

    title = (f"{jax.devices()[0].device_kind}, jax {jax.__version__}: {args.bodies} bodies in {env.spec}, "
             f"{physics_label(env.cfg.physics)}, "
             f"{args.steps} vector steps per chunk, "
             f"replay {args.buffer:,}")
    if args.json:
        meta = {"device": jax.devices()[0].device_kind, "jax": jax.__version__, "mujoco": mujoco.__version__,
                "argv": sys.argv[1:], "reference_steps_s": ref, "reference_device": args.reference_device,
                "title": title}
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "rows": [{"recipe": recipe, **r} for recipe, r in rows]}, f, indent=1)
        print(f"wrote {args.json}")
    if args.plot:
        try:
            plot([{"recipe": recipe, **r} for recipe, r in rows], args.plot, ref, title)
            print(f"wrote {args.plot}")
        except ImportError as e:  # a bare GPU image: the JSON has the rows, re-plot with --from-json
            print(f"plot skipped: {e}")
    if failed is not None:
        raise failed


def _cell(r: dict, key: str, width: int) -> str:
    return f"{r[key]:{width}.1f}" if key in r else f"{'-':>{width}}"


def _rejax_ratio(recipe: str, r: dict, peer: dict) -> str:
    """Our agent-steps/s over rejax's at the same P and E (faithful rows only), as a cell."""
    other = peer.get(r["pop"])
    if recipe != "faithful" or other is None or other["envs"] != r["envs"]:
        return f"{'-':>8}"
    return f"{r['agent_steps_s'] / other['agent_steps_s']:8.2f}"


if __name__ == "__main__":
    main()
