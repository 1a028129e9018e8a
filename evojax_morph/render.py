"""MuJoCo pictures of a run's bodies: stills, and a video of a trained policy with its replay check.

The library side: :func:`body_image` / :func:`body_images` (stills at the start pose),
:func:`render_individual` (files: a still and a video, replay-checked) and :func:`animate`
(the same video as GIF bytes). The command renders one body of a run directory:

    python -m evojax_morph.render RUN_DIR [--generation G] [--individual I] [--out DIR]
                                  [--format gif|mp4] [--frames N] [--seed S] [--allow-mismatch]

Defaults: the last complete generation and its fittest individual (any role; NaN fitness
counts as -inf). The body is the genome's own MJCF (what ``ind_II.xml`` holds), stepped by
CPU MuJoCo through :class:`evojax_morph.cpu.CpuEnv` with the run's ``EnvConfig``
(rebuilt from config.json); the policy is the saved actor (flax ``apply``, deterministic,
masked by the genome's action mask), exactly as the batched evaluation applies it, fed the
observation in the layout of the template the generation trained in
(``gen_GGG/template.json``; a run from before fitted templates: the full capacity template).

Writes ``OUT/gen_GGG_ind_II.png`` (the body at its start pose) and ``OUT/gen_GGG_ind_II.gif``
(or ``.mp4``, which needs imageio-ffmpeg), OUT defaulting to ``RUN/renders``. Frames come
from the MJCF's ``track`` camera at 320x240, one every 2nd control step, at most 250. When
the episode ends early (the body fell: torso height outside ``env.healthy_z``, or the
simulation blew up), the command says why and when, and the video goes on to at least
``--min-seconds`` (2 s) with the body's physics continued past the end (the policy still
acting; the last frame held if the state is not finite); those frames have a red border.

It then compares the CPU replay with the batch (:class:`ReplayCheck`, which ``report`` and
the notebook show too): the mean return of the replayed episodes (the rendered one plus
more, as many as the run's ``td3.eval_episodes`` by default, reset noise from ``--seed``)
against the individual's latest evaluation in curves.csv, and prints

    replayed return R_cpu (CPU MuJoCo, mean of N episodes) vs batch evaluation R_batch (...); agree: yes|no (...)

with agree = ``|R_cpu - R_batch| <= max(0.1 |R_batch|, 10)``. Reset noise differs (numpy vs
JAX random numbers) and the batch steps the padded template, so only rough agreement is
expected. Exit status: 0 done; 1 when they disagree (one line on stderr with both returns),
unless ``--allow-mismatch`` (then 0, and the disagreement is still printed); 2 bad run dir /
generation / individual / option, an output directory that cannot be written, or no usable
OpenGL (one line on stderr; the request is checked before the OpenGL backend).

Headless OpenGL: MuJoCo reads ``MUJOCO_GL`` when it is first imported, so the backend is
chosen by an explicit call, :func:`setup_gl`, made by this command, ``report`` and the
functions here that render, before they import mujoco (importing this module does
nothing to the environment). When ``MUJOCO_GL`` is unset and there is no display it picks
``egl`` on a machine with an NVIDIA device and ``osmesa`` (``apt-get install libosmesa6``)
otherwise, and it checks that the backend's library loads, so a missing libOSMesa is one
line with the fix instead of PyOpenGL's traceback.
"""

from __future__ import annotations

import argparse
import ctypes
import importlib.util
import math
import os
import sys
import tempfile
from dataclasses import dataclass
from typing import Callable

import numpy as np

from evojax_morph import command
from evojax_morph import genome as G
from evojax_morph import rundir as R

DEFAULT_SIZE = (320, 240)
STILL_SIZE = (640, 480)
BODY_SIZE = (200, 150)  # stills of whole populations (body_image)
DEFAULT_FRAMES = 250
DEFAULT_EVERY = 2
MIN_SECONDS = 2.0  # a video of a body that fell still lasts this long (frames allowing)
CAMERA = "track"

