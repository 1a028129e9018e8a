"""A run directory as one compressed archive, and back: how a run travels between jobs.

    python -m evojax_morph pack RUN_DIR OUT [--part-mib N] [--resume-only]
    python -m evojax_morph unpack ARCHIVE [PART ...] RUN_DIR

``pack`` writes ``OUT``, a tar.gz of the run directory, or with ``--part-mib N`` the same
bytes split into ``OUT.part000``, ``OUT.part001``, ... of at most N MiB each (for jobs that
return files of a limited size). Every file is written to a temporary name in OUT's
directory and renamed once all of them are complete, and parts of an earlier pack that
this one does not overwrite are removed, so ``OUT`` or its parts are always one whole
archive. The run's lock is held while packing, so a run writing the directory is refused
(a run that is merely stopped is not). Everything is packed but the lock file and the
atomic writes' temporaries; ``--resume-only`` packs what ``--resume`` reads and nothing
else: config.json, checkpoint.json, metrics.csv, max_wall.json, the last completed
generation's directory (kept survivors and the template come back from it) and the
carried rows of the generation the checkpoint is at (survivors_genNNN.npz,
inherit_genNNN.npz).

``unpack`` reads the archive (its parts given in order, or found as ``ARCHIVE.part000``,
... when ``ARCHIVE`` itself is absent) into a new directory beside ``RUN_DIR`` and renames
it to ``RUN_DIR`` once complete: an existing ``RUN_DIR`` (other than an empty directory) is
never written into. Only regular files and directories under relative paths without
``..`` are accepted; anything else (absolute paths, links, devices) refuses the whole
archive, naming the member. Files come back byte for byte, with their modification times.

The archive's first member, ``.evojax-morph-archive.json``, says what it is (format, the
run's name, the generations completed, the number of files and their bytes), and is checked
on unpacking (it is not extracted). Errors are one line naming the file (ArchiveError, a
rundir.RunDirError: exit 2 on the command line); where the archive or the run directory
goes is checked before anything is read, and folders made for a pack or unpack that then
fails are removed again.
"""

from __future__ import annotations

import contextlib
import errno
import gzip
import io
import json
import os
import re
import shutil
import tarfile
import zlib
from typing import Sequence

from evojax_morph.files import (TEMP_RE, OutputError, check_output_dir, check_output_file, fsync_dir, missing_dirs,
                                temp_path)
from evojax_morph.store import checkpoint, lock, rundir

FORMAT = "evojax-morph/run-archive@1"
MANIFEST = ".evojax-morph-archive.json"
MIB = 1 << 20
_PART_RE = re.compile(r"^(.*)\.part(\d{3,})$")


class ArchiveError(rundir.RunDirError):
    """An archive cannot be written or read; the message names the file."""


def part_name(out: str, k: int) -> str:
    return f"{out}.part{k:03d}"


# ---------------------------------------------------------------------------------------
# What is packed


def members(run_dir: str, resume_only: bool = False) -> list[str]:
    """The paths (relative to ``run_dir``, '/'-separated, directories before what they hold,
    sorted) that ``pack`` writes."""
    run_dir = rundir.check_run_dir(run_dir)
    if resume_only:
        return _resume_members(run_dir)
    out = []
    for root, dirs, files in os.walk(run_dir):
        dirs.sort()
        rel = os.path.relpath(root, run_dir)
        prefix = "" if rel == "." else rel.replace(os.sep, "/") + "/"
        for name in dirs:
            _check_plain(run_dir, prefix + name)
            out.append(prefix + name)
        for name in sorted(files):
            if (not prefix and name == rundir.LOCK) or TEMP_RE.match(name):
                continue
            _check_plain(run_dir, prefix + name)
            out.append(prefix + name)
    return sorted(out, key=lambda p: p.split("/"))


