"""Run archives (``python -m evojax_morph pack`` / ``unpack``): a run directory travels between
jobs as one tar.gz, or as parts of at most N MiB; unpacking is safe and never overwrites. The
runs are made with stubbed training (test_max_wall's), so nothing is compiled."""

import io
import json
import os
import tarfile

import numpy as np
import pytest

from test_max_wall import _files, _job, stubbed  # noqa: F401  (stubbed: the fixture)


def _tree(d):
    """{relative path: (bytes, mtime in whole seconds)} of every file but the lock."""
    out = {}
    for root, _, files in os.walk(d):
        for f in files:
            p = os.path.join(root, f)
            if f != ".lock":
                out[os.path.relpath(p, d)] = (open(p, "rb").read(), int(os.stat(p).st_mtime))
    return out


@pytest.fixture
def run(tmp_path, stubbed, capsys):  # noqa: F811
    """A 2-generation run (stubbed training) with 300 kB of random bytes in gen_000."""
    clock, _ = stubbed
    d = str(tmp_path / "run")
    assert _job(clock, capsys, "--run-dir", d, "--run.generations", "2")[0] == 0
    with open(os.path.join(d, "gen_000", "noise.bin"), "wb") as f:
        f.write(np.random.default_rng(0).bytes(300_000))
    return d


def _main(capsys, *args):
    from evojax_morph.cli.main import main

    rc = main(list(args))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_pack_unpack_round_trip_is_byte_identical(run, tmp_path, capsys):
    rc, out, _ = _main(capsys, "pack", run, str(tmp_path / "a" / "run.tgz"))
    assert rc == 0 and out.startswith(f"{tmp_path / 'a' / 'run.tgz'}: {run}, ")
    assert os.listdir(tmp_path / "a") == ["run.tgz"]  # no temporary left
    back = str(tmp_path / "back")
    rc, out, _ = _main(capsys, "unpack", str(tmp_path / "a" / "run.tgz"), back)
    assert rc == 0 and out == (f"{back}: {len(_tree(run))} files, 2 generations completed; continue with "
                               f"python -m evojax_morph.train --resume {back}\n")
    assert _tree(back) == _tree(run) and not os.path.exists(os.path.join(back, ".lock"))
    assert [f for f in os.listdir(tmp_path) if f.startswith(".")] == []  # the unpack's temporary is gone
    with tarfile.open(tmp_path / "a" / "run.tgz") as tar:
        names = tar.getnames()
    assert names[0] == ".evojax-morph-archive.json" and "gen_001/actors.npz" in names and ".lock" not in names


def test_parts_honour_the_size_limit_and_reassemble(run, tmp_path, capsys):
    from evojax_morph.store import archive

    out = str(tmp_path / "p" / "run.tgz")
    written = archive.pack(run, out, part_mib=0.1)
    limit = int(0.1 * 2**20)
    sizes = [os.path.getsize(p) for p in written]
    assert written == [f"{out}.part{k:03d}" for k in range(len(written))] and len(written) >= 3
    assert all(s == limit for s in sizes[:-1]) and 0 < sizes[-1] <= limit
    assert sorted(os.listdir(tmp_path / "p")) == [os.path.basename(p) for p in written]
    whole = str(tmp_path / "whole.tgz")
    archive.pack(run, whole)
    assert sum(sizes) == os.path.getsize(whole)  # the same bytes, split
    for args in ([out], written[::-1]):  # ARCHIVE finds its parts; parts in any order
        back = str(tmp_path / f"back{len(args)}")
        assert _main(capsys, "unpack", *args, back)[0] == 0
        assert _tree(back) == _tree(run)
    rc, _, err = _main(capsys, "unpack", written[0], written[2], str(tmp_path / "gap"))
    assert rc == 2 and err == f"error: {written[0]}: part001 is missing (give every part, part000 first)\n"
    rc, _, err = _main(capsys, "unpack", *written[:-1], str(tmp_path / "short"))
    assert rc == 2 and err.startswith(f"error: {written[0]}: damaged or incomplete archive") and err.count("\n") == 1
    assert not os.path.exists(tmp_path / "short")
    # packing again with larger parts, or whole: no part of the earlier pack is left behind
    assert len(archive.pack(run, out, part_mib=1)) == 1
    assert os.listdir(tmp_path / "p") == ["run.tgz.part000"]
    archive.pack(run, out)
    assert os.listdir(tmp_path / "p") == ["run.tgz"]


def _evil(path, member: tarfile.TarInfo, data=b"x"):
    """An archive with a valid manifest, then ``member``."""
    from evojax_morph.store import archive

    with tarfile.open(path, "w:gz") as tar:
        manifest = json.dumps({"format": archive.FORMAT, "files": 1}).encode()
        info = tarfile.TarInfo(archive.MANIFEST)
        info.size = len(manifest)
        tar.addfile(info, io.BytesIO(manifest))
        info = tarfile.TarInfo("config.json")
        info.size = 2
        tar.addfile(info, io.BytesIO(b"{}"))
        if member.isfile():
            member.size = len(data)
            tar.addfile(member, io.BytesIO(data))
        else:
            tar.addfile(member)