# The library each headless backend's PyOpenGL platform loads, and the one-line fix.
GL_LIBRARIES = {"osmesa": "OSMesa", "egl": "EGL"}
GL_FIXES = {
    "osmesa": "MUJOCO_GL=osmesa needs libOSMesa: apt-get install libosmesa6 "
              "(or unset MUJOCO_GL / use MUJOCO_GL=egl on a GPU machine)",
    "egl": "MUJOCO_GL=egl needs libEGL: apt-get install libegl1 and a GPU driver "
           "(or use MUJOCO_GL=osmesa with libosmesa6 on a CPU machine)",
}


class RenderError(Exception):
    """A bad request or a rendering failure (one line)."""


# ---------------------------------------------------------------------------------------
# OpenGL backend (an explicit call; nothing happens on import)


def _loadable(name: str) -> bool:
    """Whether ``lib<name>`` loads the way PyOpenGL loads it on Linux (``libNAME.so``, then
    ``libNAME.so.9`` .. ``.so.0``; not ``find_library``, which ignores LD_LIBRARY_PATH)."""
    for filename in [f"lib{name}.so"] + [f"lib{name}.so.{i}" for i in range(9, -1, -1)]:
        try:
            ctypes.CDLL(filename)
            return True
        except OSError:
            continue
    return False


def _nvidia() -> bool:
    """Whether this machine has an NVIDIA device (whose driver brings a working EGL)."""
    return os.path.exists("/dev/nvidia0") or os.path.exists("/dev/nvidiactl")


def _default_gl() -> str | None:
    """egl with an NVIDIA device, else osmesa, else egl: the first whose library loads."""
    for backend in ("egl", "osmesa") if _nvidia() else ("osmesa", "egl"):
        if _loadable(GL_LIBRARIES[backend]):
            return backend
    return None


def check_gl(backend: str | None = None) -> None:
    """Raise RenderError (one line with the fix) if MuJoCo's ``backend`` (default: the
    ``MUJOCO_GL`` environment variable) cannot load its OpenGL library. Backends other than
    osmesa and egl (glfw, glx, disabled) are left to MuJoCo."""
    backend = (os.environ.get("MUJOCO_GL", "") if backend is None else backend).lower().strip()
    if backend not in GL_LIBRARIES:
        return
    platform = os.environ.get("PYOPENGL_PLATFORM", "").strip()
    if platform and platform.lower() != backend:
        raise RenderError(f"MUJOCO_GL={backend} needs PYOPENGL_PLATFORM={backend} or unset, got {platform!r}")
    if not _loadable(GL_LIBRARIES[backend]):
        raise RenderError(GL_FIXES[backend])


def setup_gl() -> str:
    """Choose MuJoCo's OpenGL backend and check that it loads; returns its name.

    Call before mujoco is first imported (MuJoCo reads ``MUJOCO_GL`` then): the CLIs and
    the api functions that render do. ``MUJOCO_GL`` set: kept. Unset with no display:
    ``egl`` with an NVIDIA device, else ``osmesa``, whichever's library loads (written to
    ``MUJOCO_GL``). With a display: MuJoCo's default (glfw). Raises RenderError (one line
    with the fix) when the backend's library is missing."""
    if "mujoco" not in sys.modules and not os.environ.get("MUJOCO_GL") and not os.environ.get("DISPLAY"):
        backend = _default_gl()
        if backend is None:
            raise RenderError("no headless OpenGL library: apt-get install libosmesa6 (then MUJOCO_GL=osmesa), "
                              "or MUJOCO_GL=egl on a GPU machine")
        os.environ["MUJOCO_GL"] = backend
    check_gl()
    return os.environ.get("MUJOCO_GL") or "glfw"


