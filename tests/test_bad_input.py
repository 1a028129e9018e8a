"""Bad input to every command (train, render, report, mjcf, pack, unpack), run as
``python -m evojax_morph.X`` and as ``python -m evojax_morph X``: one line ``error: ...``
naming the file or field, exit 2, no traceback, nothing created, and the request checked
before the work it asks for (rendering, the OpenGL backend, JAX).

Nothing here trains or compiles: the run directory is written by hand (a config, two
generations of Ants with made-up actors), which is all these checks read.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from evojax_morph import config as C
from evojax_morph import fields
from evojax_morph import errors
from evojax_morph.body import genome as G
from evojax_morph.store import rundir as R
from evojax_morph.store import generation
from evojax_morph.store import run_config

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
ANT = os.path.join(ROOT, "evojax_morph", "assets", "ant.json")
# a folder no one can create files in, root included (os.access would say root can)
UNWRITABLE = "/proc/no-such-folder"
needs_proc = pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc (an unwritable place)")

MODULES = {"train": "evojax_morph.train", "render": "evojax_morph.render", "report": "evojax_morph.report",
           "mjcf": "evojax_morph.mjcf"}


def _run(command: str, *args, via: str = "module", env=None) -> subprocess.CompletedProcess:
    """``python -m evojax_morph.COMMAND ARGS`` (via module) or ``python -m evojax_morph COMMAND ARGS``."""
    head = ["-m", MODULES[command]] if via == "module" else ["-m", "evojax_morph", command]
    return subprocess.run([sys.executable, *head, *args], cwd=ROOT, env={**ENV, **(env or {})},
                          capture_output=True, text=True, timeout=120)


def _one_line(p, *needles) -> str:
    """The process failed with exit 2 and one line ``error: ...`` holding every needle."""
    lines = p.stderr.splitlines()
    assert p.returncode == 2 and "Traceback" not in p.stderr, (p.returncode, p.stderr)
    assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def _err(capsys, *needles) -> str:
    """The same for a command's main() called here: one line on stderr with every needle."""
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err, err
    for n in needles:
        assert n in err, (n, err)
    return err


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> str:
    """Two generations of two Ants, smoke config; the actors are stand-ins (no JAX): only a
    replay would read them, and every request here fails before one."""
    d = str(tmp_path_factory.mktemp("bad_input") / "run")
    cfg = C.preset("smoke")
    run_config.write_config(d, fields.to_dict(cfg))
    lineage = [{"index": i, "parents": [], "ops": ["init"]} for i in range(2)]
    for gen in range(2):
        record = generation.GenerationRecord(gen, [G.ant(), G.ant()], [1.0, 2.0], None, np.array([[1.0], [2.0]]), [100],
                                             lineage, actors={"layer/w": np.zeros((2, 3))})
        generation.write_generation(d, record, cfg.env.physics)
    return d


def _listing(d: str) -> list[str]:
    return sorted(os.path.relpath(os.path.join(r, f), d) for r, ds, fs in os.walk(d) for f in fs + ds)


# ---------------------------------------------------------------------------------------
# train: --config files, --run-dir, --devices, and the files a resume reads


@pytest.mark.parametrize("via", ["module", "package"])
@pytest.mark.parametrize("content, kind", [(b"[1, 2]", "a list"), (b'"walk"', "a string"), (b"null", "null"),
                                           (b"3", "a number")])
def test_a_config_file_must_hold_an_object(tmp_path, via, content, kind):
    path = tmp_path / "l.json"
    path.write_bytes(content)
    run = tmp_path / "run"
    p = _run("train", "--config", str(path), "--run-dir", str(run), via=via)
    _one_line(p, str(path), "the top level must be a JSON object", f"got {kind}")
    assert not run.exists()


