"""MuJoCo pictures of a run's bodies: stills, and a video of a trained policy with its replay check.

The library side: :func:`body_image` / :func:`body_images` (stills at the start pose),
:func:`render_individual` (files: a still and a video, replay-checked) and :func:`animate`
(the same video as GIF bytes). The command renders one body of a run directory:

    python -m evojax_morph.render RUN_DIR [--generation G] [--individual I] [--out DIR]
                                  [--format gif|mp4] [--frames N] [--seed S] [--allow-mismatch]

Defaults: the last complete generation and its fittest individual (any role; NaN fitness
counts as -inf). The body is the genome's own MJCF (what ``ind_II.xml`` holds), stepped by
CPU MuJoCo through :class:`evojax_morph.sim.cpu.CpuEnv` with the run's ``EnvConfig``
(rebuilt from config.json); the policy is the saved actor (flax ``apply``, deterministic,
masked by the genome's action mask; with ``td3.obs_norm`` through the observation statistics
saved beside it), exactly as the batched evaluation applies it, fed the
observation in the layout of the template the generation trained in
(``gen_GGG/template.json``; a run from before fitted templates: the full capacity template).

Writes ``OUT/gen_GGG_ind_II.png`` (the body at its start pose) and ``OUT/gen_GGG_ind_II.gif``
(or ``.mp4``, which needs imageio-ffmpeg), OUT defaulting to ``RUN/renders``. Frames come
from the MJCF's ``track`` camera at 320x240, one every 2nd control step, at most 250. When
the episode ends early (the body fell: torso height outside ``env.healthy_z``, or the
simulation blew up), the command says why and when, and the video goes on to at least
``--min-seconds`` (2 s) with the body's physics continued past the end (the policy still
acting; the last frame held if the state is not finite); those frames have a red border.

It then checks the replay against the batch (:class:`ReplayCheck`, which ``report`` and
the notebook show too), in two parts:

* open loop (what decides): the policy's own actions from the noise-free start pose, applied
  to the body in the batch's simulator (MJX in float64, the generation's template) and in CPU
  MuJoCo, over the first 0.5 s: the torso within 20 mm and the first steps' observations
  within 0.01 (``view/fidelity.py`` says why these numbers and why float64). A wrong model,
  physics or observation layout fails it; float32 rounding does not enter it.
* returns: the mean and spread of the replayed episodes (the rendered one plus more, as
  many as the run's ``td3.eval_episodes`` and at least 10 by default, reset noise from
  ``--seed``) against the individual's latest evaluation in curves.csv (a mean of
  ``td3.eval_episodes`` episodes): inside or outside the 95% interval of such a mean.
  A barely trained policy's closed-loop return is chaotic, so this is said, never failed.

Exit status: 0 done; 1 when the open-loop comparison finds the simulators apart (one
``error:`` line on stderr), unless ``--allow-mismatch`` (then 0, and a warning); 2 bad run
dir / generation / individual / option, an output directory that cannot be written, or no
usable OpenGL (one line on stderr; the request is checked before the OpenGL backend).

Headless OpenGL: MuJoCo reads ``MUJOCO_GL`` when it is first imported, so the backend is
chosen by an explicit call, :func:`setup_gl`, made by this command, ``report`` and the
functions here that render, before they import mujoco (importing this module does
nothing to the environment). When ``MUJOCO_GL`` is unset and there is no display it picks
``egl`` on a machine with an NVIDIA device and ``osmesa`` (``apt-get install libosmesa6``)
otherwise, and it checks that the backend's library loads, so a missing libOSMesa is one
line with the fix instead of PyOpenGL's traceback.
"""

from __future__ import annotations

import importlib.util
import math
import os
import re
import tempfile
from dataclasses import dataclass, replace

import numpy as np

from evojax_morph import files
from evojax_morph.body import genome as G
from evojax_morph.body.template import action_mask
from evojax_morph.store import rundir, run_config
from evojax_morph.store.generation import load_actor, load_generation, load_obs_stats, load_template
from evojax_morph.tasks.config import EnvConfig
from evojax_morph.view import fidelity
from evojax_morph.view.gl import RenderError, setup_gl
from evojax_morph.view.replay import ReplayCheck, SavedActor

DEFAULT_SIZE = (320, 240)
STILL_SIZE = (640, 480)
BODY_SIZE = (200, 150)  # stills of whole populations (body_image)
DEFAULT_FRAMES = 250
DEFAULT_EVERY = 2
MIN_SECONDS = 2.0  # a video of a body that fell still lasts this long (frames allowing)
MIN_EPISODES = 10  # replayed by default (or td3.eval_episodes if more): enough for the returns' interval
CAMERA = "track"


