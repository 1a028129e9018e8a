"""What a run that ends early says it left: :func:`saved` (from the checkpoint, the one record of
it) and :func:`stopped_line`, the words of every such line (Ctrl-C at a chunk's end, its grace
period, a second Ctrl-C, a failed write, ``--max-wall``); :func:`budget_reached` (a ``--max-wall``
stop's exit code and line, recorded in ``RUN/max_wall.json`` through ``store/max_wall.py``) and
:func:`refusal` (a resumed job refused at once when its generation cannot finish within its
budget). The stop signal itself, ``StopRequest`` and ``Budget``, is ``evojax_morph.stop``'s.
"""

from __future__ import annotations

import os

from evojax_morph.errors import EXIT_BUDGET, EXIT_TOO_LONG
from evojax_morph.stop import Budget, advised, writes_run_dir
from evojax_morph.store import checkpoint, max_wall, paused, rundir


NOTHING = "nothing of the run was saved"


def saved(run_dir: str, generations: int) -> str:
    """What a run that ended early has kept, read from its checkpoint (a new run writes generation
    0's at its start, so only a run stopped before that has none): ``1/2 generations are saved``,
    ``no generation was completed yet`` or :data:`NOTHING`."""
    if not os.path.isfile(rundir.run_file(run_dir, rundir.CHECKPOINT)):
        return NOTHING
    done = checkpoint.completed(run_dir)
    return f"{done}/{generations} generations are saved" if done else "no generation was completed yet"


def paused_chunks(run_dir: str) -> int:
    """The evaluation chunks of the generation in progress that its saved training state holds
    (``gen_GGG/paused.npz``, which ``--resume`` continues from), 0 where there is none."""
    if not os.path.isfile(rundir.run_file(run_dir, rundir.CHECKPOINT)):
        return 0
    path = os.path.join(rundir.gen_dir(run_dir, checkpoint.completed(run_dir)), rundir.PAUSED)
    try:
        return int(paused.read_meta(path).get("chunks", 0)) if os.path.isfile(path) else 0
    except (OSError, ValueError, KeyError):  # a damaged file: the generation starts over
        return 0


def _continues(run_dir: str) -> str:
    k = paused_chunks(run_dir)
    return f" (generation {checkpoint.completed(run_dir)} continues after its chunk {k})" if k else ""


def stopped_line(run_dir: str, generations: int, why: str, hint: str) -> str:
    """``WHY: WHAT WAS SAVED; HINT``, the one line of a run that ended early; ``hint`` (the command
    that continues it) is left out when nothing was saved, as ``--resume`` would refuse the directory."""
    what = saved(run_dir, generations)
    if what == NOTHING:
        return f"{why}: {what}"
    if paused_chunks(run_dir):
        return f"{why}: {what}; {hint}{_continues(run_dir)}"
    return f"{why}: {what}; {hint}" + (" (it starts generation 0 again)" if "no generation" in what else "")


def _needs(seconds) -> str:
    return "" if seconds is None else f" (one job needs about {seconds:.0f} s for it)"


def _larger(fits) -> str:
    return "a larger --max-wall" if fits is None else f"--max-wall {fits} or more (a budget it fits)"