def _resume_members(run_dir: str) -> list[str]:
    if not os.path.isfile(rundir.run_file(run_dir, rundir.CHECKPOINT)):
        raise ArchiveError(f"{run_dir}: no {rundir.CHECKPOINT}, so nothing to resume (pack it without --resume-only)")
    g = checkpoint.completed(run_dir)
    names = [rundir.CONFIG, rundir.CHECKPOINT, rundir.METRICS, rundir.MAX_WALL,
             os.path.basename(rundir.survivors_path(run_dir, g)), os.path.basename(rundir.inherit_path(run_dir, g))]
    out = [n for n in names if os.path.isfile(os.path.join(run_dir, n))]
    for n in out:
        _check_plain(run_dir, n)
    if g > 0:
        last = os.path.basename(rundir.gen_dir(run_dir, g - 1))
        if not os.path.isdir(os.path.join(run_dir, last)):
            raise ArchiveError(f"{os.path.join(run_dir, last)}: missing, and --resume needs it (the checkpoint is at "
                               f"generation {g})")
        out.append(last)
        for name in sorted(os.listdir(os.path.join(run_dir, last))):
            if not TEMP_RE.match(name):
                _check_plain(run_dir, f"{last}/{name}")
                out.append(f"{last}/{name}")
    return sorted(out, key=lambda p: p.split("/"))


def _check_plain(run_dir: str, rel: str) -> None:
    path = os.path.join(run_dir, rel)
    if os.path.islink(path) or not (os.path.isfile(path) or os.path.isdir(path)):
        raise ArchiveError(f"{path}: not a regular file or directory (a run archive holds only those)")


# ---------------------------------------------------------------------------------------
# Writing


class _Parts:
    """A write-only stream into ``out`` (``limit`` None) or ``out.partNNN`` files of at most
    ``limit`` bytes, each a temporary file until :meth:`commit` renames them all."""

    def __init__(self, out: str, limit: int | None):
        self.out, self.limit = out, limit
        self.directory = os.path.dirname(out) or "."
        self.files: list[tuple[str, str]] = []  # (temporary, final)
        self._f, self._size, self.total = None, 0, 0

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        while view:
            if self._f is None or (self.limit is not None and self._size >= self.limit):
                self._next()
            n = len(view) if self.limit is None else min(len(view), self.limit - self._size)
            self._f.write(view[:n])
            self._size += n
            self.total += n
            view = view[n:]
        return len(data)

    def flush(self) -> None:
        pass

    def _next(self) -> None:
        self._close()
        final = self.out if self.limit is None else part_name(self.out, len(self.files))
        tmp = temp_path(final)
        self._f = open(tmp, "xb")
        self.files.append((tmp, final))
        self._size = 0

    def _close(self) -> None:
        if self._f is not None:
            self._f.flush()
            os.fsync(self._f.fileno())
            self._f.close()
            self._f = None

    def commit(self) -> list[str]:
        self._close()
        for tmp, final in self.files:
            os.replace(tmp, final)
        finals = [final for _, final in self.files]
        stale = [self.out] if self.limit is not None else []  # another form of the same archive
        k = len(self.files) if self.limit is not None else 0
        while os.path.exists(part_name(self.out, k)):
            stale.append(part_name(self.out, k))
            k += 1
        for path in stale:
            if os.path.isfile(path):
                os.remove(path)
        fsync_dir(self.directory)
        return finals

    def abort(self) -> None:
        with contextlib.suppress(OSError):
            if self._f is not None:
                self._f.close()
        for tmp, _ in self.files:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


@contextlib.contextmanager
def _held(run_dir: str):
    """The run's lock while packing (refused while a run writes it); a directory that cannot
    be locked because it is read-only is packed as it is (nothing can be writing it)."""
    try:
        cm = lock.lock(run_dir)
        cm.__enter__()
    except OSError as e:
        if e.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
            yield
            return
        raise
    try:
        yield
    finally:
        cm.__exit__(None, None, None)