@pytest.mark.parametrize("via", ["module", "package"])
def test_a_config_file_that_is_not_utf8(tmp_path, via):
    path = tmp_path / "b.json"
    path.write_bytes(b'{"run": "\xff\xfe"}')
    p = _run("train", "--config", str(path), "--run-dir", str(tmp_path / "run"), via=via)
    _one_line(p, str(path), "not a UTF-8 text file")
    assert not (tmp_path / "run").exists()


def test_a_config_files_other_mistakes_name_the_file(tmp_path):
    from evojax_morph.cli import train as cli

    deep = tmp_path / "deep.json"
    deep.write_text('{"a": ' + "[" * 100_000)
    big = tmp_path / "big.json"
    big.write_text('{"run": {"seed": ' + "9" * 5000 + "}}")
    for path in (deep, big, tmp_path):  # nested too deep, a number too long, a directory
        with pytest.raises(errors.ConfigError) as e:
            C.load_file(str(path))
        assert e.value.path == str(path) and "\n" not in str(e.value)
    assert cli.main(["--config", str(big), "--run-dir", str(tmp_path / "run")]) == 2
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("content, needle", [
    ('{"td3": {"batchsize": 512}}', "td3.batchsize: unknown field (did you mean td3.batch_size? allowed: "),
    ('{"evolve": {"populaton": 8}}', "evolve.populaton: unknown field (did you mean evolve.population? allowed: "),
    ('{"env": {"capacity": {"max_leg": 8}}}', "env.capacity.max_leg: unknown field (did you mean "
                                              "env.capacity.max_legs? allowed: max_legs, max_segments)"),
    ('{"tdd3": {}}', "tdd3: unknown field (did you mean td3? allowed: run, env, td3, evolve)"),
    ('{"zzz": 1}', "zzz: unknown field (allowed: run, env, td3, evolve)")])
def test_an_unknown_field_in_a_config_file_names_the_closest(tmp_path, content, needle):
    """As a mistyped option on the command line names the closest option, so does a field of
    a --config file (and of a genome file, tests/test_genome.py)."""
    path = tmp_path / "c.json"
    path.write_text(content)
    _one_line(_run("train", "--config", str(path), "--run-dir", str(tmp_path / "run")), needle)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("content, needle", [(b"[1]", "genome: must be an object, got a list"),
                                             (b"\xff\xfe", "cannot read genome file")])
def test_a_seed_genome_file_is_named(tmp_path, capsys, content, needle):
    from evojax_morph.cli import train as cli

    path = tmp_path / "seed.json"
    path.write_bytes(content)
    assert cli.main(["--evolve.seed_genomes", json.dumps([str(path)]), "--run-dir", str(tmp_path / "run")]) == 2
    _err(capsys, "evolve.seed_genomes[0]", str(path), needle)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("name", [R.CONFIG, R.CHECKPOINT])
@pytest.mark.parametrize("content, needle", [(b"[1, 2]", "object"), (b"\xff\xfe", "utf-8"), (b"null", "object")])
def test_a_resumed_runs_files_are_named(tmp_path, capsys, name, content, needle):
    from evojax_morph.cli import train as cli

    d = tmp_path / "run"
    run_config.write_config(d, fields.to_dict(C.preset("smoke")))
    (d / name).write_bytes(content)
    before = _listing(str(d))
    assert cli.main(["--resume", str(d)]) == 2
    _err(capsys, str(d / name), needle)
    assert _listing(str(d)) == before


@needs_proc
@pytest.mark.parametrize("via", ["module", "package"])
def test_a_run_directory_that_cannot_be_made_is_named_before_anything_runs(tmp_path, via):
    """--run-dir where nothing can be created, a file, a folder under a file: one line naming
    it in a fraction of a second (not once JAX is up, and not "the completed generations are
    saved", which nothing was)."""
    afile = tmp_path / "afile"
    afile.write_text("x")
    for run, needle in [(f"{UNWRITABLE}/run", "cannot be created in /proc"), (str(afile), "is not a directory"),
                        (str(afile / "run"), f"({afile} is not a directory)")]:
        t = time.time()
        p = _run("train", "--run-dir", run, via=via)
        line = _one_line(p, run, "run directory")
        assert needle in line and "saved" not in line and "--resume" not in line, line
        assert p.stdout == "" and time.time() - t < 30
    assert afile.read_text() == "x" and sorted(os.listdir(tmp_path)) == ["afile"]


