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


def test_two_parts_named_by_the_checksum_file_assemble_in_two_calls(tmp_path):
    """benchmarks/carry.py's layout: SHA256.slim says "parts 2" and comes with slim.00 in the first
    call, so the second call's slim.01 completes the set (the default count is 6)."""
    tree, store = tmp_path / "tree", tmp_path / "store"
    parts, line = _fake_parts()
    whole = b"".join(parts)
    two = [whole[:100], whole[100:]]
    rc, out = _call(tree, store, {"slim.00": two[0], "SHA256.slim": (line + "parts 2\n").encode()})
    assert rc == 0 and "1 of 2" in out and "missing: slim.01" in out and not (tree / ".warpsite").exists()
    rc, out = _call(tree, store, {"slim.01": two[1]})
    assert rc == 0, out
    assert (tree / ".warpsite" / "warp" / "__init__.py").read_bytes().startswith(b"VERSION = 'fake'")


def _carry():
    import importlib.util

    spec = importlib.util.spec_from_file_location("carry", SCRIPT.parent / "carry.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_carry_cuts_two_calls_with_equal_slack_and_more_calls_in_turn():
    cut = _carry().cut
    data = bytes(range(256)) * 4  # 1024 bytes
    a, b = cut(data, 700, 600)  # two calls: 700 - len(a) == 600 - len(b)
    assert a + b == data and 700 - len(a) == 600 - len(b)
    assert cut(data, 2000, 10) == [data]
    many = cut(data, 300, 300)
    assert b"".join(many) == data and [len(p) for p in many] == [300, 300, 300, 124]
    with pytest.raises(SystemExit):
        cut(data, 0, 300)


def test_carry_slims_a_wheel_and_its_record(tmp_path):
    """The dropped folders leave the zip and its RECORD; everything else is kept byte for byte."""
    import zipfile

    path = tmp_path / "mujoco-0-py3-none-any.whl"
    record = "mujoco/__init__.py,sha256=x,1\nmujoco/experimental/studio/a.so,sha256=y,2\nmujoco-0.dist-info/RECORD,,\n"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("mujoco/__init__.py", "X = 1\n")
        z.writestr("mujoco/experimental/studio/a.so", b"\0" * 5000)
        z.writestr("mujoco-0.dist-info/RECORD", record)
    carry = _carry()
    assert carry.slim_wheel(str(path)) > 0
    with zipfile.ZipFile(path) as z:
        assert z.namelist() == ["mujoco/__init__.py", "mujoco-0.dist-info/RECORD"]
        assert z.read("mujoco/__init__.py") == b"X = 1\n"
        assert "experimental" not in z.read("mujoco-0.dist-info/RECORD").decode()
    assert carry.slim_wheel(str(path)) == 0  # a slim wheel stays as it is
