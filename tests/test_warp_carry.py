"""benchmarks/warp_carry.sh: warp-lang carried in parts over warm calls, on a fake part set.

Each "call" is a fresh .warp/ holding only that call's parts (what a lent machine's copy
holds: carrying paths under .warp/ replaces the folder), the parts' store a temp folder
standing for the warm machine's /tmp."""

import hashlib
import io
import lzma
import os
import pathlib
import shutil
import subprocess
import tarfile

import pytest

SCRIPT = pathlib.Path(__file__).resolve().parent.parent / "benchmarks" / "warp_carry.sh"
PARTS = 6

pytestmark = pytest.mark.skipif(shutil.which("xz") is None, reason="needs xz")


def _fake_parts(corrupt: bool = False) -> tuple[list[bytes], str]:
    """(6 parts of an xz tar holding warp/__init__.py, the SHA256.slim line of the whole)."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        data = b"VERSION = 'fake'\n" + os.urandom(3000).hex().encode()  # several parts' worth
        info = tarfile.TarInfo("warp/__init__.py")
        info.size = len(data)
        tar.addfile(info, io.BytesIO(data))
    whole = lzma.compress(buf.getvalue())
    line = f"{hashlib.sha256(whole).hexdigest()}  warp-slim.tar.xz\n"
    n = -(-len(whole) // PARTS)
    parts = [whole[i * n:(i + 1) * n] for i in range(PARTS)]
    if corrupt:
        parts[2] = bytes([parts[2][0] ^ 1]) + parts[2][1:]
    return parts, line


def _call(tree: pathlib.Path, store: pathlib.Path, files: dict, sourced: bool = False):
    """One call: .warp/ holds only ``files`` {name: bytes}; -> (exit status, output)."""
    shutil.rmtree(tree / ".warp", ignore_errors=True)
    (tree / ".warp").mkdir(parents=True)
    for name, data in files.items():
        (tree / ".warp" / name).write_bytes(data)
    cmd = f'. "{SCRIPT}"; echo "PP=$PYTHONPATH"' if sourced else f'bash "{SCRIPT}"'
    env = {**os.environ, "WARP_PARTS": str(store), "PYTHONPATH": "/x"}
    env.pop("WARP_SITE", None)
    p = subprocess.run(["bash", "-c", cmd], cwd=tree, env=env, capture_output=True, text=True)
    return p.returncode, p.stdout + p.stderr


def test_parts_over_three_calls_assemble_once(tmp_path):
    tree, store = tmp_path / "tree", tmp_path / "store"
    parts, line = _fake_parts()
    name = lambda i: f"slim.{i:02d}"  # noqa: E731
    rc, out = _call(tree, store, {}, sourced=True)  # no parts at all: harmless
    assert rc == 0 and "0 of 6" in out and "PP=/x\n" in out and not (tree / ".warpsite").exists()
    rc, out = _call(tree, store, {name(0): parts[0]})
    assert rc == 0 and "1 of 6" in out and not (tree / ".warpsite").exists()
    rc, out = _call(tree, store, {name(i): parts[i] for i in (1, 2, 3)})  # slim.00 gone from .warp/
    assert rc == 0 and "4 of 6" in out and "missing: slim.04 slim.05" in out
    assert not list((tree / ".warp").iterdir())  # moved out of the tree into the store
    rc, out = _call(tree, store, {name(4): parts[4], name(5): parts[5], "SHA256.slim": line.encode()},
                    sourced=True)
    assert rc == 0, out
    assert (tree / ".warpsite" / "warp" / "__init__.py").read_bytes().startswith(b"VERSION = 'fake'")
    assert f"PP=/x:{tree / '.warpsite'}\n" in out
    # a later call finds the site and unpacks nothing (a marker in it survives)
    (tree / ".warpsite" / "warp" / "marker").write_text("kept")
    rc, out = _call(tree, store, {}, sourced=True)
    assert rc == 0 and (tree / ".warpsite" / "warp" / "marker").exists()
    assert f"PP=/x:{tree / '.warpsite'}\n" in out


def test_parts_that_fail_the_checksum_are_not_unpacked(tmp_path):
    tree, store = tmp_path / "tree", tmp_path / "store"
    parts, line = _fake_parts(corrupt=True)
    files = {f"slim.{i:02d}": p for i, p in enumerate(parts)}
    rc, out = _call(tree, store, {**files, "SHA256.slim": line.encode()})
    assert rc == 1 and "sha256" in out and not (tree / ".warpsite").exists()
