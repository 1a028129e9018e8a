"""Render a trained body of a run directory: a still and a video of its policy walking.

    python -m evojax_morph.render RUN_DIR [--generation G] [--individual I] [--out DIR]
                                  [--format gif|mp4] [--frames N] [--seed S]

Defaults: the last complete generation and its fittest individual (any role; NaN fitness
counts as -inf). The body is the genome's own MJCF (what ``ind_II.xml`` holds), stepped by
CPU MuJoCo through :class:`evojax_morph.cpu.CpuWalker` with the run's ``EnvConfig``
(rebuilt from config.json); the policy is the saved actor (flax ``apply``, deterministic,
masked by the genome's action mask), exactly as the batched evaluation applies it.

Writes ``OUT/gen_GGG_ind_II.png`` (the body at its start pose) and ``OUT/gen_GGG_ind_II.gif``
(or ``.mp4``, which needs imageio-ffmpeg), OUT defaulting to ``RUN/renders``. Frames come
from the MJCF's ``track`` camera at 320x240, one every 2nd control step, at most 250.

It then compares the CPU replay with the batch: the mean return of the replayed episodes
(the rendered one plus more, as many as the run's ``td3.eval_episodes`` by default) against
the individual's latest evaluation in curves.csv, and prints

    replayed return R_cpu vs batch eval return R_batch (...) — agree: yes|no

with agree = ``|R_cpu - R_batch| <= max(0.1 |R_batch|, 10)``. Reset noise differs (numpy vs
JAX random numbers) and the batch steps the padded template, so only rough agreement is
expected. Exit status: 0 done, 2 bad run dir / generation / individual / option (one line
on stderr), 1 with ``--require-agree`` when they disagree.

Headless: MuJoCo's GL backend is chosen by ``MUJOCO_GL`` before mujoco is imported; when it
is unset and there is no display, this module picks ``egl`` on a machine with an NVIDIA
device and ``osmesa`` (``apt-get install libosmesa6``) otherwise.
"""

from __future__ import annotations

import os
import sys


def _default_gl() -> str:
    import ctypes.util

    if os.path.exists("/dev/nvidia0") or os.path.exists("/dev/nvidiactl"):
        return "egl"
    return "osmesa" if ctypes.util.find_library("OSMesa") else "egl"


if "mujoco" not in sys.modules and not os.environ.get("MUJOCO_GL") and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = _default_gl()

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import importlib.util  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import Callable  # noqa: E402

import numpy as np  # noqa: E402

from evojax_morph import genome as G  # noqa: E402
from evojax_morph import rundir as R  # noqa: E402

DEFAULT_SIZE = (320, 240)
STILL_SIZE = (640, 480)
DEFAULT_FRAMES = 250
DEFAULT_EVERY = 2
CAMERA = "track"


class RenderError(Exception):
    """A bad request or a rendering failure (one line)."""


@dataclass(frozen=True)
class RenderResult:
    generation: int
    individual: int
    still: str
    video: str
    frames: int
    cpu_return: float  # mean over the replayed episodes
    cpu_returns: tuple[float, ...]
    batch_return: float | None  # the individual's latest eval in curves.csv
    batch_env_steps: float | None
    agree: bool | None  # None when there is no batch eval to compare with


def agrees(cpu_return: float, batch_return: float) -> bool:
    """|R_cpu - R_batch| <= max(0.1 |R_batch|, 10)."""
    return bool(abs(cpu_return - batch_return) <= max(0.1 * abs(batch_return), 10.0))


def action_mask(genome: G.Genome, capacity: G.Capacity) -> np.ndarray:
    """(slots,) 1.0 at slot i * max_segments + j for every segment j of leg i."""
    m = np.zeros(capacity.slots, np.float32)
    for i, leg in enumerate(genome.legs):
        m[i * capacity.max_segments : i * capacity.max_segments + len(leg.segments)] = 1.0
    return m


def obs_size(env_cfg) -> int:
    """The batched env's observation size (``WalkEnv.observation_size``)."""
    s = env_cfg.capacity.slots
    return 11 + 9 * s + (6 * (1 + s) if env_cfg.contact_forces else 0)


def actor_template(td3_cfg, env_cfg):
    """Shapes of one body's actor params (``jax.eval_shape`` of ``Actor.init``)."""
    import jax
    import jax.numpy as jnp

    from evojax_morph.td3.networks import make_networks

    s = env_cfg.capacity.slots
    nets = make_networks(td3_cfg, s)
    return jax.eval_shape(
        lambda: nets.actor.init(jax.random.key(0), jnp.zeros((1, obs_size(env_cfg)), jnp.float32), jnp.ones((s,)))
    )


