"""Run configuration: nested frozen dataclasses, presets, JSON files and CLI overrides.

A run is configured by ``RunConfig`` = ``run`` fields + ``env`` (EnvConfig, with its
``capacity`` and ``physics``) + ``td3`` (TD3Config) + ``evolve`` (EvolveConfig). Every
leaf field can be set on the command line as ``--section.field VALUE`` (for example
``--td3.batch_size 512`` or ``--env.physics.integrator RK4``) and in a JSON config file
of the same nesting; the resolved config is saved with every run.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from dataclasses import dataclass, field
from typing import Any

from evojax_morph import genome as G
from evojax_morph.env import EnvConfig
from evojax_morph.evolve import EvolveConfig
from evojax_morph.td3 import TD3Config


class ConfigError(ValueError):
    """A config value is invalid; the message names the field path."""


@dataclass(frozen=True)
class Run:
    """What the evolution loop does (the other sections say how bodies train)."""

    generations: int = 9
    budget: str = "linear"  # "linear": steps_per_generation x (generation + 1), as the paper; "static"
    steps_per_generation: int = 50_000  # env steps per body (linear: x generation number)
    # Survivors (bodies kept into the next generation): "keep" their fitness (published code);
    # "retrain" from scratch; "continue" training their agent and replay buffer for the
    # generation's budget (fitness from the new evaluations).
    survivors: str = "keep"
    baseline: str = "ant"  # "ant": train the hand-designed Ant in the same batch; "none"
    seed: int = 0
    devices: int = 0  # devices the population is sharded over; 0 = every visible device (all hosts)

    def __post_init__(self):
        if self.devices < 0:
            raise ConfigError(f"run.devices: must be >= 0, got {self.devices}")
        if self.generations < 1:
            raise ConfigError(f"run.generations: must be >= 1, got {self.generations}")
        if self.budget not in ("linear", "static"):
            raise ConfigError(f"run.budget: must be 'linear' or 'static', got {self.budget!r}")
        if self.steps_per_generation < 1:
            raise ConfigError(f"run.steps_per_generation: must be >= 1, got {self.steps_per_generation}")
        if self.survivors not in ("keep", "retrain", "continue"):
            raise ConfigError(f"run.survivors: must be 'keep', 'retrain' or 'continue', got {self.survivors!r}")
        if self.baseline not in ("ant", "none"):
            raise ConfigError(f"run.baseline: must be 'ant' or 'none', got {self.baseline!r}")

    def steps(self, generation: int) -> int:
        """Env steps per body in generation ``generation`` (0-based)."""
        factor = generation + 1 if self.budget == "linear" else 1
        return self.steps_per_generation * factor


@dataclass(frozen=True)
class RunConfig:
    run: Run = field(default_factory=Run)
    env: EnvConfig = field(default_factory=EnvConfig)
    td3: TD3Config = field(default_factory=TD3Config)
    evolve: EvolveConfig = field(default_factory=EvolveConfig)

    def __post_init__(self):
        if self.evolve.capacity != self.env.capacity:
            raise ConfigError(
                f"evolve.capacity: must equal env.capacity ({self.env.capacity}), got {self.evolve.capacity}"
            )
        if self.td3.episode_length != self.env.episode_length:
            raise ConfigError(
                f"td3.episode_length: must equal env.episode_length ({self.env.episode_length}), "
                f"got {self.td3.episode_length}"
            )


def _smoke() -> RunConfig:
    cap = G.Capacity(max_legs=4, max_segments=3)
    return RunConfig(
        run=Run(generations=2, budget="static", steps_per_generation=600, baseline="ant"),
        env=EnvConfig(capacity=cap, episode_length=100),
        td3=TD3Config(
            warmup_steps=200, batch_size=64, hidden=(64, 64), buffer_size=10_000, num_envs=2,
            eval_every=200, eval_episodes=2, episode_length=100,
        ),
        evolve=EvolveConfig(population=4, breeds=1, init_legs=(1, 4), init_segments=(1, 3), capacity=cap),
    )


PRESETS = {
    "smoke": _smoke,
    "paper": lambda: RunConfig(),
    "paper-static": lambda: RunConfig(run=Run(budget="static", steps_per_generation=500_000)),
    "large": lambda: RunConfig(
        run=Run(generations=20, budget="static", steps_per_generation=200_000),
        # 256 bodies x 100k bfloat16 transitions x 1.6 kB = 40 GB of replay on one 80 GB card
        td3=TD3Config.fast(buffer_size=100_000),
        evolve=EvolveConfig(population=256, num_parents=64, breeds=64),
    ),
}


def preset(name: str) -> RunConfig:
    if name not in PRESETS:
        raise ConfigError(f"--preset: must be one of {', '.join(PRESETS)}, got {name!r}")
    return PRESETS[name]()


# ---------------------------------------------------------------------------------------
# dict <-> dataclass, with field paths in every error


def to_dict(obj) -> Any:
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple):
        return [to_dict(v) for v in obj]
    return obj


def from_dict(cls, data: dict, base=None, path: str = ""):
    """Build ``cls`` from a (partial) dict on top of ``base`` (or the defaults)."""
    base = base if base is not None else cls()
    if not isinstance(data, dict):
        raise ConfigError(f"{path or 'config'}: must be an object, got {type(data).__name__}")
    names = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    changes = {}
    for key, value in data.items():
        p = f"{path}.{key}" if path else key
        if key not in names:
            raise ConfigError(f"{p}: unknown field (allowed: {', '.join(names)})")
        current = getattr(base, key)
        if dataclasses.is_dataclass(current):
            changes[key] = from_dict(type(current), value, current, p)
        else:
            changes[key] = _coerce(value, hints[key], current, p)
    try:
        return dataclasses.replace(base, **changes)
    except (ValueError, TypeError) as e:
        msg = str(e)
        raise ConfigError(msg if "." in msg.split(":")[0] else f"{path or 'config'}: {msg}") from None


def _coerce(value, hint, current, path):
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if value is None and type(None) in args:
        return None
    if origin is typing.Union or (origin is not None and str(origin) == "<class 'types.UnionType'>"):
        hint = next(a for a in args if a is not type(None))
        origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{path}: must be a list, got {value!r}")
        inner = args[0] if args else float
        return tuple(_coerce(v, inner, None, f"{path}[{i}]") for i, v in enumerate(value))
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: must be a number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: must be a string, got {value!r}")
        return value
    return value


def leaf_fields(cfg, path: str = ""):
    """(path, value, type hint, help) of every leaf field, for the CLI."""
    hints = typing.get_type_hints(type(cfg))
    for f in dataclasses.fields(cfg):
        p = f"{path}.{f.name}" if path else f.name
        v = getattr(cfg, f.name)
        if dataclasses.is_dataclass(v):
            yield from leaf_fields(v, p)
        else:
            yield p, v, hints[f.name]


def parse_cli_value(text: str, hint, path: str):
    """A CLI string for a field: JSON when it parses (numbers, lists, null), else a string."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        value = text
    if hint is str or (typing.get_origin(hint) is None and hint is str):
        value = text
    if hint is float and isinstance(value, int):
        value = float(value)
    return value