def budget_reached(run_dir: str, budget: Budget, total, hint, in_chunk: bool = False) -> tuple[int, str]:
    """After a --max-wall stop (``in_chunk``: the watchdog's, in the middle of a chunk): the exit
    code and the one line to say; ``hint(max_wall)`` is the command that continues the run
    (``cli.ctrl_c.CtrlC.hint``). A stop inside a generation is recorded in ``RUN/max_wall.json``; when the
    last job with at least this budget stopped in the same generation too (so this one
    completed none), the generation cannot finish in such a job: EXIT_TOO_LONG.

    The command advised is one that can work: this budget, unless the generation stopped in
    does not fit it; then a budget it fits, from this job's estimate with a margin
    (:func:`advised`). A job that completed no generation stopped where a job as fast with
    the same budget would stop again, so it is always advised a larger one."""
    done, used, seconds = checkpoint.completed(run_dir), budget.used(), budget.seconds
    kept = saved(run_dir, total)
    if budget.chunk == 0 and not in_chunk:  # before a generation started
        return EXIT_BUDGET, (f"budget reached: {kept}; the next generation's first "
                             f"evaluation chunk (about {budget.next_s:.0f} s) would end past --max-wall {seconds:g} s "
                             f"({used:.0f} s used); {hint(seconds)}")
    gen = f"generation {done}"
    est, worst = budget.generation_s(), budget.fitting_s()
    fits = advised(worst) if worst is not None and (worst > seconds or budget.completed == 0) else None
    fits = fits if fits is None or fits > seconds else advised(seconds)  # never the same or a smaller one
    last, kept_chunks = max_wall.read(run_dir), paused_chunks(run_dir)
    # a job that saved the generation's state further than the last one got is progress, not a strike
    progressed = kept_chunks > (last or {}).get("chunks_kept", 0)
    again = (last is not None and last["generation"] == done and last.get("max_wall_s", 0) >= seconds
             and not progressed)
    strikes = last["strikes"] + 1 if again else 1
    if writes_run_dir() and os.path.isfile(rundir.run_file(run_dir, rundir.CHECKPOINT)):
        max_wall.write(run_dir, {
            "generation": done, "max_wall_s": seconds, "strikes": strikes,
            "generation_s": est, "fits_max_wall_s": fits, "chunks_done": budget.chunk, "chunks": budget.chunks,
            "chunks_kept": kept_chunks, "used_s": round(used, 3)})
    if strikes >= 2:
        return EXIT_TOO_LONG, (f"error: {gen} cannot finish within --max-wall {seconds:g} s: {strikes} jobs in a row "
                               f"stopped in it{_needs(est)}; {kept}; give "
                               f"{_larger(fits)} or more --devices")
    if in_chunk:
        where = (f"during its evaluation chunk {budget.chunk + 1} of {budget.chunks}" if budget.chunks else
                 "before its first evaluation chunk ended")
    else:
        where = f"after {budget.chunk} of its {budget.chunks} evaluation chunks"
    note, advice = "", hint(seconds)
    if kept_chunks:  # its state is saved: the next job continues it, whatever its length
        return EXIT_BUDGET, (f"budget reached (--max-wall {seconds:g} s, {used:.0f} s used): {kept}; {gen} stopped "
                             f"{where}, its training state saved; {hint(seconds)} (it continues after chunk "
                             f"{kept_chunks})")
    if budget.completed == 0 and (est is None or est > seconds):
        note = (f"; it needs {'more than' if est is None else 'about'} {max(est or 0, used):.0f} s in one job, "
                f"more than the budget, so a job no faster than this one never finishes it")
    if fits is not None:
        advice = f"{hint(fits)} (a budget it fits, from this job's estimate)"
    elif budget.completed == 0:  # how long it needs is unknown, but more than this budget
        advice = f"{hint(advised(2 * max(used, seconds)))} (more than twice this budget: how long the generation needs is not known yet)"
    return EXIT_BUDGET, (f"budget reached (--max-wall {seconds:g} s, {used:.0f} s used): {kept}; {gen} stopped "
                         f"{where} and is trained again from its start{note}; {advice}")


def refusal(run_dir: str, seconds: float) -> str | None:
    """The line refusing a resumed job of ``seconds`` at once: two jobs in a row with at least
    that budget stopped in the generation the checkpoint is at (RUN/max_wall.json)."""
    last, done = max_wall.read(run_dir), checkpoint.completed(run_dir)
    if last is None or last["generation"] != done or last["strikes"] < 2 or seconds > last.get("max_wall_s", 0):
        return None
    fits = last.get("fits_max_wall_s")
    fits = fits if isinstance(fits, int) and fits > seconds else None
    return (f"error: generation {done} cannot finish within --max-wall {seconds:g} s: "
            f"{last['strikes']} jobs in a row stopped in it{_needs(last.get('generation_s'))}; give "
            f"{_larger(fits)}, more --devices, or no --max-wall")