def pack(run_dir: str, out: str, part_mib: float | None = None, resume_only: bool = False) -> list[str]:
    """Write ``run_dir`` as an archive (module docstring); returns the files written."""
    run_dir, out = os.fspath(run_dir), os.fspath(out)
    if part_mib is not None and not part_mib > 0:
        raise ArchiveError(f"--part-mib: must be > 0, got {part_mib:g}")
    rundir.check_run_dir(run_dir)
    real_run, real_out = os.path.realpath(run_dir), os.path.realpath(out)
    if os.path.commonpath([real_run, real_out]) == real_run:
        raise ArchiveError(f"{out}: inside the run directory {run_dir}; write the archive elsewhere")
    if os.path.isdir(out):
        raise ArchiveError(f"{out}: is a directory (give the archive's file name)")
    try:
        check_output_file(out, "archive")
    except OutputError as e:
        raise ArchiveError(str(e)) from None
    with _held(run_dir):
        names = members(run_dir, resume_only)
        files = [n for n in names if os.path.isfile(os.path.join(run_dir, n))]
        manifest = {"format": FORMAT, "run": os.path.basename(os.path.normpath(run_dir)),
                    "generations": checkpoint.completed(run_dir), "resume_only": bool(resume_only),
                    "files": len(files), "bytes": sum(os.path.getsize(os.path.join(run_dir, n)) for n in files)}
        made = missing_dirs(os.path.dirname(out) or ".")  # removed again if nothing is written
        os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
        parts = _Parts(out, None if part_mib is None else max(1, int(part_mib * MIB)))
        try:
            with gzip.GzipFile(filename="", mode="wb", fileobj=parts, mtime=0) as gz, \
                    tarfile.open(fileobj=gz, mode="w|", format=tarfile.PAX_FORMAT) as tar:
                data = (json.dumps(manifest, indent=1) + "\n").encode()
                info = tarfile.TarInfo(MANIFEST)
                info.size, info.mode = len(data), 0o644
                tar.addfile(info, io.BytesIO(data))
                for name in names:
                    path = os.path.join(run_dir, name)
                    info = tar.gettarinfo(path, arcname=name)
                    info.uid = info.gid = 0
                    info.uname = info.gname = ""
                    if info.isfile():
                        with open(path, "rb") as f:
                            tar.addfile(info, f)
                    else:
                        tar.addfile(info)
            return parts.commit()
        except BaseException as e:
            parts.abort()
            _remove_empty(made)
            if isinstance(e, OSError):
                raise ArchiveError(f"{e.filename or out}: {e.strerror or e}") from None
            raise


# ---------------------------------------------------------------------------------------
# Reading


def archive_files(paths: Sequence[str]) -> list[str]:
    """The files of one archive, in order: ``[ARCHIVE]``, its parts ``ARCHIVE.part000``, ...
    when only those exist, or the parts given (put in their numbers' order, none missing)."""
    paths = [os.fspath(p) for p in paths]
    if len(paths) == 1 and not os.path.exists(paths[0]):
        found = []
        while os.path.isfile(part_name(paths[0], len(found))):
            found.append(part_name(paths[0], len(found)))
        if not found:
            raise ArchiveError(f"{paths[0]}: no such file (nor {part_name(paths[0], 0)})")
        paths = found
    parts = [_PART_RE.match(p) for p in paths]
    if len(paths) > 1 and all(parts) and len({m.group(1) for m in parts}) == 1:
        order = sorted(range(len(paths)), key=lambda i: int(parts[i].group(2)))
        paths = [paths[i] for i in order]
        numbers = [int(parts[i].group(2)) for i in order]
        if numbers != list(range(len(paths))):
            missing = sorted(set(range(max(numbers) + 1)) - set(numbers))
            what = f"part{missing[0]:03d} is missing" if missing else "a part is given twice"
            raise ArchiveError(f"{paths[0]}: {what} (give every part, part000 first)")
    for p in paths:
        if not os.path.isfile(p):
            raise ArchiveError(f"{p}: no such file")
    return paths


class _Joined(io.RawIOBase):
    """The files ``paths`` read as one stream."""

    def __init__(self, paths: Sequence[str]):
        self.paths, self.k, self._f = list(paths), 0, None

    def readable(self) -> bool:
        return True

    def readinto(self, b) -> int:
        while self.k < len(self.paths):
            if self._f is None:
                self._f = open(self.paths[self.k], "rb")
            n = self._f.readinto(b)
            if n:
                return n
            self._f.close()
            self._f, self.k = None, self.k + 1
        return 0

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
        super().close()


def _safe_name(name: str) -> str | None:
    """``name`` as a relative path inside the run directory, or None when it is not one."""
    if not name or "\0" in name or "\\" in name or name.startswith("/") or os.path.isabs(name):
        return None
    parts = [p for p in name.rstrip("/").split("/") if p not in ("", ".")]
    if not parts or any(p == ".." for p in parts):
        return None
    return "/".join(parts)


