"""The named benchmarks, ``python -m benchmarks``: their help, their bad input, the list of
their commands, and their results as data (one CSV row per run).

The runs are tiny (``--size tiny``: a CPU check) and share the train command's persistent
XLA cache, as the entry point's scripts do; two benchmarks run, the fastest on CPU."""

from __future__ import annotations

import csv
import os
import re
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCHMARKS = os.path.join(ROOT, "benchmarks")
NAMES = ("physics", "train", "learn", "e2e", "fidelity")
PROVENANCE = ("date", "commit", "device", "jax", "mujoco", "flax", "size", "options", "status", "wall_s")


def bench(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": ROOT, "PYTHONUNBUFFERED": "1"}
    return subprocess.run([sys.executable, "-m", "benchmarks", *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_help_lists_every_benchmark_one_line_each():
    p = bench("--help")
    assert p.returncode == 0, p.stderr
    for name in (*NAMES, "list"):
        assert re.search(rf"^  {name} +\S.*$", p.stdout, re.M), (name, p.stdout)


@pytest.mark.parametrize("args, says", [(["nope"], "no benchmark 'nope'"), (["physics", "--size", "huge"], "--size"),
                                        (["train", "--max-wall", "0"], "--max-wall")])
def test_bad_input_is_one_line_and_exit_2(args, says):
    p = bench(*args)
    assert p.returncode == 2 and p.stdout == "", (p.returncode, p.stdout)
    assert len(p.stderr.strip().splitlines()) == 1 and says in p.stderr, p.stderr


def test_list_prints_every_commands_and_the_readme_shows_them():
    p = bench("list")
    assert p.returncode == 0, p.stderr
    sizes = {}  # benchmark: the sizes of its command lines
    for line in p.stdout.splitlines():
        if not line.startswith(" "):
            name = line.split(":")[0]
        else:
            sizes.setdefault(name, set()).add(line.split()[0])
    assert sizes == {name: {"tiny", "paper", "large"} for name in NAMES}, p.stdout
    with open(os.path.join(BENCHMARKS, "README.md"), encoding="utf-8") as f:
        assert p.stdout in f.read(), "benchmarks/README.md's list is stale: python -m benchmarks list --readme"


def test_every_script_is_run_by_a_benchmark_or_said_in_the_readme():
    """A new script of benchmarks/ is either a benchmark's (``list`` names it) or the README says what it is."""
    listed = bench("list").stdout
    with open(os.path.join(BENCHMARKS, "README.md"), encoding="utf-8") as f:
        readme = f.read()
    scripts = {n for n in os.listdir(BENCHMARKS) if n.endswith(".py")} - {"__main__.py"}
    assert [n for n in sorted(scripts) if f"benchmarks/{n}" not in listed and f"`{n}`" not in readme] == []


def suite_module():
    """benchmarks/__main__.py as a module (what `python -m benchmarks` runs), from the root."""
    sys.path.insert(0, ROOT)
    try:
        from benchmarks import __main__ as suite
    finally:
        sys.path.remove(ROOT)
    return suite


def test_append_adds_rows_and_columns_and_never_leaves_half_a_file(tmp_path, monkeypatch):
    rows = suite_module()
    path = str(tmp_path / "results" / "x.csv")
    assert rows.append(path, {"date": "d1", "a": 1}) == 1
    assert rows.append(path, {"date": "d2", "a": 2, "b": None, "c": 3.5}) == 2
    assert rows.read(path) == [{"date": "d1", "a": "1", "b": "", "c": ""}, {"date": "d2", "a": "2", "b": "", "c": "3.5"}]
    before = open(path).read()

    def broken(self, rows_):  # the disk fills (or the run is killed) halfway through the rewrite
        self.writer.writerow(["half"])
        raise OSError("no space left")

    monkeypatch.setattr(csv.DictWriter, "writerows", broken)
    with pytest.raises(OSError):
        rows.append(path, {"date": "d3"})
    assert open(path).read() == before
    assert os.listdir(tmp_path / "results") == ["x.csv"]  # no temporary file left


def test_provenance_names_the_machine_and_versions():
    p = suite_module().provenance("tiny", "")
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", p["date"]), p
    assert re.fullmatch(r"[0-9a-f]{12}(\+dirty)?", p["commit"]), p  # the tests run in a git checkout
    assert p["device"] and p["device"] != "-" and re.fullmatch(r"\d[\w.]*", p["jax"]), p
    assert p["mujoco"] != "-" and p["flax"] != "-", p


# the two fastest benchmarks on 2 CPU cores (benchmarks/README.md gives the times)
FAST = ("fidelity", "e2e")
FIGURES = {"physics": ("padded_over_plain", "mixed_over_ant"), "learn": ("return_mean", "vs_reference"),
           "fidelity": ("mjx_pad_vs_c_mm_max", "c_pad_vs_c_mm_max"), "e2e": ("total_s", "full_h_extrapolated"),
           "train": ("agent_steps_s",)}


def test_tiny_runs_append_a_row_each(tmp_path):
    """Each of FAST at --size tiny appends one row of provenance and figures to its CSV. The
    first one run again past its budget (--max-wall 3: stopped while it starts, its process
    group ended) appends a second row: status timeout, the option, no figures, exit 3."""
    results = tmp_path / "results"
    for name in FAST:
        p = bench(name, "--size", "tiny", "--out", str(tmp_path / name), "--results", str(results), timeout=900)
        assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
        (row,) = suite_module().read(str(results / f"{name}.csv"))
        assert tuple(row)[:len(PROVENANCE)] == PROVENANCE, row
        assert row["size"] == "tiny" and row["status"] == "ok" and row["options"] == "", row
        for figure in FIGURES[name]:
            assert row[figure] not in ("", None), (figure, row)
    p = bench(FAST[0], "--max-wall", "3", "--out", str(tmp_path / "again"), "--results", str(results))
    assert p.returncode == 3, p.stdout[-2000:] + p.stderr[-2000:]
    first, second = suite_module().read(str(results / f"{FAST[0]}.csv"))
    assert second["status"] == "timeout" and second["options"] == "--max-wall 3", second
    assert float(second["wall_s"]) < 30 and second["date"] >= first["date"], (first, second)
    assert all(second[f] == "" for f in FIGURES[FAST[0]]), second


@pytest.mark.parametrize("name, saved, want", [
    # the bare-physics row RESULTS.md quotes: 166,406 against 1,300,074 physics steps/s, 0.128x
    ("physics", "2026-12-22-h100/physics_fit.json", {"batch": 8192, "padded_phys_s": 166406.0,
                                                     "plain_phys_s": 1300074.0, "padded_over_plain": 0.128}),
    ("train", "2026-12-21-h100-four/ant_n1_rejax.json", {"P": 256, "E": 1, "agent_steps_s": 27336.0,
                                                         "rejax_agent_steps_s": 39785.0, "x_rejax": 0.69}),
    ("e2e", "2026-12-24-h200/e2e_fast.json", {"preset": "paper-fast", "generations": "1/9", "stopped": True,
                                              "total_s": 431.4, "full_h_extrapolated": 3.281}),
])
def test_the_figures_of_a_gpu_run(tmp_path, name, saved, want):
    """The paper sizes' readers on JSON files the scripts wrote on a GPU (benchmarks/gpu_results/):
    the plain side of physics, the rejax side of train, a stopped e2e extrapolated."""
    suite = suite_module()
    shutil.copy(os.path.join(BENCHMARKS, "gpu_results", saved), tmp_path / f"{name}.json")
    got = getattr(suite, f"{name}_figures")(str(tmp_path))
    assert {k: got[k] for k in want} == want, got



def test_add_makes_a_row_of_a_gpu_calls_json(tmp_path):
    """``add``: a script's --json from a GPU call becomes a row: its meta's device and versions, its
    flags less the other machine's paths, the figures as a run reads them; bad input is exit 2."""
    saved = os.path.join(BENCHMARKS, "gpu_results", "2026-12-22-h100", "physics_fit.json")
    p = bench("add", "physics", saved, "--date", "2026-12-22", "--size", "paper", "--results", str(tmp_path))
    assert p.returncode == 0, p.stderr
    (row,) = suite_module().read(str(tmp_path / "physics.csv"))
    assert tuple(row)[:len(PROVENANCE)] == PROVENANCE, row
    assert (row["date"], row["device"], row["jax"], row["size"]) == ("2026-12-22", "NVIDIA H100 80GB HBM3", "0.11.2", "paper")
    assert row["options"].startswith("physics.py --plain-only --template fit --pop 256") and "/root/out" not in row["options"]
    assert row["padded_over_plain"] == "0.128", row
    for args in (["nope", saved, "--date", "2026-12-22"], ["physics", saved, "--date", "22 Dec"],
                 ["physics", str(tmp_path / "none.json"), "--date", "2026-12-22"]):
        p = bench("add", *args, "--results", str(tmp_path))
        assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, (args, p.stderr)


HELP = {}


def undefined(script: str, options: list[str]) -> list[str]:
    """The flags of ``options`` (``--x=1`` as ``--x``) that ``python benchmarks/SCRIPT [COMMAND] --help``
    does not list (COMMAND: the options' first word where it is not a flag, parity.py's ``cohort``)."""
    command = options[:1] if options and not options[0].startswith("-") else []
    if (script, *command) not in HELP:
        p = subprocess.run([sys.executable, os.path.join(BENCHMARKS, script), *command, "--help"], cwd=ROOT,
                           env={**os.environ, "PYTHONPATH": ROOT}, capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr
        HELP[(script, *command)] = set(re.findall(r"--[\w-]+", p.stdout))
    return [f for f in (w.split("=")[0] for w in options if w.startswith("--")) if f not in HELP[(script, *command)]]


def test_every_queue_line_runs_as_written():
    """benchmarks/queues/*.queue, the contract across sessions: each line a `python3 -m benchmarks NAME ...`
    that the entry point accepts, with a --max-wall that gpu.sh can start in a call of 540 s (it skips one
    that cannot), or a `python3 benchmarks/X.py ...` of a script there; and every flag of a script's options
    is one that script defines, so that retiring a flag breaks its queue line here rather than on a GPU."""
    suite = suite_module()
    folder = os.path.join(BENCHMARKS, "queues")
    queues = sorted(n for n in os.listdir(folder) if n.endswith(".queue"))
    assert queues, folder
    for name in queues:
        with open(os.path.join(folder, name), encoding="utf-8") as f:
            lines = [line.split() for line in f.read().splitlines() if line.strip() and not line.startswith("#")]
        assert lines, name
        for words in lines:
            if words[:3] != ["python3", "-m", "benchmarks"]:
                assert words[0] == "python3" and re.fullmatch(r"benchmarks/\w+\.py", words[1]), (name, words)
                assert not undefined(words[1].split("/")[1], words[2:]), (name, words)
                continue
            ours, extra = (words[3:words.index("--")], words[words.index("--") + 1:]) if "--" in words else (words[3:], [])
            a = suite.parser().parse_args(ours)
            assert a.name in suite.BENCHMARKS and (a.max_wall or suite.WALL[a.size]) + 20 <= 540, (name, words)
            first = suite.BENCHMARKS[a.name][1][a.size][0].split()  # the script the options go to
            command = [w for w in first[1:2] if not w.startswith("-")]  # parity.py's ours
            assert not undefined(first[0], command + extra), (name, words)


def test_add_learn_makes_a_row_of_a_folder_of_curves(tmp_path):
    """``add learn``: a GPU call's per-seed CSVs of one side (benchmarks/parity/) become a row of
    learn's figures; a folder of two sides, or no --task, is exit 2."""
    folder = os.path.join(BENCHMARKS, "parity", "h100-2026-12-23", "walk-ant-v5")
    p = bench("add", "learn", folder, "--task", "walk-ant-v5", "--date", "2026-12-23", "--device", "NVIDIA H100",
              "--results", str(tmp_path))
    assert p.returncode == 0, p.stderr
    (row,) = suite_module().read(str(tmp_path / "learn.csv"))
    want = {"device": "NVIDIA H100", "task": "walk-ant-v5", "side": "ours-fast", "seeds": "8", "env_steps": "975936",
            "return_mean": "1958.6", "return_min": "1632.7", "return_max": "2683.2"}  # its README's row
    assert {k: row[k] for k in want} == want, row
    for args in ([os.path.join(BENCHMARKS, "parity", "walk-ant-v4"), "--task", "walk-ant-v4"], [folder]):
        p = bench("add", "learn", *args, "--date", "2026-12-23", "--results", str(tmp_path))
        assert p.returncode == 2 and "one side" in p.stderr, p.stderr