@dataclass(frozen=True)
class ReplayCheck:
    """The CPU replay of a saved policy against the batch's evaluation of it: the one rule
    and the one wording of the replay check, for ``render``, ``report`` and the notebook.

    ``cpu_returns``: the replayed episodes' returns (``render_individual``: as many as the
    run's ``td3.eval_episodes`` by default, reset noise from ``numpy.random.default_rng(seed)``);
    ``batch_return``: the individual's latest evaluation in curves.csv (None: none there).
    They agree when ``|R_cpu - R_batch| <= max(0.1 |R_batch|, 10)``."""

    cpu_returns: tuple[float, ...]
    batch_return: float | None
    batch_env_steps: float | None = None

    @property
    def cpu_return(self) -> float:
        """The mean over the replayed episodes."""
        return float(np.mean(self.cpu_returns))

    @property
    def allowed(self) -> float | None:
        return None if self.agree is None else tolerance(self.batch_return)

    @property
    def agree(self) -> bool | None:
        """None when there is no (finite) batch evaluation to compare with."""
        if self.batch_return is None or not np.isfinite(self.batch_return):
            return None
        return agrees(self.cpu_return, self.batch_return)

    def line(self) -> str:
        """``replayed return R_cpu (...) vs batch evaluation R_batch (...); agree: yes|no|n/a (...)``."""
        n = len(self.cpu_returns)
        replayed = f"replayed return {self.cpu_return:.1f} (CPU MuJoCo, {'mean of ' if n > 1 else ''}{n} " \
                   f"episode{'s' if n > 1 else ''})"
        if self.agree is None:
            return f"{replayed} vs batch evaluation n/a (none in curves.csv); agree: n/a"
        at = "" if self.batch_env_steps is None else f", at {self.batch_env_steps:,.0f} env steps"
        diff = abs(self.cpu_return - self.batch_return)
        verdict = (f"agree: yes (difference {diff:.1f}, within the {self.allowed:.1f} allowed)" if self.agree else
                   f"agree: no (difference {diff:.1f}, more than the {self.allowed:.1f} allowed)")
        return f"{replayed} vs batch evaluation {self.batch_return:.1f} (its latest{at}); {verdict}"

    def mismatch(self) -> str:
        """The disagreement in one line ('' when the returns agree or there is nothing to compare)."""
        if self.agree is not False:
            return ""
        return (f"the CPU replay's return {self.cpu_return:.1f} and the batch's evaluation return "
                f"{self.batch_return:.1f} disagree (difference {abs(self.cpu_return - self.batch_return):.1f}, "
                f"more than the {self.allowed:.1f} allowed)")


@dataclass(frozen=True)
class RenderResult:
    generation: int
    individual: int
    still: str
    video: str
    frames: int
    check: ReplayCheck  # the replay check of the replayed episodes (the rendered one first)
    episode_steps: int = 0  # control steps of the rendered episode
    ended: str | None = None  # why the rendered episode ended before its length (CpuWalker.termination)
    ended_at: float | None = None  # when, in seconds of simulated time
    after_end_frames: int = 0  # video frames past the end (red border)
    after_end_seconds: float = 0.0  # the simulated time they show

    # the check's numbers under the names this result had before ReplayCheck
    cpu_return = property(lambda self: self.check.cpu_return)
    cpu_returns = property(lambda self: self.check.cpu_returns)
    batch_return = property(lambda self: self.check.batch_return)
    batch_env_steps = property(lambda self: self.check.batch_env_steps)
    agree = property(lambda self: self.check.agree)

    def mismatch(self) -> str:
        return self.check.mismatch()

    def ending(self) -> str:
        """Why and when the rendered episode ended early, in one line ('' when it ran its length)."""
        if self.ended is None:
            return ""
        after = (f"; the video goes on {self.after_end_frames} frames ({self.after_end_seconds:.1f} s) past the end, "
                 "red border" if self.after_end_frames else "")
        return f"the episode ended at t = {self.ended_at:.2f} s (step {self.episode_steps}): {self.ended}{after}"


def tolerance(batch_return: float) -> float:
    """How far the CPU replay's return may be from the batch's: max(0.1 |R_batch|, 10)."""
    return max(0.1 * abs(batch_return), 10.0)


