"""The run store (rundir.py) and the checkpoint: one atomic write that never leaves a part
of a file, a lock that refuses a second run on a directory, config.json read by
config.from_dict, the evolution state round-tripping through checkpoint.json."""

import dataclasses
import errno
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from evojax_morph.store import checkpoint
from evojax_morph.store import rundir
from evojax_morph import files
from evojax_morph.store import lock as run_lock
from evojax_morph.store import generation
from evojax_morph.store import run_config
from evojax_morph.body import template
from evojax_morph import config as C
from evojax_morph import fields
from evojax_morph import errors
from evojax_morph.evolve.evolver import Evolver

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _full_disk_after(monkeypatch, nbytes: int):
    """os.write writes at most ``nbytes`` in all, then fails as a full disk does."""
    real, left = os.write, [nbytes]

    def write(fd, data):
        if left[0] <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = real(fd, bytes(data[: left[0]]))
        left[0] -= n
        return n

    monkeypatch.setattr(os, "write", write)


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "f.json"
    files.atomic_write(path, "old\n")
    _full_disk_after(monkeypatch, 10)
    with pytest.raises(OSError) as e:
        files.atomic_write(path, "new " * 1000)
    assert e.value.errno == errno.ENOSPC and e.value.filename == str(path)
    monkeypatch.undo()
    assert path.read_text() == "old\n" and os.listdir(tmp_path) == ["f.json"]


def test_writes_are_synced_to_disk(tmp_path, monkeypatch):
    synced, real = [], os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(os.readlink(f"/proc/self/fd/{fd}")), real(fd)))
    files.write_json(tmp_path / "a.json", {"x": 1})
    assert synced[0].startswith(str(tmp_path / ".a.json.")) and synced[1] == str(tmp_path)  # the file, then its dir
    assert json.loads((tmp_path / "a.json").read_text()) == {"x": 1}


def _evolver():
    cfg = C.preset("smoke")
    return Evolver(cfg.evolve, cfg.env.capacity)


def _state():
    state = _evolver().init(np.random.default_rng(0))  # as the loop saves it: with its template
    return dataclasses.replace(state, template=template.fit(state.population, C.preset("smoke").env.capacity))


def test_checkpoint_round_trip_and_a_full_disk_keeps_the_previous_one(tmp_path, monkeypatch):
    cap = C.preset("smoke").env.capacity
    state = _state()
    checkpoint.save(tmp_path, state)
    assert checkpoint.load(tmp_path, cap) == state
    ev = _evolver()
    nxt, _ = ev.ask(ev.tell(state, [1.0, -np.inf, 3.0, 2.0]))  # -inf (a rejected genome) may survive
    nxt = dataclasses.replace(nxt, template=template.TemplateSpec.full(cap))
    _full_disk_after(monkeypatch, 100)  # midway through the checkpoint
    with pytest.raises(OSError):
        checkpoint.save(tmp_path, nxt)
    monkeypatch.undo()
    assert checkpoint.load(tmp_path, cap) == state and os.listdir(tmp_path) == ["checkpoint.json"]
    checkpoint.save(tmp_path, nxt)
    assert checkpoint.load(tmp_path, cap) == nxt and checkpoint.completed(tmp_path) == 1


def test_a_checkpoint_without_a_template_means_the_full_capacity_template(tmp_path):
    """Runs from before fitted templates recorded none: they resume in the capacity's."""
    cap = C.preset("smoke").env.capacity
    checkpoint.save(tmp_path, _state())
    data = json.loads((tmp_path / "checkpoint.json").read_text())
    assert data["template"] == {"legs": 4, "segments": 3, "hinge": True, "ball": True, "sphere": True, "capsule": True,
                                "pattern": list(_state().template.pattern)}
    del data["template"]
    (tmp_path / "checkpoint.json").write_text(json.dumps(data))
    assert checkpoint.load(tmp_path, cap).template == template.TemplateSpec.full(cap)
    data["template"] = {"legs": 5, "segments": 3, "hinge": True, "ball": True, "sphere": True, "capsule": True}
    (tmp_path / "checkpoint.json").write_text(json.dumps(data))
    with pytest.raises(rundir.RunDirError, match="damaged checkpoint.*exceeds the capacity 4 x 3"):
        checkpoint.load(tmp_path, cap)


def test_a_checkpoint_of_another_format_is_refused_by_name(tmp_path):
    (tmp_path / "checkpoint.json").write_text(json.dumps({"format": "evojax-morph/checkpoint@0"}))
    with pytest.raises(rundir.RunDirError, match="format 'evojax-morph/checkpoint@0', which this version cannot read"):
        checkpoint.load(tmp_path, C.preset("smoke").env.capacity)
    (tmp_path / "checkpoint.json").write_text('{"format": ')
    with pytest.raises(rundir.RunDirError, match="damaged checkpoint"):
        checkpoint.load(tmp_path, C.preset("smoke").env.capacity)
    assert checkpoint.completed(tmp_path) == 0