def test_run_directories_that_are_no_place_for_a_run(tmp_path):
    """An empty --run-dir or --resume (which read as "not given": a smoke run into runs/), a
    path whose '..' follows a folder that does not exist (an IndexError once), and an existing
    folder of other files: one line each, nothing created, the other files untouched."""
    (tmp_path / "afile").write_text("x")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("y")
    dotdot = str(tmp_path / "missing" / ".." / "afile")
    for args, needles in [(["--run-dir", ""], ["--run-dir", "empty"]), (["--resume", ""], ["--resume", "empty"]),
                          (["--run-dir", dotdot], [dotdot, f"'..' follows {tmp_path / 'missing'}"]),
                          (["--run-dir", str(tmp_path / "notes")], ["holds other files (todo.txt) and no run"])]:
        p = _run("train", *args)
        _one_line(p, *needles)
        assert p.stdout == "", p.stdout  # no "run directory: runs/smoke-..." either
    assert sorted(os.listdir(tmp_path)) == ["afile", "notes"] and os.listdir(tmp_path / "notes") == ["todo.txt"]


def test_run_directory_checks_come_before_jax(tmp_path):
    code = ("import json, sys\nfrom evojax_morph.cli import train as cli\n"
            f"rc = cli.main(['--run-dir', {str(tmp_path / 'f' / 'run')!r}])\n"
            "print(json.dumps([rc, 'jax' in sys.modules]))")
    (tmp_path / "f").write_text("")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=120)
    assert json.loads(p.stdout.splitlines()[-1]) == [2, False], p


def test_more_devices_than_there_are_is_one_line_and_creates_nothing(tmp_path):
    """--devices 5 with the one CPU device: refused once JAX says how many there are, before
    the run directory exists (it used to leave config.json, checkpoint.json and .lock)."""
    run = tmp_path / "run"
    p = _run("train", "--devices", "5", "--run-dir", str(run))
    _one_line(p, "run.devices", "asks for 5 devices, but 1 cpu device is visible")
    assert not run.exists() and "run directory:" not in p.stdout


def test_a_write_failure_says_what_was_saved(tmp_path, monkeypatch, capsys):
    """An OSError from the run itself (here: a stub) says how to resume only where a
    checkpoint exists, and how many generations it holds (none here: the stub fails in
    generation 0); otherwise that nothing was saved."""
    import errno

    from evojax_morph.store import checkpoint
    from evojax_morph.cli import train as cli
    from evojax_morph.loop import evolution

    monkeypatch.setattr(cli, "gl_off_if_unusable", lambda: None)  # its note is not what this is about
    monkeypatch.setattr(evolution, "check_devices", lambda devices: None)
    saved = []

    def fails(cfg, run_dir, resume=False, stop=None):
        if saved:  # as evolution.run's start does: config.json and generation 0's checkpoint
            run_config.write_config(run_dir, cfg)
            checkpoint.save(run_dir, _state(cfg))
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), run_dir)

    monkeypatch.setattr(evolution, "run", fails)
    d = str(tmp_path / "run")
    assert cli.main(["--run-dir", d]) == 1
    err = _err(capsys, "No space left on device", "nothing of the run was saved")
    assert "--resume" not in err
    saved.append(True)
    d2 = str(tmp_path / "run2")
    assert cli.main(["--run-dir", d2]) == 1
    _err(capsys, "No space left on device", "no generation was completed yet", f"--resume {d2}")


def _state(cfg):
    from evojax_morph.evolve.evolver import Evolver

    return Evolver(cfg.evolve, cfg.env.capacity).init(np.random.default_rng(0))


# ---------------------------------------------------------------------------------------
# mjcf