def agrees(cpu_return: float, batch_return: float) -> bool:
    """|R_cpu - R_batch| <= max(0.1 |R_batch|, 10)."""
    return bool(abs(cpu_return - batch_return) <= tolerance(batch_return))


def actor_template(td3_cfg, env_cfg, spec=None):
    """Shapes of one body's actor params (``jax.eval_shape`` of ``Actor.init``) in template
    ``spec`` (a ``template.TemplateSpec``; default the full template of ``env_cfg.capacity``)."""
    import jax
    import jax.numpy as jnp

    from evojax_morph.td3.networks import make_networks

    from evojax_morph import tasks
    from evojax_morph.tasks.base import layout

    spec = layout(env_cfg, spec)
    s = spec.slots
    nets = make_networks(td3_cfg, s)
    obs = jnp.zeros((1, tasks.get(env_cfg.task).observation_size(env_cfg, spec)), jnp.float32)
    return jax.eval_shape(lambda: nets.actor.init(jax.random.key(0), obs, jnp.ones((s,))))


def make_policy(params, mask: np.ndarray, td3_cfg, env_cfg, spec=None) -> Callable[[np.ndarray], np.ndarray]:
    """obs (obs,) -> action (slots,) numpy: the deterministic actor, run on the CPU; a
    non-finite action is replaced by 0 (as the batched evaluation does). ``spec``: the
    template (its slots are the actions; default the full template of ``env_cfg.capacity``)."""
    import jax

    from evojax_morph.tasks.base import layout
    from evojax_morph.td3.networks import make_networks

    nets = make_networks(td3_cfg, layout(env_cfg, spec).slots)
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


def still(walker, size: tuple[int, int]) -> np.ndarray:
    """(height, width, 3) uint8: the CPU twin's current state seen from the ``track`` camera."""
    r = _renderer(walker.model, *size)
    try:
        r.update_scene(walker.data, camera=CAMERA)
        return r.render().copy()
    finally:
        r.close()


def body_image(genome: G.Genome, env_cfg=None, size: tuple[int, int] = BODY_SIZE) -> np.ndarray:
    """A (height, width, 3) uint8 still of ``genome`` at its start pose (no reset noise),
    rendered by MuJoCo from the genome's own MJCF. ``env_cfg``: the run's EnvConfig (its
    physics; default EnvConfig())."""
    setup_gl()
    from evojax_morph.cpu import CpuEnv
    from evojax_morph.env_config import EnvConfig

    walker = CpuEnv(genome, env_cfg or EnvConfig())
    walker.reset(None)
    return still(walker, size)


def body_images(run_dir: str | os.PathLike, gen: int | None = None, size: tuple[int, int] = BODY_SIZE
                ) -> list[np.ndarray]:
    """Stills (:func:`body_image`) of every body of generation ``gen`` (default: the last),
    with the run's physics."""
    setup_gl()  # before env_config: it imports mujoco
    gen = R.last_generation(run_dir) if gen is None else gen
    env_cfg = R.env_config(R.read_config(run_dir))
    return [body_image(g, env_cfg, size) for g in R.load_generation(run_dir, gen).genomes]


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