def test_a_second_holder_of_the_lock_is_refused_and_a_dead_ones_lock_blocks_nothing(tmp_path):
    d = str(tmp_path / "run")
    with run_lock.lock(d):
        with pytest.raises(rundir.RunDirError, match=rf"{d}: another process \(pid {os.getpid()}\) is running this run"):
            with run_lock.lock(d):
                pass
        other = subprocess.run([sys.executable, "-c", f"from evojax_morph.store import lock\nwith lock.lock({d!r}): pass"],
                               cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert other.returncode != 0 and f"another process (pid {os.getpid()}) is running this run" in other.stderr
    # a process that held the lock and died (kill -9: no cleanup) leaves the file, not the lock
    dead = subprocess.run([sys.executable, "-c", f"import os\nfrom evojax_morph.store import lock\n"
                           f"with lock.lock({d!r}): os.kill(os.getpid(), 9)"], cwd=ROOT, timeout=60)
    assert dead.returncode == -9 and os.path.isfile(os.path.join(d, rundir.LOCK))
    with run_lock.lock(d):
        pass


def test_config_json_is_read_by_from_dict_everywhere(tmp_path):
    cfg = C.preset("smoke")
    run_config.write_config(tmp_path, cfg)
    data = run_config.read_config(tmp_path)
    assert run_config.load_config(tmp_path) == cfg
    assert run_config.env_config(data) == cfg.env and run_config.td3_config(data) == cfg.td3
    data["td3"]["batch_size"] = 0
    run_config.write_config(tmp_path, data)
    with pytest.raises(rundir.RunDirError, match=r"config.json: td3.batch_size: must be >= 1, got 0"):
        run_config.load_config(tmp_path)
    with pytest.raises(rundir.RunDirError, match=r"config.json: td3.batch_size"):
        run_config.td3_config(run_config.read_config(tmp_path), str(tmp_path / "config.json"))


def test_a_config_json_with_td3_fitness_still_reads_as_run_fitness(tmp_path):
    """td3.fitness and td3.fitness_k (a learner's fields until fitness became the selection
    rule run.fitness) in a run's older config.json: each old rule reads as the run.fitness
    that computes the same number, wherever the file is read; one that conflicts with a
    run.fitness beside it is refused with one line naming both."""
    cfg = C.preset("smoke")
    data = fields.to_dict(cfg)
    del data["run"]["fitness"], data["run"]["fitness_last"]
    for old, k, mode, last in (("max", 5, "max", 5), ("last", 5, "mean-last", 1), ("mean_last_k", 3, "mean-last", 3)):
        data["td3"].update(fitness=old, fitness_k=k)
        run_config.write_config(tmp_path, data)
        loaded = run_config.load_config(tmp_path)
        assert (loaded.run.fitness, loaded.run.fitness_last) == (mode, last), old
        assert loaded == dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, fitness=mode, fitness_last=last))
        assert run_config.td3_config(run_config.read_config(tmp_path)) == cfg.td3  # a section read drops them
    data["run"]["fitness"] = "mean-last"  # agrees with mean_last_k
    run_config.write_config(tmp_path, data)
    assert run_config.load_config(tmp_path).run.fitness == "mean-last"
    data["run"]["fitness"] = "max-trained"
    run_config.write_config(tmp_path, data)
    with pytest.raises(rundir.RunDirError) as e:
        run_config.load_config(tmp_path)
    assert str(e.value) == (f"{tmp_path / 'config.json'}: td3.fitness: no longer a field (run.fitness is used); this "
                            'config has td3.fitness "mean_last_k" with td3.fitness_k 3, which is run.fitness '
                            '"mean-last", but run.fitness is "max-trained": set run.fitness instead')
    with pytest.raises(errors.ConfigError, match=r'^td3.fitness: no longer a field .*got "median"$'):
        C.resolve("smoke", {"td3": {"fitness": "median"}}, {})


@pytest.mark.parametrize("kw, message", [
    ({"run.fitness": "best"}, "run.fitness: must be 'max', 'max-trained' or 'mean-last', got 'best'"),
    ({"run.fitness": "max-trained", "td3.warmup_steps": 600},
     "run.fitness: max-trained counts only evaluations after the warm-up, but generation 0 trains 600 env steps "
     "per body and td3.warmup_steps is 600: no evaluation would count"),
    ({"run.fitness": "mean-last", "run.fitness_last": 300},
     "run.fitness_last: must be <= td3.history_length (256), the evaluations kept per body, got 300"),
    ({"run.fitness_last": 0}, "run.fitness_last: must be >= 1, got 0"),
])
def test_a_fitness_rule_that_cannot_work_is_refused(kw, message):
    with pytest.raises(errors.ConfigError) as e:
        C.resolve("smoke", None, kw)
    assert str(e.value) == message


