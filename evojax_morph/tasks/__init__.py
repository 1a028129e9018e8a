"""The task registry: a task is one file here and one line in ``_TASKS`` (or, defined
elsewhere, one :func:`register` call); its ``summary`` is what ``--help-all`` says of it.

A task (:class:`base.Task`) is pure functions of the simulator state (reward, and unless it
replaces them the body's observation, its mask and the torso-height termination) that the
batched env and the CPU twin both call; ``env.task`` in the config picks one by name and
``tasks.get(name).default_config()`` gives its settings. Task modules must not build an
``EnvConfig`` at import time: validating ``env.task`` imports this registry.
"""

from __future__ import annotations

from evojax_morph.errors import ConfigError
from evojax_morph.tasks import goal, jump, turn, walk
from evojax_morph.tasks.base import Task

_TASKS: dict[str, Task] = {
    "walk": walk.TASK,
    "walk-ant-v5": walk.ANT_V5,
    "walk-ant-v4": walk.ANT_V4,
    "turn": turn.TASK,
    "jump": jump.TASK,
    "goal": goal.TASK,
}


def names() -> tuple[str, ...]:
    """Every registered task's name, "walk" first."""
    return tuple(_TASKS)


def get(name: str) -> Task:
    """The task registered as ``name``; ConfigError (env.task) naming the registered ones otherwise."""
    try:
        return _TASKS[name]
    except (KeyError, TypeError):
        raise ConfigError("env.task", f"must be one of {', '.join(_TASKS)}, got {name!r}") from None


def register(task: Task) -> Task:
    """Add ``task`` under its name (a task defined outside this folder: a test's, a user's
    module); from then on ``env.task`` takes it, on the command line too. A name that is
    taken is a ValueError."""
    if task.name in _TASKS:
        raise ValueError(f"task {task.name!r} is registered already")
    _TASKS[task.name] = task
    return task
