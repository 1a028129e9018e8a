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

from evojax_morph import checkpoint, rundir, template
from evojax_morph import config as C
from evojax_morph.evolve import Evolver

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
    rundir.atomic_write(path, "old\n")
    _full_disk_after(monkeypatch, 10)
    with pytest.raises(OSError) as e:
        rundir.atomic_write(path, "new " * 1000)
    assert e.value.errno == errno.ENOSPC and e.value.filename == str(path)
    monkeypatch.undo()
    assert path.read_text() == "old\n" and os.listdir(tmp_path) == ["f.json"]


def test_writes_are_synced_to_disk(tmp_path, monkeypatch):
    synced, real = [], os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(os.readlink(f"/proc/self/fd/{fd}")), real(fd)))
    rundir.write_json(tmp_path / "a.json", {"x": 1})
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
    assert data["template"] == {"legs": 4, "segments": 3, "hinge": True, "ball": True, "sphere": True, "capsule": True}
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
    with rundir.lock(d):
        with pytest.raises(rundir.RunDirError, match=rf"{d}: another process \(pid {os.getpid()}\) is running this run"):
            with rundir.lock(d):
                pass
        other = subprocess.run([sys.executable, "-c", f"from evojax_morph import rundir\nwith rundir.lock({d!r}): pass"],
                               cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert other.returncode != 0 and f"another process (pid {os.getpid()}) is running this run" in other.stderr
    # a process that held the lock and died (kill -9: no cleanup) leaves the file, not the lock
    dead = subprocess.run([sys.executable, "-c", f"import os\nfrom evojax_morph import rundir\n"
                           f"with rundir.lock({d!r}): os.kill(os.getpid(), 9)"], cwd=ROOT, timeout=60)
    assert dead.returncode == -9 and os.path.isfile(os.path.join(d, rundir.LOCK))
    with rundir.lock(d):
        pass


def test_config_json_is_read_by_from_dict_everywhere(tmp_path):
    cfg = C.preset("smoke")
    rundir.write_config(tmp_path, cfg)
    data = rundir.read_config(tmp_path)
    assert rundir.load_config(tmp_path) == cfg
    assert rundir.env_config(data) == cfg.env and rundir.td3_config(data) == cfg.td3
    data["td3"]["batch_size"] = 0
    rundir.write_config(tmp_path, data)
    with pytest.raises(rundir.RunDirError, match=r"config.json: td3.batch_size: must be >= 1, got 0"):
        rundir.load_config(tmp_path)
    with pytest.raises(rundir.RunDirError, match=r"config.json: td3.batch_size"):
        rundir.td3_config(rundir.read_config(tmp_path), str(tmp_path / "config.json"))