def unpack(archives: Sequence[str], run_dir: str) -> dict:
    """Restore an archive of ``pack`` as ``run_dir`` (module docstring); returns its manifest."""
    files = archive_files(archives)
    name = files[0]
    run_dir = os.fspath(run_dir).rstrip("/") or "/"
    if os.path.lexists(run_dir) and not (os.path.isdir(run_dir) and not os.path.islink(run_dir)
                                          and not os.listdir(run_dir)):
        raise ArchiveError(f"{run_dir}: already exists; unpack writes a new run directory only "
                           "(remove it or give another)")
    parent = os.path.dirname(os.path.abspath(run_dir))
    try:  # the new directory is made in its folder, then renamed: that folder must take it
        if os.path.lexists(run_dir):
            check_output_dir(parent, "run directory's folder")
        else:
            check_output_dir(run_dir, "run directory")
    except OutputError as e:
        raise ArchiveError(str(e)) from None
    made = missing_dirs(parent)  # removed again if nothing is unpacked
    os.makedirs(parent, exist_ok=True)
    tmp = os.path.join(parent, f".{os.path.basename(os.path.abspath(run_dir))}.unpack-{os.getpid()}-"
                               f"{os.urandom(4).hex()}")
    try:
        os.mkdir(tmp)
    except BaseException:
        _remove_empty(made)
        raise
    try:
        manifest, count = _extract(files, name, tmp)
        if count != manifest.get("files"):
            raise ArchiveError(f"{name}: incomplete archive ({count} of its {manifest.get('files')} files)")
        if not os.path.isfile(os.path.join(tmp, rundir.CONFIG)):
            raise ArchiveError(f"{name}: holds no {rundir.CONFIG}, so no run directory")
        if os.path.isdir(run_dir):
            os.rmdir(run_dir)  # empty (checked above)
        os.rename(tmp, run_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        _remove_empty(made)
        raise
    fsync_dir(parent)
    return manifest


def _remove_empty(dirs: Sequence[str]) -> None:
    """Remove the directories ``dirs`` (outermost first) that this unpack created, innermost first."""
    for d in reversed(dirs):
        with contextlib.suppress(OSError):
            os.rmdir(d)


def _extract(files: Sequence[str], name: str, into: str) -> tuple[dict, int]:
    count, manifest, times = 0, None, []
    try:
        with _Joined(files) as raw, gzip.GzipFile(fileobj=io.BufferedReader(raw), mode="rb") as gz, \
                tarfile.open(fileobj=gz, mode="r|") as tar:
            for member in tar:
                if manifest is None:
                    manifest = _manifest(tar, member, name)
                    continue
                rel = _safe_name(member.name)
                if rel is None:
                    raise ArchiveError(f"{name}: member {member.name!r}: not a relative path inside the run "
                                       "directory; nothing unpacked")
                if not (member.isfile() or member.isdir()):
                    raise ArchiveError(f"{name}: member {member.name!r}: not a regular file or directory "
                                       "(a link or a device); nothing unpacked")
                path = os.path.join(into, *rel.split("/"))
                if os.path.lexists(path) and not (member.isdir() and os.path.isdir(path)):
                    raise ArchiveError(f"{name}: member {member.name!r} appears twice; nothing unpacked")
                os.makedirs(os.path.dirname(path), exist_ok=True)
                if member.isdir():
                    os.makedirs(path, exist_ok=True)
                else:
                    with tar.extractfile(member) as src, open(path, "xb") as dst:
                        shutil.copyfileobj(src, dst, 1 << 20)
                    os.chmod(path, (member.mode & 0o755) | 0o600)
                    count += 1
                times.append((path, member.mtime))
    except ArchiveError:
        raise
    except (tarfile.TarError, EOFError, zlib.error, gzip.BadGzipFile, ValueError) as e:
        raise ArchiveError(f"{name}: damaged or incomplete archive ({' '.join(str(e).split()) or type(e).__name__}); "
                           f"nothing unpacked") from None
    except OSError as e:
        raise ArchiveError(f"{e.filename or name}: {e.strerror or e}; nothing unpacked") from None
    if manifest is None:
        raise ArchiveError(f"{name}: empty archive; nothing unpacked")
    for path, mtime in reversed(times):  # files, then the directories that hold them
        os.utime(path, (mtime, mtime))
    return manifest, count


def _manifest(tar, member, name: str) -> dict:
    if member.name != MANIFEST or not member.isfile() or member.size > 1 << 16:
        raise ArchiveError(f"{name}: not a run archive (written by python -m evojax_morph pack)")
    try:
        data = json.loads(tar.extractfile(member).read().decode())
    except (ValueError, UnicodeDecodeError):
        data = None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ArchiveError(f"{name}: not a run archive of format {FORMAT}")
    return data
