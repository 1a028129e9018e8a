"""The OpenGL backend the tests render with (tests/conftest.py): chosen as the command line
chooses it (view.gl.setup_gl), a MUJOCO_GL set by the user kept, and where nothing can render
the tests that need OpenGL skipped with the missing library and how to install it, the
others passing. Each case is a small pytest session of its own under tests/conftest.py, with
the library probe stubbed (which libraries load, whether there is an NVIDIA device, whether
a context draws), so it holds on any machine."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from evojax_morph.view import gl

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFTEST = os.path.join(ROOT, "tests", "conftest.py")

INNER_TESTS = '''
import os


def test_draws(gl):
    assert gl == os.environ.get("MUJOCO_GL", "glfw")


def test_plain():
    import mujoco  # imports whatever MUJOCO_GL says (an unusable one would be a traceback)

    with open("seen.txt", "w") as f:
        f.write(repr(os.environ.get("MUJOCO_GL")))
'''


def _session(tmp_path, loadable, mujoco_gl=None, probe="pass"):
    """A pytest session under tests/conftest.py in which only the ``loadable`` GL libraries
    load, there is no NVIDIA device and the drawing probe is ``probe``; MUJOCO_GL is
    ``mujoco_gl`` (None: unset) and there is no display. Returns (outcomes, skip reasons,
    MUJOCO_GL as the tests saw it)."""
    stub = (f"from evojax_morph.view import gl as _gl\n_gl._loadable = lambda name: name in {tuple(loadable)!r}\n"
            "_gl._nvidia = lambda: False\n")
    (tmp_path / "conftest.py").write_text(stub + open(CONFTEST).read() + f"\nGL_PROBE = {probe!r}\n")
    (tmp_path / "test_inner.py").write_text(INNER_TESTS)
    (tmp_path / "pytest.ini").write_text("[pytest]\n")  # this folder is the session's root, not the repository
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "PYTEST_ADDOPTS")
           and not k.startswith(("EVOJAX_TESTS_", "PYTEST_XDIST"))}
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    if mujoco_gl is not None:
        env["MUJOCO_GL"] = mujoco_gl
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", "-p", "no:xdist"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    summary = p.stdout.strip().splitlines()[-1] if p.stdout.strip() else ""
    outcomes = dict((k, int(n)) for n, k in re.findall(r"(\d+) (passed|skipped|failed|error)", summary))
    reasons = re.findall(r"^SKIPPED \[\d+\] \S+: (.*)$", p.stdout, re.M)
    seen = (tmp_path / "seen.txt").read_text() if (tmp_path / "seen.txt").exists() else None
    return outcomes, reasons, seen, p.stdout + p.stderr


def test_no_opengl_library_skips_the_rendering_tests_saying_what_to_install(tmp_path):
    """Neither libOSMesa nor libEGL (a machine with only Python): the test that renders is
    skipped, its reason naming the library and the install command; the other passes, with
    MUJOCO_GL left unset (mujoco imports without OpenGL)."""
    outcomes, reasons, seen, out = _session(tmp_path, loadable=())
    assert outcomes == {"passed": 1, "skipped": 1}, out
    assert reasons == ["needs OpenGL to render: no headless OpenGL library: apt-get install libosmesa6 "
                       "(MUJOCO_GL=osmesa) or libegl1 libgl1-mesa-dri (MUJOCO_GL=egl; Mesa's EGL renders on a CPU "
                       "too)"], out
    assert seen == "None", out


def test_osmesa_missing_and_egl_present_renders_with_egl(tmp_path):
    """A fresh machine with EGL but no OSMesa (this issue's): the tests take egl, as the
    command line does, and the rendering test runs."""
    outcomes, reasons, seen, out = _session(tmp_path, loadable=("EGL",))
    assert outcomes == {"passed": 2} and reasons == [], out
    assert seen == "'egl'", out


def test_mujoco_gl_set_by_the_user_is_kept(tmp_path):
    """MUJOCO_GL=egl where the picker would take osmesa (no NVIDIA device, both load): kept."""
    outcomes, reasons, seen, out = _session(tmp_path, loadable=("OSMesa", "EGL"), mujoco_gl="egl")
    assert outcomes == {"passed": 2} and seen == "'egl'", out


def test_an_unusable_mujoco_gl_skips_with_its_fix_and_the_rest_runs_without_opengl(tmp_path):
    """MUJOCO_GL=osmesa set without libOSMesa: the rendering test is skipped with the fix the
    command line prints; the rest runs with OpenGL off (as train does), mujoco importing."""
    outcomes, reasons, seen, out = _session(tmp_path, loadable=("EGL",), mujoco_gl="osmesa")
    assert outcomes == {"passed": 1, "skipped": 1}, out
    assert reasons == [f"needs OpenGL to render: {gl.GL_FIXES['osmesa']}"], out
    assert seen == "'disable'", out


def test_a_library_that_loads_but_cannot_draw_skips_with_the_reason(tmp_path):
    """libEGL loads but no context can be made (no driver): skipped, with the error and the
    install commands, not failed."""
    probe = "raise SystemExit('eglInitialize failed')"
    outcomes, reasons, seen, out = _session(tmp_path, loadable=("EGL",), probe=probe)
    assert outcomes == {"passed": 1, "skipped": 1}, out
    assert len(reasons) == 1 and reasons[0].startswith(
        "needs OpenGL to render: MUJOCO_GL=egl cannot draw here (eglInitialize failed); apt-get install libosmesa6"), out


@pytest.mark.parametrize("nvidia, loadable, backend", [
    (False, ("OSMesa", "EGL"), "osmesa"), (True, ("OSMesa", "EGL"), "egl"), (False, ("EGL",), "egl"),
    (True, ("OSMesa",), "osmesa"), (False, (), None), (True, (), None),
])
def test_the_default_backend(monkeypatch, nvidia, loadable, backend):
    """render's picker (unset MUJOCO_GL, no display): egl first with an NVIDIA device, osmesa
    first without one, the first whose library loads."""
    monkeypatch.setattr(gl, "_nvidia", lambda: nvidia)
    monkeypatch.setattr(gl, "_loadable", lambda name: name in loadable)
    assert gl._default_gl() == backend
