"""Training throughput: agent-steps/s of population TD3 on the MJX walking env, updates included.

    python benchmarks/train_throughput.py                      # CPU, tiny sizes
    python benchmarks/train_throughput.py --pop 1 10 64 256 --envs 1 16 --steps 200 --fast

For every P bodies x E envs per body (faithful recipe: one update of batch 256 per env
step, 256-256 nets) it times a jitted, vmapped ``train_chunk`` of ``--steps`` vector steps
after a compile run, and prints agent-steps/s (= P * E * steps / wall), the time of one
sequential step (env step of the whole population + its updates) and the ratio against
``benchmarks/reference_td3.py`` (one body, CPU MuJoCo + PyTorch TD3) measured in the same
run. Compile time is reported separately. ``--fast`` adds the FastTD3-style recipe rows.

``--rejax`` also times the peer ``benchmarks/rejax_td3.py`` (rejax TD3 on Brax's Ant, MJX,
same learner settings; needs ``pip install -e .[peer]``) for every P at the first E, and
adds its rows and an "x rejax" column: ours / rejax agent-steps/s at the same P and E.
``--rejax-steps`` sets the env steps per agent of each timed rejax call (default: the same
as one of our chunks, ``--steps`` x E).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import numpy as np  # noqa: E402

from evojax_morph import evolve  # noqa: E402
from evojax_morph import genome as G  # noqa: E402
from evojax_morph.env import EnvConfig, WalkEnv  # noqa: E402
from evojax_morph.td3 import TD3Config, init, state_axes, train_chunk  # noqa: E402


def population(n: int) -> list[G.Genome]:
    out, seed = [], 0
    while len(out) < n:
        out += evolve.init_population(np.random.default_rng(seed), evolve.EvolveConfig())
        seed += 1
    return out[:n]


def measure(env, cfg: TD3Config, pop: int, steps: int) -> dict:
    bodies = env.bodies(population(pop))
    axes = state_axes()
    init_fn = jax.jit(jax.vmap(lambda k, b: init(k, env, b, cfg), out_axes=axes))
    chunk = jax.jit(
        jax.vmap(lambda s, b: train_chunk(s, b, env, cfg, steps), in_axes=(axes, 0), out_axes=(axes, 0)),
        donate_argnums=(0,) if jax.default_backend() != "cpu" else (),
    )
    t = time.perf_counter()
    state = init_fn(jax.random.split(jax.random.key(0), pop), bodies)
    state, _ = chunk(state, bodies)
    jax.block_until_ready(state)
    compile_s = time.perf_counter() - t
    walls = []
    for _ in range(2):
        t = time.perf_counter()
        state, m = chunk(state, bodies)
        jax.block_until_ready(state)
        walls.append(time.perf_counter() - t)
    wall = min(walls)
    return {
        "pop": pop, "envs": cfg.num_envs, "batch": cfg.batch_size, "updates/vstep": cfg.updates_per_vector_step,
        "compile_s": compile_s, "seq_step_ms": 1e3 * wall / steps,
        "agent_steps_s": pop * cfg.num_envs * steps / wall,
        "agent_updates_s": pop * cfg.updates_per_vector_step * steps / wall,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pop", type=int, nargs="+", default=[1, 4])
    p.add_argument("--envs", type=int, nargs="+", default=[1])
    p.add_argument("--steps", type=int, default=20, help="vector steps per timed chunk")
    p.add_argument("--buffer", type=int, default=100_000, help="replay size per body (memory only)")
    p.add_argument("--fast", action="store_true", help="also the fast recipe (TD3Config.fast)")
    p.add_argument("--reference-steps", type=int, default=500, help="0 skips the reference loop")
    p.add_argument("--reference-device", default="cuda" if jax.default_backend() == "gpu" else "cpu")
    p.add_argument("--rejax", action="store_true", help="also time the rejax peer (rejax_td3.py) at the first E")
    p.add_argument("--rejax-steps", type=int, default=None,
                   help="env steps per agent of a timed rejax call (default: --steps x E)")
    args = p.parse_args()

    import mujoco

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    if args.rejax:
        import rejax_td3  # imported up front so a missing optional extra fails before any compile

    print(f"device: {jax.devices()[0].device_kind} | jax {jax.__version__} | mujoco {mujoco.__version__}")
    env = WalkEnv(EnvConfig())
    rows = []
    peer = {}  # P -> rejax row, at E = args.envs[0]
    for E in args.envs:
        cfg = TD3Config(warmup_steps=0, num_envs=E, buffer_size=args.buffer)
        for P in args.pop:
            rows.append(("faithful", measure(env, cfg, P, args.steps)))
            print(rows[-1], flush=True)
            if args.rejax and E == args.envs[0]:
                # right after ours, so a run cut short by a timeout still has whole pairs
                peer[P] = rejax_td3.measure(P, args.rejax_steps or args.steps * E, E, args.buffer)
                rows.append(("rejax", {**peer[P], "pop": P}))
                print(rows[-1], flush=True)
    if args.fast:
        cfg = TD3Config.fast(warmup_steps=0, buffer_size=args.buffer)
        for P in args.pop:
            rows.append(("fast", measure(env, cfg, P, args.steps)))
            print(rows[-1], flush=True)

    ref = None
    if args.reference_steps:
        import reference_td3

        ref = reference_td3.measure_steps_per_s(args.reference_steps, args.reference_device)

    print()
    print(f"{'recipe':9} {'P':>5} {'E':>4} {'batch':>6} {'upd/vs':>6} {'compile s':>10} {'seq step ms':>12} "
          f"{'agent-steps/s':>14} {'agent-upd/s':>12} {'x reference':>12} {'x rejax':>8}")
    for recipe, r in rows:
        ratio = f"{r['agent_steps_s'] / ref:12.1f}" if ref else f"{'-':>12}"
        print(f"{recipe:9} {r['pop']:5d} {r['envs']:4d} {r['batch']:6d} {r['updates/vstep']:6d} {r['compile_s']:10.1f} "
              f"{r['seq_step_ms']:12.2f} {r['agent_steps_s']:14.0f} {r['agent_updates_s']:12.0f} {ratio} "
              f"{_rejax_ratio(recipe, r, peer)}")
    if ref:
        print(f"reference loop (reference_td3.py, torch on {args.reference_device}): {ref:.1f} steps/s")
    if peer:
        steps = next(iter(peer.values()))["steps_per_call"]
        print(f"rejax: rejax_td3.py, Brax Ant on MJX, {steps} env steps per agent per timed call; "
              f"x rejax = ours / rejax agent-steps/s at the same P and E")


def _rejax_ratio(recipe: str, r: dict, peer: dict) -> str:
    """Our agent-steps/s over rejax's at the same P and E (faithful rows only), as a cell."""
    other = peer.get(r["pop"])
    if recipe != "faithful" or other is None or other["envs"] != r["envs"]:
        return f"{'-':>8}"
    return f"{r['agent_steps_s'] / other['agent_steps_s']:8.2f}"


if __name__ == "__main__":
    main()