@pytest.mark.parametrize("via", ["module", "package"])
@pytest.mark.parametrize("content, needle", [(b"[1, 2]", "must be an object, got a list"),
                                             (b'{"x": \xff}', "cannot read genome file"),
                                             (b'{"format": "evojax-morph/genome@1", "body": 3, "legs": []}', "body")])
def test_mjcf_names_the_genome_file(tmp_path, via, content, needle):
    path = tmp_path / "g.json"
    path.write_bytes(content)
    _one_line(_run("mjcf", str(path), via=via), f"{path}: ", needle)


def test_mjcf_refuses_more_than_the_capacity(tmp_path):
    """docs/genome.md: more legs or segments than the capacity are refused, by mjcf too: the
    capacity a run's env.capacity gives (--capacity, default 6x4), and --padded within it;
    each one line naming the option (and the run's) that makes room."""
    eight = tmp_path / "eight.json"
    G.save(G.ant().replace(legs=G.ant().legs * 2), eight)
    _one_line(_run("mjcf", str(eight)), f"{eight}: legs: 8 legs exceed the capacity of 6 (raise it: --capacity 8x4; "
                                         "a run needs --env.capacity.max_legs 8)")
    p = _run("mjcf", str(eight), "--capacity", "8x4")
    assert p.returncode == 0 and p.stdout.count("<body name=\"leg") >= 8 and p.stderr == "", p.stderr
    _one_line(_run("mjcf", ANT, "--padded", "9x9"),
              "--padded 9x9: larger than the capacity 6x4 (a run's env.capacity; --capacity 9x9 for a run that raised it)")
    assert _run("mjcf", ANT, "--padded", "9x9", "--capacity", "9x9").returncode == 0
    _one_line(_run("mjcf", ANT, "--padded", "3x2"), "legs: 4 legs exceed the capacity of 3 (raise it: --padded 4x2)")
    _one_line(_run("mjcf", ANT, "--capacity", "4x1", via="package"),
              "legs[0].segments: 2 segments exceed the capacity of 1 (raise it: --capacity 4x2; a run needs "
              "--env.capacity.max_segments 2)")
    for bad in ("0x4", "4x-1"):
        _one_line(_run("mjcf", ANT, "--capacity", bad), f"--capacity: legs and segments must be >= 1, got '{bad}'")
    _one_line(_run("mjcf", ANT, "--capacity", "six"), "--capacity: must look like 6x4")


def test_a_seed_genome_beyond_the_capacity_names_the_option(tmp_path, capsys):
    from evojax_morph.cli import train as cli

    assert cli.main(["--evolve.seed_genomes", "ant", "--env.capacity.max_legs", "3", "--evolve.init_legs", "[1, 3]",
                     "--run-dir", str(tmp_path / "run")]) == 2
    _err(capsys, "evolve.seed_genomes[0]: ant: legs: 4 legs exceed the capacity of 3 (env.capacity.max_legs: raise it "
                 "with --env.capacity.max_legs 4)")
    assert not (tmp_path / "run").exists()


@needs_proc
@pytest.mark.parametrize("via", ["module", "package"])
def test_mjcf_output_is_checked_first(tmp_path, via):
    afile = tmp_path / "afile"
    afile.write_text("x")
    for out, needle in [(f"{UNWRITABLE}/ant.xml", f"its folder {UNWRITABLE} cannot be created in /proc"),
                        (str(tmp_path), "is a directory"), (str(afile / "ant.xml"), "is not a directory")]:
        _one_line(_run("mjcf", ANT, "-o", out, via=via), out, needle)
    # a bad genome and a bad output: the output is what is checked first (no compile for nothing)
    _one_line(_run("mjcf", str(afile), "-o", str(tmp_path), via=via), "is a directory")
    assert sorted(os.listdir(tmp_path)) == ["afile"]
    out = tmp_path / "new" / "dir" / "ant.xml"  # missing folders are made, as report's and pack's
    p = _run("mjcf", ANT, "-o", str(out), via=via)
    assert p.returncode == 0 and out.read_text().startswith("<mujoco"), p.stderr