@dataclass(frozen=True)
class RenderResult:
    generation: int
    individual: int
    still: str
    video: str
    frames: int
    check: ReplayCheck  # the replay check of the replayed episodes (the rendered one first)
    episode_steps: int = 0  # control steps of the rendered episode
    ended: str | None = None  # why the rendered episode ended before its length (CpuEnv.termination)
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


def _renderer(model, width: int, height: int):
    import warnings

    import mujoco

    g = model.vis.global_
    g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
    with warnings.catch_warnings(record=True) as caught:  # glfw warns (several lines) before it fails
        warnings.simplefilter("always")
        try:
            return mujoco.Renderer(model, height, width)
        except Exception as e:  # GL context failures come as many exception types
            error = e
    backend = os.environ.get("MUJOCO_GL", "glfw")
    why = next((str(w.message) for w in caught), None) or " ".join(str(error).split()) or type(error).__name__
    why = " ".join(why.split())
    why = re.sub(r"^\(\d+\) b'(.*)'$", r"\1", why)  # glfw's "(65550) b'X11: ...'"
    headless = ("MUJOCO_GL=egl with libegl1 and libgl1-mesa-dri, or MUJOCO_GL=osmesa with libosmesa6; both render "
                "on a CPU")
    hint = (f"glfw needs a display; headless: {headless}" if backend == "glfw" and not os.environ.get("DISPLAY")
            else f"headless: {headless}")
    raise RenderError(f"cannot create a MuJoCo renderer with MUJOCO_GL={backend}: {why} ({hint})") from None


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
    from evojax_morph.sim.cpu import CpuEnv  # here, after setup_gl: it imports mujoco, which reads MUJOCO_GL

    walker = CpuEnv(genome, env_cfg or EnvConfig())
    walker.reset(None)
    return still(walker, size)


def body_images(run_dir: str | os.PathLike, gen: int | None = None, size: tuple[int, int] = BODY_SIZE
                ) -> list[np.ndarray]:
    """Stills (:func:`body_image`) of every body of generation ``gen`` (default: the last),
    with the run's physics."""
    setup_gl()  # before env_config: it imports mujoco
    gen = rundir.last_generation(run_dir) if gen is None else gen
    env_cfg = run_config.env_config(run_config.read_config(run_dir))
    return [body_image(g, env_cfg, size) for g in load_generation(run_dir, gen).genomes]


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


@dataclass(frozen=True)
class Video:
    """How a body is filmed and replayed: the file format, at most ``frames`` frames of one
    every ``every`` control steps at ``size`` pixels, ``episodes`` replayed for the returns
    (None: td3.eval_episodes, at least MIN_EPISODES) from ``seed``, and an episode that ends
    early filmed on to ``min_seconds``. Checked where it is made (RenderError, named as the
    render command's options)."""

    fmt: str = "gif"
    frames: int = DEFAULT_FRAMES
    seed: int = 0
    every: int = DEFAULT_EVERY
    size: tuple[int, int] = DEFAULT_SIZE
    episodes: int | None = None
    min_seconds: float = MIN_SECONDS

    def __post_init__(self):
        if self.fmt not in ("gif", "mp4"):
            raise RenderError(f"--format: must be gif or mp4, got {self.fmt!r}")
        if self.fmt == "mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
            raise RenderError("--format mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); use --format gif")
        if self.frames < 1 or self.every < 1 or min(self.size) < 16:
            raise RenderError(f"--frames and --every must be >= 1 and the size >= 16x16, got {self.frames}, "
                              f"{self.every}, {self.size}")
        if not self.min_seconds >= 0:
            raise RenderError(f"--min-seconds: must be >= 0, got {self.min_seconds}")
        if self.episodes is not None and self.episodes < 1:
            raise RenderError(f"--episodes: must be >= 1, got {self.episodes}")


