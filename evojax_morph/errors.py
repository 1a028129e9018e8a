"""``ConfigError``, the one error of a bad config value (it carries the field's dotted
path), and :func:`one_line`, how every error is said in one line.

The bottom of the package: it imports nothing, so that every config dataclass of every
layer (``config.Run``, ``evolve.config.EvolveConfig``, ``td3.config.TD3Config``,
``tasks.config.EnvConfig``, ``body.mjcf.Physics``, ``body.genome.Capacity``) raises it,
through ``fields.check_fields`` and its own cross-field checks.
"""

from __future__ import annotations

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
