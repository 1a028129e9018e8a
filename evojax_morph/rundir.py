"""The run store: the one module that names, writes and reads the files of a run directory.

Layout (``RUN`` is the run directory; ``GGG`` a zero-padded generation, ``II`` an
individual, both as written by :func:`gen_dir` / :func:`ind_name`)::

    RUN/config.json               resolved config (config.to_dict; read back by config.from_dict)
    RUN/checkpoint.json           the evolution state the next generation starts from (checkpoint.py)
    RUN/survivors_genNNN.npz      --run.survivors continue: the rows generation NNN continues from
    RUN/inherit_genNNN.npz        --run.inherit parent: the agents generation NNN's children start from
    RUN/.lock                     held (flock) by the run writing RUN; a second one is refused
    RUN/max_wall.json             the last --max-wall stop inside a generation: which, the budget, how many jobs
                                  in a row stopped in it (stop.budget_reached; absent if none)
    RUN/metrics.csv               generation,best_fitness,mean_fitness,ant_fitness,wall_s,env_steps,
                                  distinct_legs,distinct_joints,genome_distance (evolve.diversity; files
                                  written before have the first six columns, read as NaN for the others)
    RUN/tb/                       TensorBoard scalars (progress.py)
    RUN/best_vs_ant.png           (evojax_morph.plots)
    RUN/renders/, RUN/report.html (render, report)
    RUN/gen_GGG/ind_II.json       genome file (genome.dumps)
    RUN/gen_GGG/ind_II.xml        the genome's own MJCF (mjcf.to_mjcf(genome, physics))
    RUN/gen_GGG/curves.csv        individual,eval_index,env_steps,eval_return
    RUN/gen_GGG/lineage.json      [{"index", "parents", "ops"}, ...]; a survivor: "ops": ["survivor"] (kept with
                                  its fitness: also "trained_in": the generation whose training its row is)
    RUN/gen_GGG/actors.npz        "ind_II/<param path joined by '/'>" -> float32 array (no pickle)
    RUN/gen_GGG/template.json     the padded template the generation trained in (template.TemplateSpec: the
                                  layout of its actors' observations and actions; absent in runs from before
                                  fitted templates: the full capacity template)
    RUN/gen_GGG/fitness.csv       individual,fitness,role,fitness_step,t0_return   (written last: marks the
                                  generation complete). fitness_step: the env step of the evaluation that gave
                                  the fitness under run.fitness (mean-last: the first averaged); t0_return: the
                                  evaluation at t = 0 (before any update); NaN where none. Files written before
                                  have the first three columns: both are then read off curves.csv
    RUN/gen_GGG/fitness_curves.png (evojax_morph.plots)

Every file is written by :func:`atomic_write`, so a reader, a crash or a full disk leaves
the old file or the new one, never a part of one; ``fitness.csv`` is written last, so a
generation directory without it is an interrupted write and is not listed by
:func:`generations`. Nothing is pickled: JSON, CSV and ``numpy.savez`` of plain arrays,
read back with ``allow_pickle=False``.

Reading errors are :class:`RunDirError` with a one-line message that names the path.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import errno
import fcntl
import io
import json
import math
import os
import re
import zipfile
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from evojax_morph import genome as G
from evojax_morph import mjcf

CONFIG = "config.json"
CHECKPOINT = "checkpoint.json"
LOCK = ".lock"
MAX_WALL = "max_wall.json"
METRICS = "metrics.csv"
TENSORBOARD = "tb"
RENDERS = "renders"
REPORT = "report.html"
BEST_VS_ANT = "best_vs_ant.png"
FITNESS = "fitness.csv"
CURVES = "curves.csv"
LINEAGE = "lineage.json"
TEMPLATE = "template.json"
ACTORS = "actors.npz"
FITNESS_CURVES = "fitness_curves.png"
METRICS_FIELDS = ("generation", "best_fitness", "mean_fitness", "ant_fitness", "wall_s", "env_steps",
                  "distinct_legs", "distinct_joints", "genome_distance")
METRICS_FIELDS_V1 = METRICS_FIELDS[:6]  # metrics.csv before the diversity columns
FITNESS_FIELDS = ("individual", "fitness", "role", "fitness_step", "t0_return")
FITNESS_FIELDS_V1 = FITNESS_FIELDS[:3]  # fitness.csv before the columns saying where each fitness came from
CURVES_FIELDS = ("individual", "eval_index", "env_steps", "eval_return")
ROLE_EVOLVED = "evolved"
ROLE_ANT = "baseline:ant"

_GEN_RE = re.compile(r"^gen_(\d+)$")
_SURVIVORS_RE = re.compile(r"^(?:survivors|inherit)_gen(\d+)\.npz$")


class RunDirError(Exception):
    """A directory is not a run directory, or one of its files is missing or damaged."""


# ---------------------------------------------------------------------------------------
# Names


def gen_dir(run_dir: str | os.PathLike, gen: int) -> str:
    return os.path.join(os.fspath(run_dir), f"gen_{gen:03d}")


def ind_name(ind: int) -> str:
    return f"ind_{ind:02d}"


def run_file(run_dir: str | os.PathLike, name: str) -> str:
    """``RUN/name`` for a file named above (CONFIG, CHECKPOINT, METRICS, TENSORBOARD, ...)."""
    return os.path.join(os.fspath(run_dir), name)


def survivors_path(run_dir: str | os.PathLike, generation: int) -> str:
    return os.path.join(os.fspath(run_dir), f"survivors_gen{generation:03d}.npz")


def inherit_path(run_dir: str | os.PathLike, generation: int) -> str:
    return os.path.join(os.fspath(run_dir), f"inherit_gen{generation:03d}.npz")


# ---------------------------------------------------------------------------------------
# Writing: one atomic routine for every file of a run


TEMP_RE = re.compile(r"^\..+\.\d+-[0-9a-f]{8}\.tmp$")  # the names temp_path gives


def temp_path(path: str) -> str:
    """A fresh temporary name beside ``path`` (``.NAME.PID-RANDOM.tmp``): where a write goes
    before it is renamed over ``path``; :data:`TEMP_RE` tells such leftovers apart."""
    directory, name = os.path.split(path)
    return os.path.join(directory or ".", f".{name}.{os.getpid()}-{os.urandom(4).hex()}.tmp")


def atomic_write(path: str | os.PathLike, data: bytes | str) -> str:
    """Replace ``path`` with ``data`` (str: UTF-8) so that nothing ever sees a part of it.

    The data goes to a temporary file in the same directory (a rename is atomic only within
    one filesystem), is fsynced, renamed over ``path``, and the directory is fsynced so the
    rename itself survives a power cut. On any failure (a full disk, Ctrl-C) the temporary
    file is removed, ``path`` keeps its old content, and the error is raised with the path.
    Returns ``path``."""
    path = os.fspath(path)
    directory = os.path.dirname(path) or "."
    tmp = temp_path(path)
    data = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        try:
            _write_all(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError) and e.filename is None:
            raise OSError(e.errno, e.strerror, path) from None
        raise
    _fsync_dir(directory)
    return path


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _fsync_dir(directory: str) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError as e:  # some filesystems cannot fsync a directory; the rename is done anyway
        if e.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EBADF):
            raise
    finally:
        os.close(fd)


_atomic_write = atomic_write  # the name report.py and older callers use


def write_json(path: str | os.PathLike, obj: Any, allow_nan: bool = False) -> str:
    """``obj`` (dataclasses as dicts of their fields) as indented JSON, atomically;
    ``allow_nan``: NaN and infinities as JavaScript's literals, which Python's json reads."""
    return atomic_write(path, json.dumps(_jsonable(obj), indent=1, allow_nan=allow_nan) + "\n")


def write_npz(path: str | os.PathLike, arrays: dict) -> str:
    """Plain arrays as ``numpy.savez`` (read back with ``allow_pickle=False``), atomically."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return atomic_write(path, buf.getvalue())


