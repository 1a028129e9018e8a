"""Whether Warp's FFI callbacks leave their wp.Stream behind, and whether a garbage collection inside a
later callback then fails its graph capture with "Warp error: unknown stream" (a resumed Warp generation
failed so on 2026-12-25: benchmarks/gpu_results/2026-12-25-h100/gen0_warp/gen0-call2.txt).

    python benchmarks/warp_streams.py --mode MODE [--bodies 2 --envs 4]

Two Ants under env.physics.impl warp, the env's reset and two steps jitted, Python's collector off. After
the first step it counts what the callbacks left alive: their frames (Warp 1.18's ``wp.func`` keeps its
callers' frames in a reference cycle; mujoco_warp defines functions inside the callback on a kernel's first
use) and, on CUDA, the wp.Stream wrappers of XLA's stream among them. Then Warp's captured graphs are
dropped and the second step runs, each call capturing again (a registration of XLA's stream, then
``capture_begin``):

* ``--mode inside``: a collection runs inside each capturing callback, between the registration and
  the capture (what an automatic collection can do at any time). If a wrapper was left, freeing it
  unregisters the stream: on a GPU the step fails with "unknown stream" (the failure, reproduced).
* ``--mode between``: one collection before the second step, where no callback runs (what
  ``mjx_warp.PausedGc`` does between programs): the step runs.

No persistent compilation cache is needed (run it with JAX_ENABLE_COMPILATION_CACHE=false: a failure then
is not the cache's). On a CPU, Warp runs without streams or captures: the counts of frames still say
whether callbacks leave them; neither mode can fail.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import sys
import time
import types

import jax
import numpy as np

import evojax_morph as em


def _patch_collect_inside(ffi) -> None:
    """Every callback that builds its arguments (after registering XLA's stream, before capturing) collects."""
    build = ffi.FfiCallable._build_arg_list

    def building_then_collecting(self, *args):
        out = build(self, *args)
        gc.collect()
        return out

    ffi.FfiCallable._build_arg_list = building_then_collecting


def _left_alive(ffi, wp) -> tuple[int, int]:
    """(FFI callback frames alive, wp.Stream wrappers of streams not Warp's own), read where no callback
    runs: every such frame has returned."""
    code = ffi.FfiCallable.ffi_callback.__code__
    objects = gc.get_objects()
    frames = sum(isinstance(o, types.FrameType) and o.f_code is code for o in objects)
    streams = sum(isinstance(o, wp.Stream) and not o.owner and bool(o.cuda_stream) for o in objects)
    return frames, streams


def _steps(bodies: int, envs: int):
    """(first(), second()): the env's reset and a first step, then a second step from its state."""
    cfg = em.EnvConfig(episode_length=50)
    env = em.MorphEnv(dataclasses.replace(cfg, physics=dataclasses.replace(cfg.physics, impl="warp")))
    batch = env.bodies([em.ant()] * bodies)
    keys = jax.random.split(jax.random.key(0), bodies * envs).reshape(bodies, envs)
    reset, step = jax.jit(env.vmap_reset), jax.jit(env.vmap_step)
    action = np.zeros((bodies, envs, env.action_size), np.float32)
    held = {}

    def first():
        held["state"] = jax.block_until_ready(step(batch, reset(batch, keys), action))

    def second():
        return jax.block_until_ready(step(batch, held["state"], action + 0.1))

    return first, second


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--mode", choices=("inside", "between"), required=True)
    p.add_argument("--bodies", type=int, default=2)
    p.add_argument("--envs", type=int, default=4)
    args = p.parse_args(argv)
    import warp as wp
    from warp._src.jax import ffi

    print(f"warp {wp.__version__}, jax {jax.__version__} on {jax.default_backend()}", flush=True)
    gc.disable()
    first, second = _steps(args.bodies, args.envs)
    t0 = time.time()
    first()
    frames, streams = _left_alive(ffi, wp)
    print(f"after the first step ({time.time() - t0:.0f} s): {frames} callback frames left alive, "
          f"{streams} of them holding a wp.Stream of XLA's", flush=True)
    # the second step's buffers may land where the first's did (XLA reuses its temporaries): drop the
    # captured graphs so that every call captures again, a registration and a capture_begin each
    ffi.clear_jax_callable_graph_cache()
    if args.mode == "inside":
        _patch_collect_inside(ffi)
    else:
        gc.collect()
        print("collected between the programs: %d frames, %d streams left" % _left_alive(ffi, wp), flush=True)
    try:
        second()
    except Exception as e:  # noqa: BLE001 - the failure is what this measures
        print(f"second step ({args.mode}): FAILED: {str(e).splitlines()[0][:300]}", flush=True)
        return 1
    print(f"second step ({args.mode}): ran", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