def nest(flat: dict[str, Any]) -> dict:
    out: dict = {}
    for path, v in flat.items():
        node = out
        *parents, last = path.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = v
    return out


def load_file(path: str) -> dict:
    try:
        with open(path) as f:
            return json.load(f)
    except OSError as e:
        raise ConfigError(f"{path}: cannot read config file: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise ConfigError(f"{path}: malformed JSON: {e.msg} (line {e.lineno})") from None


def _follow(d: dict) -> dict:
    """Fields that mirror another unless given themselves: td3.episode_length follows
    env.episode_length, evolve.capacity follows env.capacity (a nested override dict)."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in d.items()}
    env = d.get("env")
    if not isinstance(env, dict):
        return out
    for key, section in (("episode_length", "td3"), ("capacity", "evolve")):
        given = d.get(section, {})
        if key in env and isinstance(given, dict) and key not in given:
            out.setdefault(section, {})[key] = env[key]
    return out


def resolve(preset_name: str, file_data: dict | None, flat_overrides: dict[str, Any]) -> RunConfig:
    """preset, then config file, then CLI overrides; validated as a whole."""
    cfg = preset(preset_name)
    if file_data:
        cfg = from_dict(RunConfig, _follow(file_data), cfg)
    if flat_overrides:
        cfg = from_dict(RunConfig, _follow(nest(flat_overrides)), cfg)
    try:
        return dataclasses.replace(cfg)
    except ConfigError:
        raise
    except (ValueError, TypeError) as e:
        raise ConfigError(str(e)) from None