def remove_survivors_before(run_dir: str | os.PathLike, generation: int) -> None:
    """Delete the survivors (and inherit) files of generations before ``generation`` (the
    checkpoint has moved on)."""
    for name in os.listdir(run_dir):
        m = _SURVIVORS_RE.match(name)
        if m and int(m.group(1)) < generation:
            os.remove(os.path.join(run_dir, name))


# ---------------------------------------------------------------------------------------
# One run at a time


@contextlib.contextmanager
def lock(run_dir: str | os.PathLike):
    """Hold ``RUN/.lock`` while a run writes ``RUN`` (creating RUN); a second holder is
    refused with RunDirError. The lock is the kernel's (flock), released when the process
    ends however it ends (os._exit, kill -9), so a lock file left behind by a dead run
    blocks nothing; the file only tells the refused run which process holds it."""
    run_dir = os.fspath(run_dir)
    os.makedirs(run_dir, exist_ok=True)
    fd = os.open(run_file(run_dir, LOCK), os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        pid = _pid(os.pread(fd, 32, 0))
        os.close(fd)
        raise RunDirError(in_use(run_dir, pid)) from None
    except BaseException:
        os.close(fd)
        raise
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield run_dir
    finally:
        os.close(fd)  # releases the lock


def _pid(data: bytes) -> int | None:
    text = data.decode("ascii", "replace").strip()
    return int(text) if text.isdigit() else None


def holder(run_dir: str | os.PathLike) -> int | None | bool:
    """Whether a live process holds ``RUN/.lock`` (is running the run): its pid (None when the
    file does not say), or False when none does. Creates nothing."""
    try:
        fd = os.open(run_file(os.fspath(run_dir), LOCK), os.O_RDONLY)
    except OSError:  # no lock file: no run has ever held it
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _pid(os.pread(fd, 32, 0))
    finally:
        os.close(fd)  # releases the probe's lock, if it got it
    return False


def in_use(run_dir: str, pid: int | None, otherwise: str = "") -> str:
    """The one line for a run directory whose lock a live process holds (a run training in
    it, or ``pack``); ``otherwise``: what else the refused command could do."""
    who = "another process" if pid is None else f"another process (pid {pid})"
    stop = "stop it (Ctrl-C where it runs" + ("" if pid is None else f", or kill -INT {pid}") + ")"
    return f"{run_dir}: {who} is running this run (or packing it); wait for it to end or {stop}{otherwise}"


def _csv_text(fields: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(fields)
    w.writerows(rows)
    return buf.getvalue()


def _steps(x) -> str:
    x = float(x)
    return str(int(x)) if math.isfinite(x) and x == int(x) else repr(x)


def _num(x) -> str:
    """A float as CSV text that ``float()`` reads back exactly (nan, inf, -inf included)."""
    return repr(float(x))


# ---------------------------------------------------------------------------------------
# Config


def _jsonable(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def write_config(run_dir: str | os.PathLike, config) -> str:
    """Write ``RUN/config.json`` (creating RUN) from a RunConfig or a dict of sections;
    dataclass values are written as dicts of their fields. Returns the path."""
    run_dir = os.fspath(run_dir)
    os.makedirs(run_dir, exist_ok=True)
    return write_json(run_file(run_dir, CONFIG), config)


def check_run_dir(run_dir: str | os.PathLike) -> str:
    """The path, if it is a run directory (a directory holding config.json)."""
    run_dir = os.fspath(run_dir)
    if not os.path.isdir(run_dir):
        what = "it is not a directory" if os.path.exists(run_dir) else "no such directory"
        raise RunDirError(f"{run_dir}: not a run directory ({what})")
    if not os.path.isfile(os.path.join(run_dir, CONFIG)):
        raise RunDirError(f"{run_dir}: not a run directory (no {CONFIG})")
    return run_dir


def read_config(run_dir: str | os.PathLike) -> dict:
    """The config dict of ``RUN/config.json``, as written (see :func:`load_config`)."""
    path = os.path.join(check_run_dir(run_dir), CONFIG)
    data = read_json(path)
    if not isinstance(data, dict):
        raise RunDirError(f"{path}: must hold a JSON object, got {type(data).__name__}")
    return data


# config.json is read by config.from_dict and nothing else: the functions below only say
# which part, and put the file's name in front of the field path of an error.


def load_config(run_dir: str | os.PathLike):
    """The run's whole ``RunConfig`` (fields missing from the file: defaults)."""
    from evojax_morph import config as C

    source = os.path.join(os.fspath(run_dir), CONFIG)
    return _section(C.RunConfig, read_config(run_dir), "", source)


def env_config(config: dict, source: str = CONFIG):
    """The run's ``EnvConfig`` from a config dict's ``env`` section."""
    from evojax_morph.env_config import EnvConfig

    if not isinstance(config.get("env"), dict):
        raise RunDirError(f"{source}: env: missing or not an object")
    return _section(EnvConfig, config, "env", source)


def td3_config(config: dict, source: str = CONFIG):
    """The run's ``TD3Config`` from a config dict's ``td3`` section."""
    from evojax_morph.td3.config import TD3Config

    return _section(TD3Config, config, "td3", source)


def _section(cls, config: dict, name: str, source: str):
    from evojax_morph import config as C

    try:
        return C.from_dict(cls, C.section(config, name) if name else config, path=name)
    except C.ConfigError as e:
        raise RunDirError(f"{source}: {_one_line(e)}") from None


def _capacity(run_dir: str) -> G.Capacity | None:
    """The run's template capacity (genomes are checked against it), or None if unknown."""
    try:
        return env_config(read_config(run_dir)).capacity
    except RunDirError:
        return None


# ---------------------------------------------------------------------------------------
# Writing a generation


def _flatten_with_paths(tree) -> tuple[list[str], list[Any], Any]:
    """Leaves of a pytree with their '/'-joined key paths, and the treedef."""
    import jax

    pairs, treedef = jax.tree_util.tree_flatten_with_path(tree)
    names = ["/".join(_key_str(k) for k in path) for path, _ in pairs]
    if len(set(names)) != len(names):
        raise ValueError("actor params: two leaves flatten to the same path")
    return names, [leaf for _, leaf in pairs], treedef


def flat_arrays(tree) -> dict:
    """{'/'-joined key path: numpy array} of a pytree's leaves, the names actors.npz uses."""
    names, leaves, _ = _flatten_with_paths(tree)
    return {n: np.asarray(v) for n, v in zip(names, leaves)}


def _key_str(k) -> str:
    import jax

    tu = jax.tree_util
    if isinstance(k, tu.DictKey):
        return str(k.key)
    if isinstance(k, tu.SequenceKey):
        return str(k.idx)
    if isinstance(k, tu.GetAttrKey):
        return k.name
    if isinstance(k, tu.FlattenedIndexKey):
        return str(k.key)
    return str(k)


def write_generation(
    run_dir: str | os.PathLike,
    gen: int,
    genomes: Sequence[G.Genome],
    fitness: Sequence[float],
    curves,
    env_steps,
    lineage: Sequence[dict],
    actor_params,
    roles: Sequence[str] | None = None,
    physics: mjcf.Physics | None = None,
    template=None,
    fitness_step=None,
    t0_return=None,
) -> str:
    """Write ``RUN/gen_GGG/`` for one generation; returns that directory.

    genomes: P genomes; fitness: (P,); curves: (P, n_evals) eval returns (NaN = no eval);
    env_steps: (n_evals,) or (P, n_evals) env steps at each eval; lineage: P dicts
    ``{"index", "parents", "ops"}``; actor_params: the actors' params pytree with a leading
    axis of P on every leaf; roles: P strings ("evolved" or "baseline:ant"; default all
    "evolved"); physics: written into every ind_II.xml (the run's ``EnvConfig.physics``;
    None = read it from RUN/config.json, which must then exist); template: the generation's
    ``template.TemplateSpec``, written as template.json (None: none written, which readers
    take as the full capacity template); fitness_step, t0_return: (P,) the env step of the
    evaluation that gave each fitness and the t = 0 evaluation (None: read off the curves,
    the step as the first evaluation equal to the fitness, as for a file without them).
    Raises ValueError for inconsistent inputs (nothing is written then).
    """
    P = len(genomes)
    fitness = np.asarray(fitness, dtype=np.float64).reshape(-1)
    curves = np.asarray(curves, dtype=np.float64)
    if curves.ndim == 1 and P == 1:
        curves = curves[None]
    env_steps = np.asarray(env_steps)
    roles = [ROLE_EVOLVED] * P if roles is None else [str(r) for r in roles]
    if P < 1:
        raise ValueError("write_generation: no genomes")
    if fitness.shape != (P,):
        raise ValueError(f"write_generation: fitness has shape {fitness.shape}, expected ({P},)")
    if curves.ndim != 2 or curves.shape[0] != P:
        raise ValueError(f"write_generation: curves has shape {curves.shape}, expected ({P}, n_evals)")
    try:
        env_steps = np.broadcast_to(env_steps, curves.shape)
    except ValueError:
        raise ValueError(
            f"write_generation: env_steps has shape {env_steps.shape}, expected ({curves.shape[1]},) or {curves.shape}"
        ) from None
    if len(lineage) != P or len(roles) != P:
        raise ValueError(f"write_generation: {P} genomes but {len(lineage)} lineage entries and {len(roles)} roles")
    from evojax_morph import fitness as F

    sources = {}
    for name, given, derived in (("fitness_step", fitness_step, lambda: F.step_of(fitness, curves, env_steps)),
                                 ("t0_return", t0_return, lambda: F.t0_returns(curves, env_steps))):
        sources[name] = np.asarray(derived() if given is None else given, dtype=np.float64).reshape(-1)
        if sources[name].shape != (P,):
            raise ValueError(f"write_generation: {name} has shape {sources[name].shape}, expected ({P},)")
    for r in roles:
        if not r or any(c in r for c in ",\n\r\""):
            raise ValueError(f"write_generation: bad role {r!r}")
    names, leaves, _ = _flatten_with_paths(actor_params)
    arrays = {}
    for name, leaf in zip(names, leaves):
        a = np.asarray(leaf)
        if a.ndim < 1 or a.shape[0] != P:
            raise ValueError(f"write_generation: actor param {name!r} has shape {a.shape}, expected leading axis {P}")
        if not np.issubdtype(a.dtype, np.floating):
            raise ValueError(f"write_generation: actor param {name!r} has dtype {a.dtype}, expected floats")
        for i in range(P):
            arrays[f"{ind_name(i)}/{name}"] = np.ascontiguousarray(a[i], dtype=np.float32)
    if physics is None:
        try:
            physics = env_config(read_config(run_dir)).physics
        except RunDirError as e:
            raise ValueError(f"write_generation: physics not given and not readable from the run's config: {e}") from None
    lineage_json = json.dumps([_jsonable(dict(e)) for e in lineage], indent=1) + "\n"
    xmls = [mjcf.to_mjcf(g, physics) for g in genomes]  # fails before anything is written

    d = gen_dir(run_dir, gen)
    os.makedirs(d, exist_ok=True)
    stale = os.path.join(d, FITNESS)
    if os.path.exists(stale):  # rewriting a generation: it is incomplete until fitness.csv is back
        os.remove(stale)
    for i, (g, xml) in enumerate(zip(genomes, xmls)):
        atomic_write(os.path.join(d, ind_name(i) + ".json"), G.dumps(g))
        atomic_write(os.path.join(d, ind_name(i) + ".xml"), xml)
    write_npz(os.path.join(d, ACTORS), arrays)
    if template is not None:
        write_json(os.path.join(d, TEMPLATE), template.to_dict())
    atomic_write(os.path.join(d, LINEAGE), lineage_json)
    rows = [
        (i, k, _steps(env_steps[i, k]), _num(curves[i, k])) for i in range(P) for k in range(curves.shape[1])
    ]
    atomic_write(os.path.join(d, CURVES), _csv_text(CURVES_FIELDS, rows))
    at, t0 = sources["fitness_step"], sources["t0_return"]
    atomic_write(os.path.join(d, FITNESS), _csv_text(FITNESS_FIELDS, [(i, _num(fitness[i]), roles[i], _steps(at[i]),
                                                                        _num(t0[i])) for i in range(P)]))
    return d


def write_metrics(
    run_dir: str | os.PathLike,
    generation: int,
    best_fitness: float,
    mean_fitness: float,
    ant_fitness: float,
    wall_s: float,
    env_steps: int,
    diversity: dict | None = None,
) -> str:
    """Add (or replace) generation's row of ``RUN/metrics.csv``; rows stay sorted.
    ``diversity``: :func:`evolve.diversity` of the generation's evolved bodies (None: NaN).
    An older file (without the diversity columns) is rewritten with them, NaN in its rows."""
    run_dir = os.fspath(run_dir)
    path = os.path.join(run_dir, METRICS)
    rows = {r["generation"]: r for r in read_metrics(run_dir)} if os.path.exists(path) else {}
    diversity = diversity or {}
    rows[int(generation)] = dict(
        generation=int(generation), best_fitness=float(best_fitness), mean_fitness=float(mean_fitness),
        ant_fitness=float(ant_fitness), wall_s=float(wall_s), env_steps=int(env_steps),
        **{f: float(diversity.get(f, float("nan"))) for f in METRICS_FIELDS[6:]},
    )
    out = [
        (r["generation"], _num(r["best_fitness"]), _num(r["mean_fitness"]), _num(r["ant_fitness"]), _num(r["wall_s"]),
         r["env_steps"], *(_steps(r[f]) for f in METRICS_FIELDS[6:8]), _num(r["genome_distance"]))
        for _, r in sorted(rows.items())
    ]
    os.makedirs(run_dir, exist_ok=True)
    atomic_write(path, _csv_text(METRICS_FIELDS, out))
    return path


# ---------------------------------------------------------------------------------------
# Reading


@dataclass(frozen=True)
class Generation:
    """One generation read back. P individuals, n evaluations (rows padded with NaN)."""

    run_dir: str
    generation: int
    genomes: list[G.Genome]
    fitness: np.ndarray  # (P,) float64
    roles: list[str]
    curves: np.ndarray  # (P, n) eval returns, NaN where an individual has fewer evals
    env_steps: np.ndarray  # (P, n) float64, NaN where absent
    lineage: list[dict]
    fitness_step: np.ndarray | None = None  # (P,) env step of the evaluation that gave the fitness, NaN if none
    t0_return: np.ndarray | None = None  # (P,) the evaluation at t = 0, NaN if none

    @property
    def size(self) -> int:
        return len(self.genomes)

    def best(self, role: str | None = None) -> int:
        """Index of the fittest individual (of ``role`` if given); NaN counts as -inf,
        ties go to the lower index."""
        f = np.where(np.isnan(self.fitness), -np.inf, self.fitness)
        idx = [i for i in range(self.size) if role is None or self.roles[i] == role]
        if not idx:
            raise RunDirError(f"{gen_dir(self.run_dir, self.generation)}: no individual with role {role!r}")
        return max(idx, key=lambda i: (f[i], -i))

    def latest_eval(self, ind: int) -> tuple[float, float] | None:
        """(env_steps, eval_return) of the individual's last recorded evaluation, or None."""
        row = self.curves[ind]
        ok = np.nonzero(~np.isnan(self.env_steps[ind]) & ~np.isnan(row))[0]
        if len(ok) == 0:
            return None
        k = ok[-1]
        return float(self.env_steps[ind, k]), float(row[k])


def generations(run_dir: str | os.PathLike) -> list[int]:
    """Complete generations (those with fitness.csv), ascending."""
    run_dir = check_run_dir(run_dir)
    out = []
    for name in os.listdir(run_dir):
        m = _GEN_RE.match(name)
        if m and os.path.isfile(os.path.join(run_dir, name, FITNESS)):
            out.append(int(m.group(1)))
    return sorted(out)


def last_generation(run_dir: str | os.PathLike) -> int:
    gens = generations(run_dir)
    if not gens:
        raise RunDirError(f"{os.fspath(run_dir)}: no complete generation yet (no gen_*/{FITNESS})")
    return gens[-1]


def _generation_dir(run_dir: str | os.PathLike, gen: int) -> str:
    run_dir = check_run_dir(run_dir)
    d = gen_dir(run_dir, gen)
    if gen < 0 or not os.path.isfile(os.path.join(d, FITNESS)):
        have = generations(run_dir)
        listing = f"generations: {have[0]}..{have[-1]}" if have else "no complete generation yet"
        where = d if gen >= 0 else f"{run_dir}: generation {gen}"  # not a gen_-01 that nothing names
        raise RunDirError(f"{where}: no such generation ({listing})")
    return d


def load_generation(run_dir: str | os.PathLike, gen: int) -> Generation:
    """Read genomes, fitness, roles, curves and lineage of generation ``gen``."""
    run_dir = os.fspath(run_dir)
    d = _generation_dir(run_dir, gen)
    capacity = _capacity(run_dir)

    path = os.path.join(d, FITNESS)
    rows = _read_csv(path, FITNESS_FIELDS, FITNESS_FIELDS_V1)
    P = len(rows)
    if P == 0:
        raise RunDirError(f"{path}: no individuals")
    fitness, roles = np.empty(P), []
    at, t0 = np.full(P, np.nan), np.full(P, np.nan)
    sourced = "t0_return" in rows[0]  # a file from before the two columns: read off the curves below
    for k, r in enumerate(rows):
        i = _int(r["individual"], path, k)
        if i != k:
            raise RunDirError(f"{path}: row {k + 2}: individual {i}, expected {k} (rows must be 0..P-1 in order)")
        fitness[k] = _float(r["fitness"], path, k)
        roles.append(r["role"])
        if sourced:
            at[k], t0[k] = _float(r["fitness_step"], path, k), _float(r["t0_return"], path, k)

    genomes = []
    for i in range(P):
        gp = os.path.join(d, ind_name(i) + ".json")
        if not os.path.isfile(gp):
            raise RunDirError(f"{gp}: missing genome file ({FITNESS} lists {P} individuals)")
        try:
            genomes.append(G.load(gp, capacity))
        except G.GenomeError as e:  # a field's error names the field; say which file too
            text = _one_line(e)
            raise RunDirError(text if text.startswith(gp) else f"{gp}: {text}") from None

    path = os.path.join(d, CURVES)
    per: list[list[tuple[int, float, float]]] = [[] for _ in range(P)]
    for k, r in enumerate(_read_csv(path, CURVES_FIELDS)):
        i = _int(r["individual"], path, k)
        if not 0 <= i < P:
            raise RunDirError(f"{path}: row {k + 2}: individual {i} out of range 0..{P - 1}")
        per[i].append((_int(r["eval_index"], path, k), _float(r["env_steps"], path, k), _float(r["eval_return"], path, k)))
    n = max((len(p) for p in per), default=0)
    curves, steps = np.full((P, n), np.nan), np.full((P, n), np.nan)
    for i, p in enumerate(per):
        p.sort()
        for k, (_, s, ret) in enumerate(p):
            steps[i, k], curves[i, k] = s, ret

    path = os.path.join(d, LINEAGE)
    lineage = read_json(path)
    if not isinstance(lineage, list) or len(lineage) != P or not all(isinstance(e, dict) for e in lineage):
        raise RunDirError(f"{path}: must be a list of {P} objects")
    if not sourced:
        from evojax_morph import fitness as F

        at, t0 = F.step_of(fitness, curves, steps), F.t0_returns(curves, steps)
    return Generation(run_dir, gen, genomes, fitness, roles, curves, steps, lineage, at, t0)


def load_template(run_dir: str | os.PathLike, gen: int):
    """The ``template.TemplateSpec`` generation ``gen`` trained in (its actors' layout):
    gen_GGG/template.json, or, in a run from before fitted templates (no such file), the full
    template of the run's capacity."""
    from evojax_morph.template import TemplateSpec

    d = _generation_dir(run_dir, gen)
    path = os.path.join(d, TEMPLATE)
    if not os.path.isfile(path):
        capacity = _capacity(os.fspath(run_dir))
        if capacity is None:
            raise RunDirError(f"{path}: missing, and the run's config.json gives no env.capacity")
        return TemplateSpec.full(capacity)
    try:
        return TemplateSpec.from_dict(read_json(path))
    except ValueError as e:
        raise RunDirError(f"{path}: {_one_line(e)}") from None


def load_actor(run_dir: str | os.PathLike, gen: int, ind: int, template_params):
    """One individual's actor params, rebuilt in the structure of ``template_params`` (e.g.
    ``Actor.init(...)`` output for one body, or its ``jax.eval_shape``; no population
    axis). Leaves are float32 numpy arrays of the template's shapes."""
    d = _generation_dir(run_dir, gen)
    path = os.path.join(d, ACTORS)
    names, leaves, treedef = _flatten_with_paths(template_params)
    prefix = ind_name(ind) + "/"
    try:
        with _load_npz(path) as z:
            files = set(z.files)
            if not any(f.startswith(prefix) for f in files):
                raise RunDirError(f"{path}: no actor for individual {ind} (no '{prefix}*' arrays)")
            out = []
            for name, leaf in zip(names, leaves):
                key = prefix + name
                if key not in files:
                    raise RunDirError(f"{path}: missing array {key!r} (actor saved with another network shape?)")
                a = z[key]
                want = tuple(leaf.shape) if hasattr(leaf, "shape") else np.shape(leaf)
                if a.shape != want:
                    raise RunDirError(f"{path}: {key!r} has shape {a.shape}, the network expects {want}")
                out.append(a.astype(np.float32, copy=False))
            extra = sorted(f for f in files if f.startswith(prefix) and f[len(prefix):] not in set(names))
            if extra:
                raise RunDirError(f"{path}: array {extra[0]!r} is not a parameter of the network")
    except RunDirError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as e:
        raise RunDirError(f"{path}: cannot read actor params: {_one_line(e)}") from None
    import jax

    return jax.tree_util.tree_unflatten(treedef, out)


def _load_npz(path: str):
    """np.load of an .npz file; a file that is no zip archive at all is a RunDirError
    (np.load would take it for a pickle and talk of allow_pickle)."""
    if os.path.isfile(path) and not zipfile.is_zipfile(path):
        raise RunDirError(f"{path}: cannot read actor params: not an .npz archive (damaged or not written by a run)")
    return np.load(path, allow_pickle=False)


def load_actor_arrays(run_dir: str | os.PathLike, gen: int, ind: int) -> dict:
    """One individual's actor as saved: {param path: float32 array}, without a network to
    check it against (see :func:`load_actor`)."""
    path = os.path.join(_generation_dir(run_dir, gen), ACTORS)
    prefix = ind_name(ind) + "/"
    try:
        with _load_npz(path) as z:
            actor = {f[len(prefix):]: z[f] for f in z.files if f.startswith(prefix)}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as e:
        raise RunDirError(f"{path}: cannot read actor params: {_one_line(e)}") from None
    if not actor:
        raise RunDirError(f"{path}: no actor for individual {ind} (no '{prefix}*' arrays)")
    return actor


def read_metrics(run_dir: str | os.PathLike) -> list[dict]:
    """Rows of ``RUN/metrics.csv`` as dicts (generation and env_steps ints, others floats;
    the diversity columns NaN where unknown: in a file written before them, every row)."""
    path = os.path.join(os.fspath(run_dir), METRICS)
    out = []
    for k, r in enumerate(_read_csv(path, METRICS_FIELDS, METRICS_FIELDS_V1)):
        row = {f: _float(r.get(f, "nan"), path, k) for f in METRICS_FIELDS if f not in ("generation", "env_steps")}
        row["generation"], row["env_steps"] = _int(r["generation"], path, k), _int(r["env_steps"], path, k)
        out.append({f: row[f] for f in METRICS_FIELDS})
    return out


# ---------------------------------------------------------------------------------------
# Readers with one-line errors


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def _read_text(path: str) -> str:
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except FileNotFoundError:
        raise RunDirError(f"{path}: missing") from None
    except (OSError, UnicodeDecodeError) as e:
        raise RunDirError(f"{path}: cannot read: {_one_line(e)}") from None


def read_json(path: str) -> Any:
    text = _read_text(path)
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise RunDirError(f"{path}: malformed JSON: {e.msg} (line {e.lineno}, column {e.colno})") from None
    except (ValueError, RecursionError) as e:
        raise RunDirError(f"{path}: malformed JSON: {_one_line(e)}") from None


def _read_csv(path: str, fields: Sequence[str], older: Sequence[str] | None = None) -> list[dict]:
    """The rows of a CSV file whose header is ``fields`` (or ``older``, the header an older
    version wrote)."""
    text = _read_text(path)
    try:
        reader = csv.DictReader(io.StringIO(text))
        if reader.fieldnames is None or tuple(reader.fieldnames) not in (tuple(fields), tuple(older or fields)):
            raise RunDirError(f"{path}: header must be {','.join(fields)}, got {','.join(reader.fieldnames or [])!r}")
        rows = []
        for k, r in enumerate(reader):
            if None in r or any(v is None for v in r.values()):
                raise RunDirError(f"{path}: row {k + 2}: expected {len(fields)} columns")
            rows.append(r)
        return rows
    except csv.Error as e:
        raise RunDirError(f"{path}: malformed CSV: {_one_line(e)}") from None


def _float(v: str, path: str, k: int) -> float:
    try:
        return float(v)
    except ValueError:
        raise RunDirError(f"{path}: row {k + 2}: not a number: {v!r}") from None


def _int(v: str, path: str, k: int) -> int:
    try:
        return int(v)
    except ValueError:
        pass
    try:
        f = float(v)
        if not math.isfinite(f) or f != int(f):
            raise ValueError
        return int(f)
    except ValueError:
        raise RunDirError(f"{path}: row {k + 2}: not an integer: {v!r}") from None