def _mark_after_end(image: np.ndarray) -> np.ndarray:
    """A frame past the episode's end: the same picture with a red border."""
    image = image.copy()
    b = max(1, min(image.shape[:2]) // 40)
    red = np.array([220, 30, 30], image.dtype)[: image.shape[2]]
    image[:b], image[-b:], image[:, :b], image[:, -b:] = red, red, red, red
    return image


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
    min_seconds: float = MIN_SECONDS,
) -> RenderResult:
    """Render one individual (defaults: last generation, its fittest) and replay-check it.

    An episode that ends early is rendered on past its end to ``min_seconds`` of video (at
    most ``frames`` frames), see the module's docstring. Raises RunDirError for a bad run
    dir / generation / damaged files, RenderError for a bad individual, option, missing
    OpenGL library or rendering failure."""
    if fmt not in ("gif", "mp4"):
        raise RenderError(f"--format: must be gif or mp4, got {fmt!r}")
    if fmt == "mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise RenderError("--format mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); use --format gif")
    if frames < 1 or every < 1 or min(size) < 16:
        raise RenderError(f"--frames and --every must be >= 1 and the size >= 16x16, got {frames}, {every}, {size}")
    if not min_seconds >= 0:
        raise RenderError(f"--min-seconds: must be >= 0, got {min_seconds}")
    if episodes is not None and episodes < 1:
        raise RenderError(f"--episodes: must be >= 1, got {episodes}")
    # The request first (run directory, generation, individual, output), then the OpenGL
    # backend: a mistake in the request is what a user should hear about.
    run_dir = os.fspath(run_dir)
    config = R.read_config(run_dir)
    env_cfg, td3_cfg = R.env_config(config), R.td3_config(config)
    gen = R.last_generation(run_dir) if generation is None else generation
    g = R.load_generation(run_dir, gen)
    ind = g.best() if individual is None else individual
    if not 0 <= ind < g.size:
        raise RenderError(f"{R.gen_dir(run_dir, gen)}: no individual {ind} (individuals: 0..{g.size - 1})")
    genome = g.genomes[ind]
    G.validate(genome, env_cfg.capacity)
    spec = R.load_template(run_dir, gen)  # the layout the actor was trained with
    try:
        spec.check(genome)
    except G.GenomeError as e:
        raise R.RunDirError(f"{R.gen_dir(run_dir, gen)}: individual {ind} does not fit the generation's template: "
                            f"{e}") from None
    out_dir = out_dir or os.path.join(run_dir, "renders")
    try:
        command.check_output_dir(out_dir)
    except command.OutputError as e:
        raise RenderError(str(e)) from None
    setup_gl()  # a fraction of a second; the actor below needs JAX, seconds
    params = R.load_actor(run_dir, gen, ind, actor_template(td3_cfg, env_cfg, spec))
    import mujoco

    from evojax_morph.cpu import CpuEnv
    from evojax_morph.tasks.base import action_mask

    policy = make_policy(params, action_mask(genome, spec), td3_cfg, env_cfg, spec)

    replay_cfg = env_cfg  # the batch's evaluations last the env's episodes too
    walker = CpuEnv(genome, replay_cfg, spec)
    model = walker.model
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA) < 0:
        raise RenderError(f"the body's MJCF has no camera {CAMERA!r}")
    os.makedirs(out_dir, exist_ok=True)
    stem = os.path.join(out_dir, f"gen_{gen:03d}_{R.ind_name(ind)}")

    # The still: the start pose without reset noise.
    walker.reset(None)
    still_path = stem + ".png"
    _write_png(still_path, still(walker, STILL_SIZE))

    # The video: the first replayed episode, then (if it ended early) the body past its end.
    rng = np.random.default_rng(seed)
    renderer = _renderer(model, *size)
    images: list[np.ndarray] = []
    step = [0]

    def grab(d):
        renderer.update_scene(d, camera=CAMERA)
        images.append(renderer.render().copy())

    def on_step(m, d):
        step[0] += 1
        if step[0] % every == 0 and len(images) < frames:
            grab(d)

    min_frames = min(frames, math.ceil(min_seconds / (replay_cfg.dt * every) - 1e-9))
    try:
        returns = [walker.episode(policy, rng, render=on_step)]
        episode_steps = walker.steps
        ended = walker.termination()
        if not images:  # an episode shorter than `every` steps: show its end
            grab(walker.data)
        n_episode_frames = len(images)
        if ended is not None:
            obs = walker.obs()
            while len(images) < min_frames:
                if walker.blown_up():  # nothing left to simulate: hold the last frame
                    images.append(images[-1])
                    continue
                obs = walker.step(policy(obs))[0]
                step[0] += 1
                if step[0] % every == 0:
                    grab(walker.data)
            images[n_episode_frames:] = [_mark_after_end(im) for im in images[n_episode_frames:]]
    finally:
        renderer.close()
    n_episodes = td3_cfg.eval_episodes if episodes is None else episodes
    for _ in range(max(n_episodes, 1) - 1):
        returns.append(walker.episode(policy, rng))
    video_path = f"{stem}.{fmt}"
    _write_video(video_path, images, fps=1.0 / (replay_cfg.dt * every), fmt=fmt)

    batch_steps, batch_ret = g.latest_eval(ind) or (None, None)
    check = ReplayCheck(tuple(float(r) for r in returns), batch_ret, batch_steps)
    return RenderResult(gen, ind, still_path, video_path, len(images), check, episode_steps, ended,
                        None if ended is None else episode_steps * replay_cfg.dt,
                        len(images) - n_episode_frames if ended is not None else 0,
                        (len(images) - n_episode_frames) * every * replay_cfg.dt if ended is not None else 0.0)


