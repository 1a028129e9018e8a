"""``ConfigError``, the one error of a bad config value (it carries the field's dotted
path), and :func:`one_line`, how every error is said in one line.

The bottom of the package: it imports nothing, so that every config dataclass of every
layer (``config.Run``, ``evolve.config.EvolveConfig``, ``td3.config.TD3Config``,
``tasks.config.EnvConfig``, ``body.mjcf.Physics``, ``body.genome.Capacity``) raises it,
through ``fields.check_fields`` and its own cross-field checks.
"""

from __future__ import annotations

import difflib
import re

# The commands' exit codes besides 0, 1 (a failure) and 2 (bad input), here at the bottom so that
# a command which never trains (mjcf, pack) need not import the loop to name them.
EXIT_INTERRUPTED = 130  # Ctrl-C: stopped between evaluation chunks; --resume continues the run
EXIT_BUDGET = 3  # --max-wall: stopped cleanly before the budget ran out; --resume continues the run
EXIT_TOO_LONG = 4  # --max-wall: a generation cannot finish within one job of that budget


class ConfigError(ValueError):
    """A config value is invalid. ``path`` is the field's dotted path as a run's config nests
    it (``td3.batch_size``, ``env.physics.timestep``), or what was given in place of a field
    (an option such as ``--preset``, a file); ``str(e)`` is ``"PATH: WHAT"``, one line."""

    def __init__(self, path: str, what: str):
        super().__init__(path, what)
        self.path, self.what = path, what

    def __str__(self) -> str:
        return f"{self.path}: {self.what}"

    def under(self, section: str) -> "ConfigError":
        """This error as seen from the config that nests ``section`` (e.g. "env.physics"):
        a nested dataclass names its fields from its own section ("physics.timestep")."""
        head, _, name = section.rpartition(".")
        if head and (self.path == name or self.path.startswith(name + ".")):
            return ConfigError(f"{head}.{self.path}", self.what)
        return self


def one_line(e: BaseException | str) -> str:
    """An error (or a text) as one line: its words joined by single spaces."""
    return " ".join(str(e).split()) or type(e).__name__


def suggest(name: str, names) -> list[str]:
    """The names to offer for a mistyped ``name`` (an option, a field), best first, at most 3:
    one spelled almost alike; else those that share a part of the name with it, where a
    name's parts are its words and their initials (``learning_rate`` -> learning, rate, lr),
    so ``td3.learning_rate`` finds ``td3.actor_lr`` and ``td3.critic_lr``, those of the same
    section (``td3.``) first; else the closest by spelling, if any is close."""
    names = list(names)
    close = difflib.get_close_matches(name, names, n=1, cutoff=0.8)
    if close:
        return close
    head, leaf = _split(name)
    parts = _parts(leaf)
    shared = [c for c in names if _parts(_split(c)[1]) & parts]
    shared.sort(key=lambda c: _split(c)[0] != head)  # stable: the given order within each group
    return shared[:3] or difflib.get_close_matches(name, names, n=1, cutoff=0.6)


def did_you_mean(names: list[str]) -> str:
    """``did you mean A?``, ``did you mean A or B?``, ... ('' for none)."""
    if not names:
        return ""
    return f"did you mean {' or '.join(names) if len(names) < 3 else ', '.join(names[:-1]) + ' or ' + names[-1]}?"


def _split(name: str) -> tuple[str, str]:
    """(section, leaf) of a dotted name, its leading dashes dropped: ``--td3.actor_lr`` -> (td3, actor_lr)."""
    head, _, leaf = name.lstrip("-").rpartition(".")
    return head, leaf


def _parts(leaf: str) -> set[str]:
    words = [w for w in re.split(r"[_\-\s]+", leaf.lower()) if w]
    initials = {"".join(w[0] for w in words)} if len(words) > 1 else set()
    return {p for p in set(words) | initials if len(p) > 1}  # one letter matches too much