@pytest.mark.parametrize("name, kind, needle", [
    ("../outside.txt", tarfile.REGTYPE, "not a relative path inside the run directory"),
    ("/etc/evil", tarfile.REGTYPE, "not a relative path inside the run directory"),
    ("gen_000/../../up", tarfile.REGTYPE, "not a relative path inside the run directory"),
    ("link", tarfile.SYMTYPE, "not a regular file or directory"),
    ("hard", tarfile.LNKTYPE, "not a regular file or directory"),
    ("dev", tarfile.CHRTYPE, "not a regular file or directory"),
])
def test_unsafe_members_refuse_the_archive(tmp_path, capsys, name, kind, needle):
    path = str(tmp_path / "evil.tgz")
    member = tarfile.TarInfo(name)
    member.type = kind
    member.linkname = "/etc/passwd" if kind in (tarfile.SYMTYPE, tarfile.LNKTYPE) else ""
    _evil(path, member)
    target = tmp_path / "sub" / "run"
    rc, _, err = _main(capsys, "unpack", path, str(target))
    assert rc == 2 and err == f"error: {path}: member {name!r}: {needle}{err.split(needle, 1)[1]}", err
    assert err.count("\n") == 1 and "nothing unpacked" in err
    assert not (tmp_path / "sub").exists()  # no temporary directory left, nor the folder made for it
    assert not (tmp_path / "outside.txt").exists() and not (tmp_path / "up").exists()


def test_unpack_refuses_an_existing_directory_and_what_is_no_run_archive(run, tmp_path, capsys):
    from evojax_morph.store import archive

    out = str(tmp_path / "run.tgz")
    archive.pack(run, out)
    rc, _, err = _main(capsys, "unpack", out, run)
    assert rc == 2 and err == f"error: {run}: already exists; unpack writes a new run directory only (remove it or " \
                              "give another)\n"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert _main(capsys, "unpack", out, str(empty))[0] == 0  # an empty directory is no run to overwrite
    plain = str(tmp_path / "plain.tgz")
    with tarfile.open(plain, "w:gz") as tar:
        tar.add(os.path.join(run, "config.json"), arcname="config.json")
    for path, needle in [(plain, "not a run archive"), (str(tmp_path / "none.tgz"), "no such file"),
                         (os.path.join(run, "config.json"), "damaged or incomplete archive")]:
        rc, _, err = _main(capsys, "unpack", path, str(tmp_path / "x"))
        assert rc == 2 and err.startswith(f"error: {path}: ") and needle in err and err.count("\n") == 1, err
    rc, _, err = _main(capsys, "pack", str(tmp_path / "nope"), out)
    assert rc == 2 and err == f"error: {tmp_path / 'nope'}: not a run directory (no such directory)\n"
    rc, _, err = _main(capsys, "unpack", out)
    assert rc == 2 and err.startswith("error: unpack needs an archive and a run directory")


def test_pack_is_refused_while_a_run_writes_the_directory(run, tmp_path, capsys):
    from evojax_morph.store import lock as run_lock

    with run_lock.lock(run):
        rc, _, err = _main(capsys, "pack", run, str(tmp_path / "run.tgz"))
    assert rc == 2 and err == (f"error: {run}: another process (pid {os.getpid()}) is running this run (or packing "
                               f"it); wait for it to end or stop it (Ctrl-C where it runs, or kill -INT {os.getpid()})\n")
    assert not os.path.exists(tmp_path / "run.tgz")


def test_resume_only_keeps_what_resume_reads(tmp_path, stubbed, capsys):  # noqa: F811
    """--resume-only: config, checkpoint, metrics, the --max-wall record, the last generation's
    directory and the carried rows of the checkpoint's generation; resumed from it, the run
    ends as one never packed."""
    from evojax_morph.store import archive

    clock, _ = stubbed
    d, whole = str(tmp_path / "run"), str(tmp_path / "whole")
    assert _job(clock, capsys, "--run-dir", d, "--run.generations", "2")[0] == 0
    assert _job(clock, capsys, "--run-dir", whole, "--run.generations", "3")[0] == 0
    for name in ("survivors_gen002.npz", "inherit_gen002.npz", "survivors_gen001.npz", "max_wall.json"):
        open(os.path.join(d, name), "w").close()
    names = archive.members(d, resume_only=True)
    assert [n for n in names if "/" not in n] == ["checkpoint.json", "config.json", "gen_001", "inherit_gen002.npz",
                                                   "max_wall.json", "metrics.csv", "survivors_gen002.npz"]
    assert "gen_001/actors.npz" in names and not [n for n in names if n.startswith(("gen_000", "tb"))]
    for name in ("survivors_gen002.npz", "inherit_gen002.npz", "survivors_gen001.npz", "max_wall.json"):
        os.remove(os.path.join(d, name))
    small, full = str(tmp_path / "small.tgz"), str(tmp_path / "full.tgz")
    assert _main(capsys, "pack", d, small, "--resume-only")[0] == 0
    archive.pack(d, full)
    assert os.path.getsize(small) < os.path.getsize(full)
    back = str(tmp_path / "back")
    rc, out, _ = _main(capsys, "unpack", small, back)
    assert rc == 0 and "(resume only)" in out
    assert _job(clock, capsys, "--resume", back, "--run.generations", "3")[0] == 0
    a, b = _files(whole), _files(back)
    assert sorted(b) == sorted(k for k in a if not k.startswith("gen_000/"))
    assert [k for k in b if a[k] != b[k]] == []
    rc, _, err = _main(capsys, "pack", str(tmp_path / "fresh"), small, "--resume-only")
    assert rc == 2
