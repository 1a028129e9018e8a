"""``RUN/config.json``: the run's resolved config, written once (and again when ``--resume``
changes a field it may change), read back whole (:func:`load_config`) or one section at a
time (:func:`env_config`, :func:`td3_config`) through ``fields.from_dict``, every error a
one-line ``RunDirError`` naming the file and the field.
"""

from __future__ import annotations

import os

from evojax_morph import config as C
from evojax_morph import errors, fields, tasks
from evojax_morph.body import genome as G
from evojax_morph.errors import one_line
from evojax_morph.files import write_json
from evojax_morph.store.formats import read_json
from evojax_morph.store.rundir import CONFIG, RunDirError, check_run_dir, run_file
from evojax_morph.tasks.config import EnvConfig
from evojax_morph.td3.config import TD3Config


def write_config(run_dir: str | os.PathLike, config) -> str:
    """Write ``RUN/config.json`` (creating RUN) from a RunConfig or a dict of sections;
    dataclass values are written as dicts of their fields. Returns the path."""
    run_dir = os.fspath(run_dir)
    os.makedirs(run_dir, exist_ok=True)
    return write_json(run_file(run_dir, CONFIG), config)


def read_config(run_dir: str | os.PathLike) -> dict:
    """The config dict of ``RUN/config.json``, as written (see :func:`load_config`)."""
    path = os.path.join(check_run_dir(run_dir), CONFIG)
    data = read_json(path)
    if not isinstance(data, dict):
        raise RunDirError(f"{path}: must hold a JSON object, got {type(data).__name__}")
    return data


# config.json is read by fields.from_dict and nothing else: the functions below only say
# which part, and put the file's name in front of the field path of an error.


def load_config(run_dir: str | os.PathLike):
    """The run's whole ``RunConfig`` (fields missing from the file: defaults)."""
    source = os.path.join(os.fspath(run_dir), CONFIG)
    return _section(C.RunConfig, read_config(run_dir), "", source)


def env_config(config: dict, source: str = CONFIG):
    """The run's ``EnvConfig`` from a config dict's ``env`` section."""
    if not isinstance(config.get("env"), dict):
        raise RunDirError(f"{source}: env: missing or not an object")
    env = _section(EnvConfig, config, "env", source)
    try:  # EnvConfig sits below the task registry: its task is checked here, for the file's sake
        tasks.get(env.task)
    except errors.ConfigError as e:
        raise RunDirError(f"{source}: {one_line(e)}") from None
    return env


def td3_config(config: dict, source: str = CONFIG):
    """The run's ``TD3Config`` from a config dict's ``td3`` section."""
    return _section(TD3Config, config, "td3", source)


def _section(cls, config: dict, name: str, source: str):
    try:
        return fields.from_dict(cls, C.section(config, name) if name else config, path=name)
    except errors.ConfigError as e:
        raise RunDirError(f"{source}: {one_line(e)}") from None


def run_capacity(run_dir: str) -> G.Capacity | None:
    """The run's template capacity (genomes are checked against it), or None if unknown."""
    try:
        return env_config(read_config(run_dir)).capacity
    except RunDirError:
        return None
