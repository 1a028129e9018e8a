"""What becomes of the bodies that survive into the next generation (``--run.survivors``).

* ``keep`` (the published code): a survivor keeps the fitness it earned and is not trained
  again. Its row in every later generation (curves, actor: what ``render`` replays) is the
  training that earned that fitness, and its lineage entry names that generation
  (``"trained_in"``). On ``--resume`` the rows are read back from the last generation's
  directory.
* ``retrain``: survivors train again from scratch, like the children.
* ``continue``: a survivor keeps what it learned: its actor, critics, target networks,
  optimiser states, replay buffer and PRNG key are carried from its row of one
  generation's TrainState into its row of the next, and it trains for that generation's
  budget. Its evaluation history starts afresh (its fitness comes from the new
  evaluations) and its envs are reset, as every body's are. The Ant baseline continues too,
  for a fair comparison. Between generations the carried rows live on the host as numpy
  arrays and are saved beside the checkpoint (``survivors_genNNN.npz``, plain arrays), so a
  resumed run continues them exactly.

The loop asks a policy three things: :attr:`Policy.kept` (rows that do not train this
generation), :attr:`Policy.carried` (training state to start rows from) and, once the
Evolver has bred the next generation, :meth:`Policy.next`.

When the template grows between two generations (``evojax_morph.body.template``), :func:`grow`
moves what the policy holds into the new layout exactly (``template.Remap``): the kept rows'
actors, the continued rows' agents, optimiser states and replay buffers (saved again, so a
resumed run continues from the same rows), and the agents children inherit (:class:`Inherit`).
A body's policy then computes the same function.

Children (``--run.inherit``, :class:`Inherit`, around any of the three): ``none`` (the
seed's) trains every child from a fresh agent; ``parent`` starts a child from its first
parent's agent (the parent whose body it has): actor, critics, target networks and
optimiser states, as that parent ended its last training. Every body of a generation
trains in one template, so the parent's agent has the shapes of its child's batch row (for
a template grown in between, see below). The replay buffer starts
empty (the parent's transitions are another body's) and the child's PRNG key is its own.
The random-action warm-up stays: the schedule is one counter shared by the whole batch
(which keeps the warm-up gate a real ``lax.cond``), an empty buffer needs the transitions
before updates start, and no update touches the inherited agent during it; the child's
t = 0 evaluation is the inherited actor's on the child's body. When the template grows
between the generations, :func:`grow` moves the agents held into the new layout too; a
child whose parent's agent still has another shape than the batch's starts afresh, with a
printed note. With ``keep``, a parent that was kept (not trained) since an
earlier generation gives the agent it ended that training with, so the policy holds the
kept survivors' agents too. The agents the next generation's children start from are
saved beside the checkpoint (``inherit_genNNN.npz``), so a resumed run starts them
exactly.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Callable, Union

import jax
import numpy as np

from evojax_morph.evolve.evolver import EvolutionState
from evojax_morph.loop.cohort import Row, Rows
from evojax_morph.store import carried as carried_rows
from evojax_morph.store import rundir
from evojax_morph.store.generation import load_actor_arrays, load_generation
from evojax_morph.td3 import rows as state_rows
from evojax_morph.td3.rows import Carried


class Policy:
    """``--run.survivors retrain``, and what the other two build on: nothing is carried."""

    def __init__(self, run_dir: str, writer: bool):
        self.run_dir, self.writer = run_dir, writer
        self.kept: dict[int, Row] = {}  # rows not trained this generation, with the row each keeps
        # rows that start from a carried training state: Carried, or (on resume) a function
        # that reads them given a TrainState of the right structure
        self.carried: Union[Carried, Callable, None] = None

    def next(self, told: EvolutionState, state: EvolutionState, rows: Rows, train_state) -> EvolutionState:
        """After ``state = Evolver.ask(told)``: ``state`` as the policy leaves it for the next
        generation. ``rows``: the generation ``told`` trained (its rows, then the
        baselines'); ``train_state``: its TrainState (None when nothing trained)."""
        return state


class Keep(Policy):
    def __init__(self, run_dir: str, writer: bool, resumed: EvolutionState | None = None):
        super().__init__(run_dir, writer)
        if resumed is not None and resumed.generation > 0:
            self.kept = _read_kept(run_dir, resumed)

    def next(self, told, state, rows, train_state):
        lineage = [dict(e) for e in state.lineage]
        kept = {}
        for i in survivors(state):
            kept[i] = self.kept[i] if i in self.kept else rows.row(i)
            lineage[i]["trained_in"] = told.lineage[i]["trained_in"] if i in self.kept else told.generation
        self.kept = kept
        return dataclasses.replace(state, lineage=tuple(lineage))


class Continue(Policy):
    def __init__(self, run_dir: str, writer: bool, resumed: EvolutionState | None = None):
        super().__init__(run_dir, writer)
        if resumed is not None and os.path.exists(rundir.survivors_path(run_dir, resumed.generation)):
            self.carried = lambda like, g=resumed.generation: load(run_dir, g, like)

    def next(self, told, state, rows, train_state):
        # every row trained (nothing is kept), so batch row i is the cohort's row i
        baselines = range(len(state.population), len(rows.fitness))
        self.carried = state_rows.take(train_state, survivors(state) + list(baselines))
        if self.writer:
            save(self.run_dir, state.generation, self.carried)
        return state


def policy(mode: str, run_dir: str, writer: bool, resumed: EvolutionState | None = None,
           inherit: str = "none") -> Policy:
    """The policy of ``--run.survivors MODE`` (and ``--run.inherit``); ``resumed``: the
    checkpoint's state when the run resumes (the policy reads back what the last generation
    left)."""
    if mode == "keep":
        base = Keep(run_dir, writer, resumed)
    elif mode == "continue":
        base = Continue(run_dir, writer, resumed)
    else:
        base = Policy(run_dir, writer)
    return Inherit(base, run_dir, writer, resumed) if inherit == "parent" else base


class Inherit:
    """``--run.inherit parent`` around the survivor policy ``base`` (module docstring): the
    same three things, with each child's carried row its first parent's agent only,
    ``(agent,)`` (``td3.rows.merge``)."""

    def __init__(self, base: Policy, run_dir: str, writer: bool, resumed: EvolutionState | None = None):
        self.base, self.run_dir, self.writer = base, run_dir, writer
        self.say = print if writer else (lambda *args: None)
        self.agents: dict = {}  # row of the generation before -> its agent: the parents, and the kept survivors
        self.children: dict[int, int] = {}  # child row -> the row of self.agents it starts from
        self._pending = None  # on resume: (generation, state) whose saved agents are read once a state shows their structure
        if resumed is not None and os.path.exists(rundir.inherit_path(run_dir, resumed.generation)):
            self._pending = (resumed.generation, resumed)
            self.children = first_parents(resumed)

    @property
    def kept(self):
        return self.base.kept

    @property
    def carried(self):
        base = self.base.carried
        if not self.children:
            return base

        kept = set(self.base.kept)  # rows that do not train: a child's batch row is its row less the kept below it

        def carried(like):
            self._load(like)
            out = dict(base(like) if callable(base) else base or {})
            for child, parent in sorted(self.children.items()):
                agent = self.agents.get(parent)
                if agent is None:
                    self.say(f"note: child {child} starts afresh: the agent of its parent {parent} is not kept")
                elif not _fits(agent, like.agent):
                    self.say(f"note: child {child} starts afresh: its parent's policy has another shape than this "
                             "generation's (the template changed)")
                else:
                    out[child - sum(1 for k in kept if k < child)] = (agent,)
            return out
        return carried

    def _load(self, like) -> None:
        if self._pending is not None:
            generation, state = self._pending
            self.agents, self._pending = load_agents(self.run_dir, generation, like), None

    def next(self, told, state, rows, train_state):
        kept_before = set(self.base.kept)  # the rows that did not train in ``told``'s generation
        state = self.base.next(told, state, rows, train_state)
        if train_state is None:  # nothing trained: no child was (breeds = 0), so none ever will be
            return state
        self._load(train_state)
        trained = [i for i in range(len(rows.fitness)) if i not in kept_before]  # train_state's row order
        self.children = first_parents(state)
        need = sorted(set(self.children.values()) | set(self.base.kept))  # parents, and the kept survivors
        fresh = state_rows.take_agents(train_state, [trained.index(i) for i in need if i in trained])
        self.agents = {i: fresh[trained.index(i)] if i in trained else self.agents[i]
                       for i in need if i in trained or i in self.agents}
        if self.writer:
            save_agents(self.run_dir, state.generation, self.agents)
        return state

    def grow(self, remap, generation: int | None = None) -> None:
        """The agents held, moved into a grown template's layout (:func:`grow`) and saved
        again as ``generation``'s; agents not read yet (on resume) are in the checkpoint's
        layout already."""
        if self._pending is not None or not self.agents:
            return
        self.agents = {i: remap.tree(agent) for i, agent in self.agents.items()}
        if self.writer and generation is not None:
            save_agents(self.run_dir, generation, self.agents)


def first_parents(state: EvolutionState) -> dict[int, int]:
    """{child row: its first parent's row in the generation before} of the children of ``state``."""
    return {i: e["parents"][0] for i, e in enumerate(state.lineage) if e.get("parents")}


def _fits(agent, like_agent) -> bool:
    """Whether one body's ``agent`` fits a row of the population's ``like_agent``."""
    if jax.tree.structure(agent) != jax.tree.structure(like_agent):
        return False
    return all(np.shape(a) == tuple(b.shape[1:]) for a, b in zip(jax.tree.leaves(agent), jax.tree.leaves(like_agent)))


def grow(policy, remap, generation: int | None = None) -> None:
    """Move what ``policy`` holds from one template's layout into a grown one's
    (``remap``: a ``template.Remap``; None: the template did not change). Kept rows get their
    actors remapped, carried rows (continue) their agent and replay buffer; a writing
    Continue policy saves its rows again as ``generation``'s (the generation they start); an
    Inherit policy moves its agents. Carried rows not read yet (a callable, on
    resume) are in the checkpoint's layout already."""
    if remap is None:
        return
    base = getattr(policy, "base", policy)  # a policy around a survivor policy holds its rows there
    base.kept = {i: dataclasses.replace(r, actor=remap.actor(r.actor)) for i, r in base.kept.items()}
    if isinstance(base.carried, dict) and base.carried:
        base.carried = {i: remap.tree(row) for i, row in base.carried.items()}
        if base.writer and generation is not None and isinstance(base, Continue):
            save(base.run_dir, generation, base.carried)
    if isinstance(policy, Inherit):  # the agents children start from
        policy.grow(remap, generation)


def survivors(state: EvolutionState) -> list[int]:
    """Indices of the genomes that survived into ``state`` from the generation before."""
    return [i for i, e in enumerate(state.lineage) if e["ops"] == ["survivor"]]


def _read_kept(run_dir: str, state: EvolutionState) -> dict[int, Row]:
    """The kept survivors' rows, read back from generation ``state.generation - 1``'s
    directory, where the loop wrote them (unchanged, if they were kept there already)."""
    generation = state.generation - 1
    kept = [i for i, f in enumerate(state.fitness) if f is not None]
    if not kept:
        return {}
    try:
        g = load_generation(run_dir, generation)
        out = {}
        for i in kept:
            actor = load_actor_arrays(run_dir, generation, i)
            ok = ~np.isnan(g.env_steps[i])
            out[i] = Row(float(state.fitness[i]), g.curves[i][ok], g.env_steps[i][ok], actor, g.train_curves[i][ok])
        return out
    except rundir.RunDirError as e:
        raise rundir.RunDirError(f"cannot resume the kept survivors from generation {generation}: {e}") from None


def save(run_dir: str, generation: int, carried: Carried) -> None:
    """Write the rows that generation ``generation`` continues from."""
    carried_rows.write_rows(rundir.survivors_path(run_dir, generation), carried)


def load(run_dir: str, generation: int, like_state) -> Carried:
    """Read what :func:`save` wrote; ``like_state`` (a population TrainState of the same
    config) gives the tree structure."""
    return carried_rows.read_rows(rundir.survivors_path(run_dir, generation),
                                  jax.tree.structure(state_rows.parts(like_state)))


def save_agents(run_dir: str, generation: int, agents: dict) -> None:
    """Write the agents generation ``generation``'s children start from ({row: agent})."""
    carried_rows.write_rows(rundir.inherit_path(run_dir, generation), agents)


def load_agents(run_dir: str, generation: int, like_state) -> dict:
    """Read what :func:`save_agents` wrote; ``like_state`` (a population TrainState of the
    same config) gives the tree structure."""
    return carried_rows.read_rows(rundir.inherit_path(run_dir, generation), jax.tree.structure(like_state.agent))