def make_policy(params, mask: np.ndarray, td3_cfg, env_cfg) -> Callable[[np.ndarray], np.ndarray]:
    """obs (obs,) -> action (slots,) numpy: the deterministic actor, run on the CPU; a
    non-finite action is replaced by 0 (as the batched evaluation does)."""
    import jax

    from evojax_morph.td3.networks import make_networks

    nets = make_networks(td3_cfg, env_cfg.capacity.slots)
    cpu = jax.devices("cpu")[0]
    params = jax.device_put(params, cpu)
    mask = jax.device_put(np.asarray(mask, np.float32), cpu)
    apply = jax.jit(lambda p, m, o: nets.actor.apply(p, o, m))

    def policy(obs: np.ndarray) -> np.ndarray:
        a = np.asarray(apply(params, mask, jax.device_put(np.asarray(obs, np.float32), cpu)))
        return np.where(np.isfinite(a), a, 0.0)

    return policy


def _renderer(model, width: int, height: int):
    import mujoco

    g = model.vis.global_
    g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as e:  # GL context failures come as many exception types
        backend = os.environ.get("MUJOCO_GL", "glfw")
        msg = " ".join(str(e).split()) or type(e).__name__
        raise RenderError(
            f"cannot create a MuJoCo renderer with MUJOCO_GL={backend}: {msg} "
            "(headless: MUJOCO_GL=egl on a GPU machine, MUJOCO_GL=osmesa with libosmesa6 elsewhere)"
        ) from None


