"""The line a run ends with when it stops early (Ctrl-C, its grace period, a second Ctrl-C),
said by one owner (``loop.stopping.stopped_line``) from what the checkpoint holds, and never by
two threads at once. Fast: the real command is only run up to its first compile."""

import os
import signal
import subprocess
import sys
import textwrap
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}


def _script(code: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=ROOT, env=ENV, capture_output=True,
                          text=True, timeout=timeout)


def test_ctrl_c_during_generation_0s_compile_says_no_generation_was_completed(tmp_path):
    """``JAX_ENABLE_COMPILATION_CACHE=false python -m evojax_morph.train --run-dir DIR``, Ctrl-C
    while generation 0 compiles: the grace period ends the process, and its line says no
    generation was completed (it said "the completed generations are saved")."""
    from evojax_morph.cli.ctrl_c import STOP_GRACE_S

    run_dir = str(tmp_path / "run")
    proc = subprocess.Popen([sys.executable, "-m", "evojax_morph.train", "--run-dir", run_dir], cwd=ROOT,
                            env={**ENV, "JAX_ENABLE_COMPILATION_CACHE": "false"}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    for line in proc.stdout:  # no terminal: one line when generation 0 starts compiling
        if "gen 0 (1 of 2): compiling" in line:
            break
    proc.send_signal(signal.SIGINT)
    t = time.time()
    out, err = proc.communicate(timeout=STOP_GRACE_S + 60)
    assert proc.returncode == 130 and time.time() - t < STOP_GRACE_S + 30, err
    last = err.strip().splitlines()[-1]
    assert last == (f"quitting now (no evaluation chunk ended within {STOP_GRACE_S:.0f} s): no generation was "
                    f"completed yet; continue with python -m evojax_morph.train --resume {run_dir} (it starts "
                    "generation 0 again)"), err
    assert "completed generations are saved" not in err + out


def test_a_chunk_that_ends_after_ctrl_c_leaves_the_stop_to_the_run(tmp_path):
    """Ctrl-C late in a chunk: the chunk ends (its progress line comes after the request) and the
    run stops there, however long it then takes to leave; the grace period must not quit too and
    say that no chunk ended. The run's own line alone is said, with what the checkpoint holds."""
    code = f"""
        import dataclasses, os, signal, time
        from evojax_morph.cli.ctrl_c import CtrlC
        from evojax_morph import config as C
        from evojax_morph.evolve.evolver import Evolver
        from evojax_morph.store import checkpoint
        import numpy as np
        cfg = C.preset("smoke")
        state = Evolver(cfg.evolve, cfg.env.capacity).init(np.random.default_rng(0))
        checkpoint.save({str(tmp_path)!r}, dataclasses.replace(state, generation=1))
        c = CtrlC({str(tmp_path)!r}, 2, grace=0.5)
        c.install()
        c.boundary(1)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)
        assert c.boundary(1, 2, 3)  # chunk 2 of 3 ends after the request: the run stops here
        time.sleep(2.0)  # the run takes longer than the grace period to leave
        print(c.line("interrupted"), flush=True)
    """
    out = _script(code)
    assert out.returncode == 0, out.stderr
    assert "quitting now" not in out.stderr, out.stderr
    assert out.stdout.strip() == (f"interrupted: 1/2 generations are saved; continue with python -m evojax_morph.train "
                                  f"--resume {tmp_path}"), out.stdout


def test_every_early_end_is_said_from_the_checkpoint(tmp_path):
    """One owner for the sentence: nothing saved (no checkpoint: no --resume offered), generation
    0's checkpoint (none completed), and N of the run's generations."""
    from evojax_morph.loop import stopping

    d = str(tmp_path)
    assert stopping.stopped_line(d, 3, "interrupted", "continue") == "interrupted: nothing of the run was saved"
    with open(os.path.join(d, "checkpoint.json"), "w") as f:
        f.write('{"generation": 0}')
    assert stopping.stopped_line(d, 3, "x", "continue") == ("x: no generation was completed yet; continue (it starts "
                                                             "generation 0 again)")
    with open(os.path.join(d, "checkpoint.json"), "w") as f:
        f.write('{"generation": 2}')
    assert stopping.stopped_line(d, 3, "x", "continue") == "x: 2/3 generations are saved; continue"