def test_fitness_csv_says_where_each_fitness_came_from_and_older_files_still_read(tmp_path):
    """fitness.csv: fitness_step and t0_return as given (or read off the curves); a
    generation written before the two columns reads the same from its curves."""
    from evojax_morph.body import genome as G
    from evojax_morph.view import query

    run_config.write_config(tmp_path, C.preset("smoke"))
    curves = np.array([[4.0, 2.0, 3.0], [-1.0, 5.0, np.nan]])
    steps = np.array([[0, 200, 400], [0, 200, np.nan]])
    lineage = [{"index": i, "parents": [], "ops": ["init"]} for i in range(2)]
    actors = {"w": np.zeros((2, 3))}
    physics = C.preset("smoke").env.physics
    generation.write_generation(tmp_path, generation.GenerationRecord(
        0, [G.ant(), G.ant()], [3.0, 5.0], None, curves, steps, lineage, [400, 200], [4.0, -1.0], actors=actors), physics)
    text = open(tmp_path / "gen_000" / "fitness.csv").read()
    assert text.splitlines() == ["individual,fitness,role,fitness_step,t0_return", "0,3.0,evolved,400,4.0",
                                 "1,5.0,evolved,200,-1.0"]
    g = generation.load_generation(tmp_path, 0)
    np.testing.assert_array_equal(g.fitness_step, [400, 200])
    np.testing.assert_array_equal(g.t0_return, [4.0, -1.0])
    # as a run before the columns wrote it (fitness the maximum, t = 0 included)
    generation.write_generation(tmp_path, generation.GenerationRecord(
        0, [G.ant(), G.ant()], [4.0, 5.0], None, curves, steps, lineage, actors=actors), physics)
    path = tmp_path / "gen_000" / "fitness.csv"
    rows = [line.split(",")[:3] for line in open(path).read().splitlines()]
    path.write_text("\n".join(",".join(r) for r in rows) + "\n")
    assert path.read_text().startswith("individual,fitness,role\n0,4.0,evolved\n")
    g = generation.load_generation(tmp_path, 0)
    np.testing.assert_array_equal(g.fitness_step, [0, 200])
    np.testing.assert_array_equal(g.t0_return, [4.0, -1.0])
    pop = query.population(tmp_path, 0)
    assert [(r["fitness_step"], r["t0_return"]) for r in pop] == [(0, 4.0), (200, -1.0)]
    s = query.summary(tmp_path)[0]
    assert (s["trained"], s["never_beat_t0"]) == (2, 1)


def test_a_generation_record_travels_whole_and_refuses_what_does_not_fit(tmp_path):
    """What the loop hands to the store comes back from load_generation field for field (the
    template included, the actors left on disk); a record that does not fit together is a
    ValueError naming the field, and a record read back cannot be written over its own run."""
    from evojax_morph.body import genome as G

    run_config.write_config(tmp_path, C.preset("smoke"))
    spec = template.fit([G.ant()], C.preset("smoke").env.capacity)
    curves, steps = np.array([[4.0, 2.0], [-1.0, np.nan]]), np.array([[0, 200], [0, np.nan]])
    lineage = [{"index": i, "parents": [], "ops": ["init"]} for i in range(2)]
    record = generation.GenerationRecord(3, [G.ant(), G.ant()], [4.0, -1.0], ["evolved", "baseline:ant"], curves, steps,
                                         lineage, [0, 0], [4.0, -1.0], spec, {"layer/w": np.ones((2, 3))})
    generation.write_generation(tmp_path, record, C.preset("smoke").env.physics)
    back = generation.load_generation(tmp_path, 3)
    for name in ("generation", "genomes", "roles", "lineage", "template"):
        assert getattr(back, name) == getattr(record, name), name
    for name in ("fitness", "curves", "env_steps", "fitness_step", "t0_return"):
        np.testing.assert_array_equal(getattr(back, name), getattr(record, name), err_msg=name)
    assert back.actors is None and back.run_dir == str(tmp_path)
    np.testing.assert_array_equal(generation.load_actor_arrays(tmp_path, 3, 1)["layer/w"], np.ones(3))
    with pytest.raises(ValueError, match="holds no actors"):
        generation.write_generation(tmp_path, back, C.preset("smoke").env.physics)

    def bad(**change):
        fields_ = dict(generation=0, genomes=[G.ant(), G.ant()], fitness=[1.0, 2.0], roles=None, curves=curves,
                       env_steps=steps, lineage=lineage, actors={"w": np.zeros((2, 1))})
        with pytest.raises(ValueError) as e:
            generation.GenerationRecord(**{**fields_, **change})
        return str(e.value)

    assert "fitness has shape (3,), expected (2,)" in bad(fitness=[1.0, 2.0, 3.0])
    assert "curves has shape (3, 2)" in bad(curves=np.zeros((3, 2)))
    assert "env_steps has shape (3,)" in bad(env_steps=[0, 1, 2])
    assert "1 lineage entries" in bad(lineage=lineage[:1])
    assert "bad role 'a,b'" in bad(roles=["evolved", "a,b"])
    assert "t0_return has shape (1,)" in bad(t0_return=[0.0])
    assert "actor param 'w' has shape (3, 1)" in bad(actors={"w": np.zeros((3, 1))})
    assert "no genomes" in bad(genomes=[])