# ---------------------------------------------------------------------------------------
# render and report: the request (run directory, generation, individual, output) before the
# OpenGL backend and before any rendering


@pytest.fixture
def broken_gl(monkeypatch):
    """MUJOCO_GL=osmesa without its library (a name that does not exist stands in for it)."""
    from evojax_morph.view import gl

    monkeypatch.setitem(gl.GL_LIBRARIES, "osmesa", "NoSuchGLLibraryForTests")
    monkeypatch.setitem(gl.GL_LIBRARIES, "egl", "NoSuchGLLibraryForTests")
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)


@needs_proc
def test_render_checks_the_request_before_the_gl_backend(run_dir, tmp_path, broken_gl, capsys):
    from evojax_morph.cli import render

    afile = tmp_path / "afile"
    afile.write_text("x")
    cases = [([str(tmp_path / "nope")], "not a run directory (no such directory)"),
             ([str(afile)], "not a run directory (it is not a directory)"),
             ([str(tmp_path)], "not a run directory (no config.json)"),
             ([run_dir, "--generation", "7"], "gen_007: no such generation (generations: 0..1)"),
             ([run_dir, "--generation", "-1"], "generation -1: no such generation (generations: 0..1)"),
             ([run_dir, "--individual", "2"], "no individual 2 (individuals: 0..1)"),
             ([run_dir, "--individual", "-1"], "no individual -1"),
             ([run_dir, "--episodes", "0"], "--episodes: must be >= 1"),
             ([run_dir, "--out", UNWRITABLE], f"{UNWRITABLE}: the output directory cannot be created in /proc"),
             ([run_dir, "--out", str(afile)], "the output directory exists and is not a directory")]
    for argv, needle in cases:
        assert render.main(argv) == 2, argv
        _err(capsys, needle)
    assert render.main([run_dir, "--out", str(tmp_path / "out")]) == 2  # a good request: now the backend
    _err(capsys, "MUJOCO_GL=osmesa needs libOSMesa")
    assert not os.path.exists(os.path.join(run_dir, "renders")) and not (tmp_path / "out").exists()


@needs_proc
def test_render_cli_output_and_usage_errors(run_dir, tmp_path):
    for via in ("module", "package"):
        _one_line(_run("render", run_dir, "--out", UNWRITABLE, via=via), UNWRITABLE)
        _one_line(_run("render", run_dir, "--individual", "abc", via=via),
                  "argument --individual: invalid int value: 'abc'")
        _one_line(_run("render", "/nonexistent", via=via, env={"MUJOCO_GL": "osmesa"}), "/nonexistent",
                  "not a run directory")
    assert not os.path.exists(os.path.join(run_dir, "renders"))


@needs_proc
def test_report_checks_its_output_before_rendering(run_dir, tmp_path, capsys):
    """-o where it cannot be written: one line at once, nothing rendered (it used to render
    for seconds, then say the folder was missing)."""
    from evojax_morph.cli import report

    afile = tmp_path / "afile"
    afile.write_text("x")
    for out, needle in [(f"{UNWRITABLE}/r.html", f"its folder {UNWRITABLE} cannot be created in /proc"),
                        (str(tmp_path), "the report file is a directory"),
                        (str(afile / "r.html"), f"its folder {afile} exists and is not a directory")]:
        t = time.time()
        assert report.main([run_dir, "-o", out]) == 2
        cap = capsys.readouterr()
        assert cap.out == "" and time.time() - t < 5, cap  # no "figures", "stills" progress: nothing done
        assert cap.err.count("\n") == 1 and cap.err.startswith(f"error: {out}: ") and needle in cap.err, cap.err
    assert sorted(os.listdir(tmp_path)) == ["afile"] and not os.path.exists(os.path.join(run_dir, "report.html"))