def _write_video(path: str, frames: list[np.ndarray], fps: float, fmt: str) -> None:
    d, name = os.path.split(path)
    tmp = os.path.join(d, f".{name}.tmp{os.getpid()}.{fmt}")
    try:
        if fmt == "gif":
            import imageio.v3 as iio

            iio.imwrite(tmp, np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)
        else:
            import imageio.v2 as iio2

            with iio2.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", macro_block_size=8) as w:
                for f in frames:
                    w.append_data(f)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _write_png(path: str, image: np.ndarray) -> None:
    import imageio.v3 as iio

    d, name = os.path.split(path)
    tmp = os.path.join(d, f".{name}.tmp{os.getpid()}.png")
    try:
        iio.imwrite(tmp, image, extension=".png")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def render_individual(
    run_dir: str | os.PathLike,
    generation: int | None = None,
    individual: int | None = None,
    out_dir: str | None = None,
    fmt: str = "gif",
    frames: int = DEFAULT_FRAMES,
    seed: int = 0,
    every: int = DEFAULT_EVERY,
    size: tuple[int, int] = DEFAULT_SIZE,
    episodes: int | None = None,
) -> RenderResult:
    """Render one individual (defaults: last generation, its fittest) and replay-check it.

    Raises RunDirError for a bad run dir / generation / damaged files, RenderError for a
    bad individual, option or rendering failure."""
    import mujoco

    from evojax_morph.cpu import CpuWalker

    run_dir = os.fspath(run_dir)
    if fmt not in ("gif", "mp4"):
        raise RenderError(f"--format: must be gif or mp4, got {fmt!r}")
    if fmt == "mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise RenderError("--format mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); use --format gif")
    if frames < 1 or every < 1 or min(size) < 16:
        raise RenderError(f"--frames and --every must be >= 1 and the size >= 16x16, got {frames}, {every}, {size}")
    config = R.read_config(run_dir)
    env_cfg, td3_cfg = R.env_config(config), R.td3_config(config)
    gen = R.last_generation(run_dir) if generation is None else generation
    g = R.load_generation(run_dir, gen)
    ind = g.best() if individual is None else individual
    if not 0 <= ind < g.size:
        raise RenderError(f"{R.gen_dir(run_dir, gen)}: no individual {ind} (individuals: 0..{g.size - 1})")
    genome = g.genomes[ind]
    G.validate(genome, env_cfg.capacity)
    params = R.load_actor(run_dir, gen, ind, actor_template(td3_cfg, env_cfg))
    policy = make_policy(params, action_mask(genome, env_cfg.capacity), td3_cfg, env_cfg)

    replay_cfg = dataclasses.replace(env_cfg, episode_length=min(env_cfg.episode_length, td3_cfg.episode_length))
    walker = CpuWalker(genome, replay_cfg)
    model = walker.model
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA) < 0:
        raise RenderError(f"the body's MJCF has no camera {CAMERA!r}")
    out_dir = out_dir or os.path.join(run_dir, "renders")
    os.makedirs(out_dir, exist_ok=True)
    stem = os.path.join(out_dir, f"gen_{gen:03d}_{R.ind_name(ind)}")

    # The still: the start pose without reset noise.
    walker.reset(None)
    still_r = _renderer(model, *STILL_SIZE)
    try:
        still_r.update_scene(walker.data, camera=CAMERA)
        still = still_r.render().copy()
    finally:
        still_r.close()
    still_path = stem + ".png"
    _write_png(still_path, still)

    # The video: the first replayed episode.
    rng = np.random.default_rng(seed)
    renderer = _renderer(model, *size)
    images: list[np.ndarray] = []
    step = [0]

    def grab(m, d):
        renderer.update_scene(d, camera=CAMERA)
        images.append(renderer.render().copy())

    def on_step(m, d):
        step[0] += 1
        if step[0] % every == 0 and len(images) < frames:
            grab(m, d)

    try:
        returns = [walker.episode(policy, rng, render=on_step)]
    finally:
        renderer.close()
    n_episodes = td3_cfg.eval_episodes if episodes is None else episodes
    for _ in range(max(n_episodes, 1) - 1):
        returns.append(walker.episode(policy, rng))
    if not images:  # an episode shorter than `every` steps: show its end
        renderer = _renderer(model, *size)
        try:
            grab(model, walker.data)
        finally:
            renderer.close()
    video_path = f"{stem}.{fmt}"
    _write_video(video_path, images, fps=1.0 / (replay_cfg.dt * every), fmt=fmt)

    latest = g.latest_eval(ind)
    cpu_ret = float(np.mean(returns))
    batch_steps, batch_ret = latest if latest is not None else (None, None)
    agree = agrees(cpu_ret, batch_ret) if batch_ret is not None and np.isfinite(batch_ret) else None
    return RenderResult(gen, ind, still_path, video_path, len(images), cpu_ret, tuple(returns), batch_ret,
                        batch_steps, agree)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
        return w, h
    except ValueError:
        raise argparse.ArgumentTypeError(f"must look like 320x240, got {text!r}") from None


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m evojax_morph.render",
        description="Render a run's trained body (PNG still + GIF/MP4 of its policy) and check the CPU replay.",
    )
    p.add_argument("run_dir")
    p.add_argument("--generation", type=int, help="default: the last complete generation")
    p.add_argument("--individual", type=int, help="default: the generation's fittest")
    p.add_argument("--out", help="output directory (default: RUN_DIR/renders)")
    p.add_argument("--format", choices=("gif", "mp4"), default="gif")
    p.add_argument("--frames", type=int, default=DEFAULT_FRAMES, help=f"most frames (default {DEFAULT_FRAMES})")
    p.add_argument("--every", type=int, default=DEFAULT_EVERY, help="a frame every N control steps (default 2)")
    p.add_argument("--size", type=_size, default=DEFAULT_SIZE, help="video WIDTHxHEIGHT (default 320x240)")
    p.add_argument("--seed", type=int, default=0, help="reset-noise seed of the replay (default 0)")
    p.add_argument("--episodes", type=int, help="episodes replayed for the return (default: td3.eval_episodes)")
    p.add_argument("--require-agree", action="store_true", help="exit 1 if the replay disagrees with the batch")
    args = p.parse_args(argv)
    try:
        res = render_individual(args.run_dir, args.generation, args.individual, args.out, args.format, args.frames,
                                args.seed, args.every, args.size, args.episodes)
    except (R.RunDirError, RenderError, G.GenomeError) as e:
        print(f"error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    g = R.load_generation(args.run_dir, res.generation)
    genome = g.genomes[res.individual]
    print(f"generation {res.generation}, individual {res.individual} ({g.roles[res.individual]}, fitness "
          f"{g.fitness[res.individual]:.2f}): {len(genome.legs)} legs, {genome.num_segments} segments")
    print(f"wrote {res.still}")
    print(f"wrote {res.video} ({res.frames} frames)")
    n = len(res.cpu_returns)
    n = f"{n} episodes" if n > 1 else "1 episode"
    cpu = f"{res.cpu_return:.2f}"
    if res.agree is None:
        print(f"replayed return {cpu} (CPU MuJoCo, mean of {n}) vs batch eval return n/a "
              "(no evaluation in curves.csv) — agree: n/a")
        return 0
    print(f"replayed return {cpu} vs batch eval return {res.batch_return:.2f} (CPU MuJoCo: mean of {n}; "
          f"batch: latest eval, at {res.batch_env_steps:.0f} env steps) — agree: "
          f"{'yes' if res.agree else 'no'}")
    return 1 if args.require_agree and not res.agree else 0


if __name__ == "__main__":
    sys.exit(main())