@dataclass(frozen=True)
class Animation:
    """A rendered policy: GIF bytes and the replay check of :func:`render_individual`."""

    gif: bytes
    result: RenderResult


def animate(run_dir: str | os.PathLike, gen: int | None = None, ind: int | None = None, frames: int = 150,
            size: tuple[int, int] = DEFAULT_SIZE, every: int = DEFAULT_EVERY, seed: int = 0,
            episodes: int | None = None) -> Animation:
    """A GIF of one body's saved policy (default: the fittest of the last generation),
    through :func:`render_individual`, returned as bytes; nothing is left on disk. A body
    whose episode ends early is shown on past its end (``result.ending()`` says why).

    ``result.check`` is the same replay check as the render command's: the same episodes
    (``seed``; ``episodes`` default the run's ``td3.eval_episodes``), so the same numbers.
    (It once replayed one episode where ``render`` replayed the run's number: the two
    disagreed about the same body.)"""
    with tempfile.TemporaryDirectory() as d:
        res = render_individual(run_dir, gen, ind, out_dir=d, fmt="gif", frames=frames, seed=seed,
                                every=every, size=size, episodes=episodes)
        with open(res.video, "rb") as f:
            gif = f.read()
    return Animation(gif, res)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
        return w, h
    except ValueError:
        raise argparse.ArgumentTypeError(f"must look like 320x240, got {text!r}") from None


def main(argv: list[str] | None = None) -> int:
    p = command.Parser(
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
    p.add_argument("--min-seconds", type=float, default=MIN_SECONDS,
                   help=f"an episode that ends early is rendered on to this length (default {MIN_SECONDS:g})")
    p.add_argument("--allow-mismatch", action="store_true",
                   help="exit 0 even if the replay's return disagrees with the batch's (default: exit 1)")
    args = p.parse_args(argv)
    try:  # render_individual checks the request before it chooses the OpenGL backend
        res = render_individual(args.run_dir, args.generation, args.individual, args.out, args.format, args.frames,
                                args.seed, args.every, args.size, args.episodes, args.min_seconds)
    except (R.RunDirError, RenderError, G.GenomeError) as e:
        return command.fail(e)
    except OSError as e:  # the output was checked, yet a disk can fill or a folder vanish
        return command.fail(f"{e.filename or args.out}: cannot write: {e.strerror or e}", code=1)
    g = R.load_generation(args.run_dir, res.generation)
    genome = g.genomes[res.individual]
    print(f"generation {res.generation}, individual {res.individual} ({g.roles[res.individual]}, fitness "
          f"{g.fitness[res.individual]:.2f}): {len(genome.legs)} legs, {genome.num_segments} segments")
    print(f"wrote {res.still}")
    print(f"wrote {res.video} ({res.frames} frames)")
    if res.ended is not None:
        print(res.ending())
    print(res.check.line())
    if res.agree is not False:
        return 0
    if args.allow_mismatch:
        print(f"warning: {res.mismatch()} (allowed by --allow-mismatch)")
        return 0
    print(f"error: {res.mismatch()}; pass --allow-mismatch to accept", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