def test_report_checks_the_run_before_the_gl_backend(run_dir, tmp_path, broken_gl, capsys):
    from evojax_morph.cli import report

    assert report.main([str(tmp_path / "nope")]) == 2
    _err(capsys, "not a run directory")
    assert report.main([run_dir, "-o", str(tmp_path / "r.html")]) == 2  # a good request: now the backend
    _err(capsys, "MUJOCO_GL=osmesa needs libOSMesa", "--no-render")
    assert not (tmp_path / "r.html").exists()


@needs_proc
def test_report_cli(run_dir):
    for via in ("module", "package"):
        _one_line(_run("report", run_dir, "-o", f"{UNWRITABLE}/r.html", via=via), UNWRITABLE)
        _one_line(_run("report", "/nonexistent", via=via, env={"MUJOCO_GL": "osmesa"}), "not a run directory")


def test_a_damaged_genome_in_a_run_is_named(run_dir, tmp_path, capsys):
    from evojax_morph.cli import report

    import shutil

    d = str(tmp_path / "run")
    shutil.copytree(run_dir, d)
    bad = os.path.join(d, "gen_001", "ind_01.json")
    with open(bad, "w") as f:
        f.write("[1]")
    assert report.main([d, "--no-render"]) == 2
    _err(capsys, f"{bad}: genome: must be an object")


def test_an_actors_file_that_is_no_archive_is_named(run_dir, tmp_path):
    import shutil

    d = str(tmp_path / "run")
    shutil.copytree(run_dir, d)
    path = os.path.join(d, "gen_001", R.ACTORS)
    with open(path, "w") as f:
        f.write("garbage")
    with pytest.raises(R.RunDirError, match=re.escape(f"{path}: cannot read actor params: not an .npz archive")):
        generation.load_actor_arrays(d, 1, 0)


# ---------------------------------------------------------------------------------------
# pack and unpack


@needs_proc
def test_pack_and_unpack_check_where_they_write(run_dir, tmp_path, capsys):
    from evojax_morph.cli.main import main

    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main(["pack", run_dir, f"{UNWRITABLE}/a.tgz"]) == 2
    _err(capsys, f"{UNWRITABLE}/a.tgz: the archive cannot be written")
    assert main(["pack", run_dir, str(afile / "a.tgz")]) == 2
    _err(capsys, f"its folder {afile} exists and is not a directory")
    archive = str(tmp_path / "a.tgz")
    assert main(["pack", run_dir, archive]) == 0
    capsys.readouterr()
    assert main(["unpack", archive, f"{UNWRITABLE}/run"]) == 2
    _err(capsys, f"{UNWRITABLE}/run: the run directory cannot be created in /proc")
    assert main(["unpack", archive, str(afile / "run")]) == 2
    _err(capsys, f"({afile} is not a directory)")
    # a damaged archive into folders that do not exist yet: refused, and the folders are gone again
    assert main(["unpack", str(afile), str(tmp_path / "new" / "er" / "run")]) == 2
    _err(capsys, "damaged or incomplete archive")
    assert sorted(os.listdir(tmp_path)) == ["a.tgz", "afile"]


# ---------------------------------------------------------------------------------------
# usage errors: one line for every command, run either way, from one parser class


@pytest.mark.parametrize("command, args, needle", [
    ("train", ["--devices", "x"], "argument --devices: invalid int value: 'x'"),
    ("train", ["--td3.batchsize", "5"], "did you mean --td3.batch_size?"),
    ("render", ["RUN", "--individual", "abc"], "argument --individual: invalid int value: 'abc'"),
    ("render", ["RUN", "--indivdual", "1"], "unknown option --indivdual (did you mean --individual?)"),
    ("render", [], "the following arguments are required: run_dir"),
    ("report", ["RUN", "--frames", "x"], "argument --frames: invalid int value: 'x'"),
    ("mjcf", [], "the following arguments are required: genome"),
    ("mjcf", [ANT, "--padded"], "argument --padded: expected one argument"),
    ("pack", ["RUN"], "the following arguments are required: OUT"),
    ("pack", ["RUN", "OUT", "--part-mib", "x"], "argument --part-mib: invalid float value: 'x'"),
    ("unpack", ["A", "--bogus"], "unknown option --bogus"),
])
def test_usage_errors_are_one_line_either_way(run_dir, command, args, needle):
    args = [run_dir if a == "RUN" else a for a in args]
    ways = {"pack": ("package",), "unpack": ("package",)}.get(command, ("module", "package"))
    for via in ways:
        _one_line(_run(command, *args, via=via), needle)