def render_individual(run_dir: str | os.PathLike, generation: int | None = None, individual: int | None = None,
                      out_dir: str | None = None, video: Video = Video(), progress=None) -> RenderResult:
    """Render one individual (defaults: last generation, its fittest) as ``video`` says, and
    replay-check it.

    An episode that ends early is rendered on past its end to ``video.min_seconds`` (at most
    ``video.frames`` frames), see the module's docstring. Raises RunDirError for a bad run
    dir / generation / damaged files, RenderError for a bad individual, missing OpenGL
    library or rendering failure. ``progress(message)``: told before the open-loop check's
    compile (about a minute on 2 CPU cores the first time)."""
    fmt, frames, seed, every, size = video.fmt, video.frames, video.seed, video.every, video.size
    episodes, min_seconds = video.episodes, video.min_seconds
    # The request first (run directory, generation, individual, output), then the OpenGL
    # backend: a mistake in the request is what a user should hear about.
    run_dir = os.fspath(run_dir)
    config = run_config.read_config(run_dir)
    env_cfg, td3_cfg = run_config.env_config(config), run_config.td3_config(config)
    gen = rundir.last_generation(run_dir) if generation is None else generation
    g = load_generation(run_dir, gen)
    ind = g.best() if individual is None else individual
    if not 0 <= ind < g.size:
        raise RenderError(f"{rundir.gen_dir(run_dir, gen)}: no individual {ind} (individuals: 0..{g.size - 1})")
    genome = g.genomes[ind]
    G.validate(genome, env_cfg.capacity)
    spec = load_template(run_dir, gen)  # the layout the actor was trained with
    try:
        spec.check(genome)
    except G.GenomeError as e:
        raise rundir.RunDirError(f"{rundir.gen_dir(run_dir, gen)}: individual {ind} does not fit the generation's template: "
                            f"{e}") from None
    out_dir = out_dir or os.path.join(run_dir, "renders")
    try:
        files.check_output_dir(out_dir)
    except files.OutputError as e:
        raise RenderError(str(e)) from None
    setup_gl()  # a fraction of a second; the actor below needs JAX, seconds
    actor = SavedActor(td3_cfg, env_cfg, spec)
    params = load_actor(run_dir, gen, ind, actor.template())
    norm = load_obs_stats(run_dir, gen, ind)
    if norm is not None and norm[0].shape != (actor.obs_size,):
        raise rundir.RunDirError(f"{rundir.gen_dir(run_dir, gen)}/actors.npz: individual {ind}'s observation "
                                 f"statistics have shape {norm[0].shape}, the actor reads ({actor.obs_size},)")
    if norm is None and td3_cfg.obs_norm and progress is not None:
        progress(f"note: td3.obs_norm is on but {rundir.gen_dir(run_dir, gen)}/actors.npz holds no observation "
                 "statistics (written before they were saved): the replay feeds the actor raw observations, "
                 "not the normalised ones it was trained on")
    import mujoco  # here, after setup_gl: mujoco reads MUJOCO_GL when it is first imported

    from evojax_morph.sim.cpu import CpuEnv  # (it imports mujoco too)

    policy = actor.policy(params, action_mask(genome, spec), norm)

    replay_cfg = env_cfg  # the batch's evaluations last the env's episodes too
    walker = CpuEnv(genome, replay_cfg, spec)
    model = walker.model
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA) < 0:
        raise RenderError(f"the body's MJCF has no camera {CAMERA!r}")
    stem = os.path.join(out_dir, f"gen_{gen:03d}_{rundir.ind_name(ind)}")

    # The still: the start pose without reset noise. Its OpenGL context is the first: a
    # backend that cannot draw (glfw without a display) fails here, before the folder is made.
    walker.reset(None)
    still_image = still(walker, STILL_SIZE)
    os.makedirs(out_dir, exist_ok=True)
    still_path = stem + ".png"
    _write_png(still_path, still_image)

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
    n_episodes = max(td3_cfg.eval_episodes, MIN_EPISODES) if episodes is None else episodes
    for _ in range(max(n_episodes, 1) - 1):
        returns.append(walker.episode(policy, rng))
    video_path = f"{stem}.{fmt}"
    _write_video(video_path, images, fps=1.0 / (replay_cfg.dt * every), fmt=fmt)

    batch_steps, batch_ret = g.latest_eval(ind) or (None, None)
    if progress is not None:
        progress("replay check: the policy's actions through the batch's simulator (MJX) and CPU MuJoCo "
                 "(the first time: about a minute of compiling on a CPU)")
    check = ReplayCheck(tuple(float(r) for r in returns), batch_ret, batch_steps, td3_cfg.eval_episodes,
                        fidelity.open_loop(walker, policy, spec))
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
            progress=None, video: Video | None = None) -> Animation:
    """A GIF of one body's saved policy (default: the fittest of the last generation),
    through :func:`render_individual`, returned as bytes; nothing is left on disk. A body
    whose episode ends early is shown on past its end (``result.ending()`` says why).
    ``video``, when given, sets frames, size, sampling, seed and episodes (``frames`` is then
    unused; the format is GIF whatever it says); without it, the render command's defaults
    with ``frames`` frames.

    ``result.check`` is the same replay check as the render command's: the same episodes
    (``video.seed``; ``video.episodes`` default as ``render``'s), so the same numbers.
    (It once replayed one episode where ``render`` replayed the run's number: the two
    disagreed about the same body.)"""
    video = Video(frames=frames) if video is None else replace(video, fmt="gif")
    with tempfile.TemporaryDirectory() as d:
        res = render_individual(run_dir, gen, ind, out_dir=d, video=video, progress=progress)
        with open(res.video, "rb") as f:
            gif = f.read()
    return Animation(gif, res)