def test_every_command_parser_is_the_shared_one():
    """No argparse.ArgumentParser of its own in any command, and no global patch of argparse
    (python -m evojax_morph used to replace ArgumentParser.error for every parser)."""
    from evojax_morph.cli import command
    from evojax_morph.cli.main import main

    package = os.path.join(ROOT, "evojax_morph")
    for folder, _, names in os.walk(package):
        for name in sorted(names):
            path = os.path.join(folder, name)
            if name.endswith(".py") and os.path.relpath(path, package) != os.path.join("cli", "command.py"):
                with open(path, encoding="utf-8") as f:
                    assert "argparse.ArgumentParser(" not in f.read(), path
    error = argparse.ArgumentParser.error
    with pytest.raises(SystemExit):
        command.Parser(prog="x").parse_args(["--nope"])
    assert main(["render", "--individual", "x", "/nonexistent"]) == 2
    assert argparse.ArgumentParser.error is error


# ---------------------------------------------------------------------------------------
# the first hour: a platform JAX cannot start, an option named by what it does


@pytest.mark.parametrize("platform, needle", [
    ("nosuchplatform", "'nosuchplatform' cannot be used on this machine (Unable to initialize backend"),
    ("cuda", "'cuda' cannot be used on this machine (no cuda device, or no JAX plugin for it, here)"),
])
def test_a_platform_jax_cannot_start_is_one_line_with_the_fix(tmp_path, platform, needle):
    """``JAX_PLATFORMS=nosuchplatform python -m evojax_morph.train --run-dir DIR`` (and ``cuda`` on a
    machine without one) was a traceback and exit 1; now the line says how to fix it, and the run
    directory is not created. (Skipped for cuda where JAX does find a GPU.)"""
    if platform == "cuda":
        probe = subprocess.run([sys.executable, "-c", "import jax; jax.devices('cuda')"], env={**ENV, "JAX_PLATFORMS": ""},
                               capture_output=True, text=True, timeout=120)
        if probe.returncode == 0:
            pytest.skip("JAX finds a CUDA device here")
    run = tmp_path / "jp_run"
    p = _run("train", "--run-dir", str(run), env={"JAX_PLATFORMS": platform})
    _one_line(p, f"error: JAX_PLATFORMS: {needle}", "unset JAX_PLATFORMS to let JAX choose, or set it to cpu")
    assert not run.exists()


@pytest.mark.parametrize("args, needle", [
    (["--td3.learning_rate", "abc"], "unknown option --td3.learning_rate (did you mean --td3.actor_lr or --td3.critic_lr?)"),
    (["--td3.lr", "1e-3"], "(did you mean --td3.actor_lr or --td3.critic_lr?)"),
    (["--td3.batchsize", "5"], "unknown option --td3.batchsize (did you mean --td3.batch_size?)"),
    (["--bogus", "1"], "unknown option --bogus (see --help-all)"),
])
def test_a_mistyped_option_is_matched_by_its_parts_and_its_spelling(args, needle):
    _one_line(_run("train", *args), needle)


def test_a_mistyped_field_in_a_config_file_is_matched_by_its_parts(tmp_path):
    f = tmp_path / "c.json"
    f.write_text('{"td3": {"learning_rate": 0.001}}')
    _one_line(_run("train", "--config", str(f)), "td3.learning_rate: unknown field (did you mean td3.actor_lr or "
                                                 "td3.critic_lr? allowed: ")
