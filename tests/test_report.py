"""``python -m evojax_morph.report``: the HTML page of a run, opened in headless Chromium.

The run directory is built without training: two generations of genomes from the evolver
(generation 1 bred from generation 0 by ``Evolver.ask``, the Ant in both), random actors
(td3's actor init), made-up fitness and curves, and the smoke preset's config. The report
is then checked as a person would see it: Chromium takes a screenshot (kept as
``test-artifacts/report.png``) and dumps the DOM after the page's own check script has
looked at every image and the lineage SVG.
"""

from __future__ import annotations

import html
import html.parser
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ARTIFACTS = os.path.join(ROOT, "test-artifacts")
# MUJOCO_GL as tests/conftest.py chose it
ENV = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}

from evojax_morph.view import draw  # noqa: E402
from evojax_morph import config as C  # noqa: E402
from evojax_morph import fields  # noqa: E402
from evojax_morph.body import genome as G  # noqa: E402
from evojax_morph.store import figures  # noqa: E402
from evojax_morph.store import summary as store_summary  # noqa: E402
from evojax_morph.view import query  # noqa: E402
from evojax_morph.view import report  # noqa: E402
from evojax_morph.cli import report as cli_report  # noqa: E402
from evojax_morph.store import rundir as R  # noqa: E402
from evojax_morph.store import metrics  # noqa: E402
from evojax_morph.store import generation  # noqa: E402
from evojax_morph import files  # noqa: E402
from evojax_morph.store import formats  # noqa: E402
from evojax_morph.store import run_config  # noqa: E402
from evojax_morph import tasks  # noqa: E402
from evojax_morph.evolve.evolver import Evolver  # noqa: E402


def _actors(td3_cfg, env_cfg, n: int, seed: int):
    import jax
    import jax.numpy as jnp

    from evojax_morph.td3.networks import make_networks

    slots = env_cfg.capacity.slots
    nets = make_networks(td3_cfg, slots)
    obs = jnp.zeros((1, tasks.get(env_cfg.task).observation_size(env_cfg)))
    keys = jax.random.split(jax.random.key(seed), n)
    return jax.vmap(lambda k: nets.actor.init(k, obs, jnp.ones((slots,))))(keys)


def make_run(d: str, generations: int = 2) -> str:
    """A fake (untrained) run directory of the smoke preset: evolved genomes, real lineage."""
    cfg = C.preset("smoke")
    run_config.write_config(d, fields.to_dict(cfg))
    evolver, rng = Evolver(cfg.evolve, cfg.env.capacity), np.random.default_rng(0)
    state = evolver.init(rng)
    pop, lineage = list(state.population), list(state.lineage)
    P = len(pop)
    steps = np.array([200, 400, 600])
    for gen in range(generations):
        genomes = pop + [G.ant()]
        lin = lineage + [{"index": P, "parents": [], "ops": ["baseline:ant"]}]
        curves = rng.normal(size=(P + 1, 3)).cumsum(axis=1) * 10 + 5 * gen
        curves[0, 2] = np.nan  # a missing evaluation
        fitness = np.nanmax(curves, axis=1)
        roles = [R.ROLE_EVOLVED] * P + [R.ROLE_ANT]
        record = generation.GenerationRecord(gen, genomes, fitness, roles, curves, steps, lin,
                                             actors=_actors(cfg.td3, cfg.env, P + 1, gen))
        generation.write_generation(d, record, cfg.env.physics)
        ev = fitness[:P]
        metrics.write_metrics(d, gen, ev.max(), ev.mean(), fitness[P], 1.0 + gen, 600)
        state, pop = evolver.ask(evolver.tell(state, ev))
        lineage = list(state.lineage)
    return d


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return make_run(str(tmp_path_factory.mktemp("fake_run")))


@pytest.fixture(scope="module")
def report_file(gl, run_dir, tmp_path_factory):
    out = str(tmp_path_factory.mktemp("report") / "report.html")
    p = subprocess.run([sys.executable, "-m", "evojax_morph.report", run_dir, "-o", out, "--frames", "20"],
                       capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=600)
    assert p.returncode == 0, p.stderr
    assert f"wrote {out}" in p.stdout
    return out


def test_queries_and_views(run_dir):
    s = query.summary(run_dir)
    assert [r["generation"] for r in s] == [0, 1]
    assert s[0]["bodies"] == 4 and s[0]["children"] == 0 and s[1]["children"] == 2
    g1 = generation.load_generation(run_dir, 1)
    assert s[1]["best_individual"] == g1.best(R.ROLE_EVOLVED)
    assert s[1]["ant_fitness"] == pytest.approx(g1.fitness[4])
    pop = query.population(run_dir, 1)
    assert [r["role"] for r in pop] == [R.ROLE_EVOLVED] * 4 + [R.ROLE_ANT]
    assert sorted(r["origin"] for r in pop) == ["baseline", "child", "child", "survivor", "survivor"]
    assert sum(r["best"] for r in pop) == 1
    lin = query.lineage(run_dir)
    assert len(lin.nodes) == 10
    kinds = [e["kind"] for e in lin.edges]
    # 2 survivors + the Ant kept, 2 children with a parent and a co-parent each
    assert kinds.count("survived") == 3 and kinds.count("parent") == 2 and kinds.count("co-parent") == 2
    for e in lin.edges:
        assert e["src"][0] == 0 and e["dst"][0] == 1
    child = next(r["individual"] for r in pop if r["origin"] == "child")
    anc = query.ancestry(run_dir, 1, child)
    assert anc[0]["individual"] == child and anc[0]["origin"] == "child"
    assert {r["generation"] for r in anc[1:]} == {0} and len(anc) == 3  # the child and its two parents
    svg = draw.lineage_svg(run_dir, highlight=(1, child))
    assert svg.count('class="node') == 10 and svg.count('class="edge') == 7 and "#cc0000" in svg
    assert query.describe_ops(["breed", "micro", "micro:length", "macro", "macro:add_leg"]) == "micro(length) macro(+leg)"
    t = draw.html_table(pop, ["individual", "fitness"], table_id="t")
    assert t.startswith('<table class="ej-table" id="t"') and t.count("<tr") == 6
    births = query.births(lin)
    assert [(b["generation"], b["individual"]) for b in births] == [(1, r["individual"]) for r in pop if r["origin"] == "child"]
    assert all(len(b["parents"]) == 2 for b in births)
    vs = query.versus_ant(s)
    assert [v["ant"] for v in vs] == [r["ant_fitness"] for r in s] and vs[1]["vs_ant"] == s[1]["vs_ant"]
    cur = query.curves(run_dir, 1)
    assert len(cur) == 5 and cur[0]["env_steps"] == [200, 400, 600]
    assert cur[0]["returns"][2] is None  # the missing evaluation
    assert cur[1]["returns"] == pytest.approx(list(g1.curves[1]))


def test_body_images(gl, run_dir):
    # in a fresh interpreter: MuJoCo fixes its GL backend when first imported
    code = ("import sys; from evojax_morph.view import draw, render; ims = render.body_images(sys.argv[1], 1, size=(64, 48)); "
            "print(len(ims), ims[0].shape, ims[0].dtype, min(float(im.std()) for im in ims), "
            "draw.png_bytes(ims[0])[:8] == b'\\x89PNG\\r\\n\\x1a\\n')")
    p = subprocess.run([sys.executable, "-c", code, run_dir], capture_output=True, text=True, env=ENV, cwd=ROOT,
                       timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    n, shape, dtype, std, png = re.search(r"^(\d+) (\(.*\)) (\w+) ([\d.]+) (True|False)$", p.stdout, re.M).groups()
    assert (n, shape, dtype, png) == ("5", "(48, 64, 3)", "uint8", "True")
    assert float(std) > 1  # a body and a floor, not a blank frame


def test_report_file_is_self_contained(report_file):
    page = open(report_file, encoding="utf-8").read()
    for element_id in ("overview", "config", "summary-table", "ant-table", "fig-best-vs-ant", "fig-curves-000",
                       "fig-curves-001", "lineage-tree", "births-table", "population-table", "best-animation"):
        assert f'id="{element_id}"' in page, element_id
    srcs = re.findall(r'<img[^>]* src="([^"]*)"', page)
    assert len(srcs) == 1 + 2 + 5 + 1  # best-vs-ant, 2 curves, 5 bodies, the animation
    assert all(s.startswith(("data:image/png;base64,", "data:image/gif;base64,")) for s in srcs)
    assert sum(s.startswith("data:image/gif") for s in srcs) == 1
    assert not re.search(r'(src|href)="(https?:|file:|/)', page)  # nothing loaded from elsewhere
    assert "<details" in page and "baseline:ant" in page


def test_report_and_render_state_the_same_replay_check(report_file, run_dir, tmp_path):
    """The report's animation and ``render`` replay the same episodes of the same body: the
    same replay check, word for word (the report once replayed one episode, render the run's
    td3.eval_episodes, and they disagreed about the same body), and the same exit status."""
    page = open(report_file, encoding="utf-8").read()
    items = [html.unescape(x) for x in re.findall(r"<li>(.*?)</li>",
                                                  re.search(r'<ul id="replay-check">(.*?)</ul>', page, re.S).group(1))]
    best = generation.load_generation(run_dir, 1).best(R.ROLE_EVOLVED)
    p = subprocess.run([sys.executable, "-m", "evojax_morph.render", run_dir, "--generation", "1", "--individual",
                        str(best), "--out", str(tmp_path), "--frames", "2", "--size", "32x24"],
                       capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]  # as the report's (report_file: exit 0)
    lines = [x for x in p.stdout.splitlines() if x.startswith("replay check, ")]
    assert len(lines) == 2 and lines[0].endswith("same body and physics: yes"), p.stdout
    assert "the mean of 10 episodes" in lines[1] and "a mean of 2 episodes" in lines[1]  # the smoke preset's 2
    assert lines == items, (lines, items)


def test_report_exits_1_after_writing_when_the_open_loop_disagrees(gl, run_dir, tmp_path, monkeypatch, capsys):
    """The replay check's verdict is the report's exit status too: the page is written with the
    check in it, then exit 1 with render's error line (--allow-mismatch: 0 and a warning)."""
    from evojax_morph.view import fidelity, render

    monkeypatch.setattr(render.fidelity, "open_loop",
                        lambda walker, policy, spec: fidelity.Fidelity(55.0, 0.5, 0.5, 10))
    out = tmp_path / "r.html"
    assert cli_report.main([run_dir, "-o", str(out), "--frames", "2"]) == 1
    cap = capsys.readouterr()
    assert f"wrote {out}" in cap.out and "same body and physics: no" in out.read_text()
    assert cap.err.count("\n") == 1 and cap.err.startswith("error: the batch's MJX and CPU MuJoCo simulate this body "
                                                           "differently") and "--allow-mismatch" in cap.err, cap.err
    assert cli_report.main([run_dir, "-o", str(out), "--frames", "2", "--allow-mismatch"]) == 0
    cap = capsys.readouterr()
    assert cap.err == "" and "(allowed by --allow-mismatch)" in cap.out


def test_report_errors_are_one_line_exit_2(tmp_path, run_dir, capsys):
    empty = tmp_path / "empty"
    run_config.write_config(empty, fields.to_dict(C.preset("smoke")))
    cases = [([str(tmp_path / "nope")], "no such directory"), ([str(tmp_path)], "not a run directory"),
             ([str(empty)], "no complete generation"), ([run_dir, "--frames", "0"], "--frames")]
    for argv, msg in cases:
        assert cli_report.main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and msg in err and err.count("\n") == 1, err
    p = subprocess.run([sys.executable, "-m", "evojax_morph.report", str(tmp_path / "nope")], capture_output=True,
                       text=True, env=ENV, cwd=ROOT, timeout=120)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "no such directory" in p.stderr


def test_no_render_report(run_dir, tmp_path):
    out = tmp_path / "r.html"
    assert cli_report.main([run_dir, "-o", str(out), "--no-render"]) == 0
    page = out.read_text()
    assert 'id="lineage-tree"' in page and 'id="best-animation"' not in page and "--no-render" in page


def test_ant_comparison_cases():
    """The one wording of best vs Ant: a ratio only when both are finite and the Ant's > 0."""
    nan, inf = float("nan"), float("inf")
    assert store_summary.ant_comparison(12.3, 5.0) == "best/ant 2.46"
    assert store_summary.ant_comparison(-3.0, 13.5) == "best/ant -0.22"
    assert store_summary.ant_comparison(3.0, -9.3) == "best - ant = +12.3 (best/ant n/a: Ant <= 0)"
    assert store_summary.ant_comparison(-20.0, -0.1) == "best - ant = -19.9 (best/ant n/a: Ant <= 0)"
    assert store_summary.ant_comparison(3.0, 0.0) == "best - ant = +3.0 (best/ant n/a: Ant <= 0)"
    for best, ant in ((nan, 5.0), (3.0, nan), (inf, 5.0), (3.0, -inf), (None, 5.0), (3.0, None), (None, None)):
        assert store_summary.ant_comparison(best, ant) == "best/ant n/a", (best, ant)
        assert store_summary.best_over_ant(best, ant) is None
    assert store_summary.best_over_ant(12.3, 5.0) == pytest.approx(2.46)
    assert store_summary.best_over_ant(np.float64(3.0), np.float64(-9.3)) is None and store_summary.best_over_ant(3.0, 0.0) is None


ANT_FITNESS = -19.5  # the last generation's Ant, made negative


@pytest.fixture(scope="module")
def negative_ant_run(run_dir, tmp_path_factory):
    """The fake run with generation 1's Ant fitness rewritten to a negative value."""
    d = str(tmp_path_factory.mktemp("negative_ant") / "run")
    shutil.copytree(run_dir, d)
    path = os.path.join(d, "gen_001", R.FITNESS)
    rows = [ln.split(",") for ln in open(path).read().splitlines()]
    for r in rows:
        if r[2] == R.ROLE_ANT:
            r[1] = str(ANT_FITNESS)
    with open(path, "w") as f:
        f.write("\n".join(",".join(r) for r in rows) + "\n")
    g = generation.load_generation(d, 1)
    assert g.fitness[4] == ANT_FITNESS and g.roles[4] == R.ROLE_ANT
    return d


def test_negative_ant_is_worded_the_same_everywhere(negative_ant_run, tmp_path):
    """query.summary, the report (overview and tables), both figures' titles and the run's console
    line all show store_summary.ant_comparison's text: a difference, not a ratio, for a negative Ant."""
    d = negative_ant_run
    g = generation.load_generation(d, 1)
    best = float(g.fitness[g.best(R.ROLE_EVOLVED)])
    text = store_summary.ant_comparison(best, ANT_FITNESS)
    assert text.startswith("best - ant = ")
    row = query.summary(d)[-1]
    assert row["vs_ant"] == text and row["best_over_ant"] is None
    assert row["best_minus_ant"] == pytest.approx(best - ANT_FITNESS)
    assert figures.best_vs_ant_figure(d).axes[0].get_title().endswith(f"generation 1: {text}")
    assert figures.fitness_curves_figure(d, 1).axes[0].get_title().endswith(text)

    page = report.build(d, pictures=False)
    assert f'id="vs-ant">{html.escape(text)}</b>' in page
    for table in ("summary-table", "ant-table"):
        body = page[page.index(f'id="{table}"'):]
        assert html.escape(text) in body[:body.index("</table>")], table
    assert f"best/ant {best / ANT_FITNESS:.2f}" not in page

    import io

    from rich.console import Console

    from evojax_morph.loop.progress import Reporter

    buf = io.StringIO()
    rep = Reporter(str(tmp_path), 1, console=Console(file=buf, width=200))
    rep.start_generation(0, 1, 2)
    rep.end_generation(generation.GenerationRecord(0, [G.ant()] * 2, [best, ANT_FITNESS], [R.ROLE_EVOLVED, R.ROLE_ANT],
                                                   np.zeros((2, 0)), np.zeros((2, 0)), [{}, {}]), 1.0, 10)
    assert f"best {best:.1f}  ant {ANT_FITNESS:.1f}  {text}" in buf.getvalue()


def test_the_report_says_where_fitness_came_from_and_reads_older_runs(run_dir, tmp_path):
    """The page names the run's fitness rule and shows each body's fitness_step and
    t0_return; a note for every generation where most bodies trained never beat their t = 0
    evaluation, and none where they did; a run from before the columns (fitness.csv of three
    columns, config.json with td3.fitness) still makes its page."""
    page = report.build(run_dir, pictures=False)
    assert 'id="fitness-rule">fitness: run.fitness max (' in page and 'id="t0-note"' not in page
    pop = page[page.index('id="population-table"'):]
    assert "fitness_step" in pop[:pop.index("</tr>")] and "t0_return" in pop[:pop.index("</tr>")]
    summary = page[page.index('id="summary-table"'):]
    assert "never_beat_t0" in summary and "0 of 5" in summary[:summary.index("</table>")]  # no t = 0 evaluation

    d = str(tmp_path / "old")
    shutil.copytree(run_dir, d)
    cfg = run_config.read_config(d)
    del cfg["run"]["fitness"], cfg["run"]["fitness_last"]
    cfg["td3"].update(fitness="max", fitness_k=5)
    run_config.write_config(d, cfg)
    for gen in (0, 1):  # every body's best evaluation made its t = 0 one, as three columns
        g = generation.load_generation(d, gen)
        curves = np.concatenate([np.nanmax(g.curves, axis=1, keepdims=True) + 1.0, g.curves], axis=1)
        steps = np.concatenate([np.zeros((g.size, 1)), g.env_steps], axis=1)
        rows = [(i, k, steps[i, k], curves[i, k]) for i in range(g.size) for k in range(curves.shape[1])]
        gd = R.gen_dir(d, gen)
        with open(os.path.join(gd, R.CURVES), "w") as f:
            f.write("individual,eval_index,env_steps,eval_return\n" + "".join(f"{i},{k},{s},{v}\n" for i, k, s, v in rows))
        with open(os.path.join(gd, R.FITNESS), "w") as f:
            f.write("individual,fitness,role\n" + "".join(f"{i},{curves[i, 0]},{g.roles[i]}\n" for i in range(g.size)))
    assert [(r["never_beat_t0"], r["trained"]) for r in query.summary(d)] == [(5, 5), (5, 5)]
    lineage = formats.read_json(os.path.join(R.gen_dir(d, 1), R.LINEAGE))  # the survivors as kept ones: not trained in 1
    lineage = [{**e, "trained_in": 0} if e["ops"] == ["survivor"] else e for e in lineage]
    files.write_json(os.path.join(R.gen_dir(d, 1), R.LINEAGE), lineage)
    assert [(r["never_beat_t0"], r["trained"]) for r in query.summary(d)] == [(5, 5), (3, 3)]
    page = report.build(d, pictures=False)
    assert 'id="fitness-rule">fitness: run.fitness max (' in page
    note = page[page.index('id="t0-note"'):]
    note = note[:note.index("</div>")]
    assert note.count("<p>") == 2 and "generation 1: 3 of 3 bodies trained never beat" in note
    assert "under run.fitness max that t = 0 score is their fitness" in note


def test_report_defaults_to_the_run_directory(negative_ant_run, capsys, monkeypatch, tmp_path):
    """No -o: RUN_DIR/report.html (not the current directory), and the path is printed."""
    monkeypatch.chdir(tmp_path)
    assert cli_report.main([negative_ant_run, "--no-render"]) == 0
    path = os.path.join(negative_ant_run, "report.html")
    assert os.path.isfile(path) and not os.path.exists(tmp_path / "report.html")
    assert f"wrote {path} (" in capsys.readouterr().out


# ---------------------------------------------------------------------------------------
# Headless Chromium


def artifacts_dir() -> str:
    """``test-artifacts/`` under the repository, ignored by git (it holds its own .gitignore)."""
    os.makedirs(ARTIFACTS, exist_ok=True)
    ignore = os.path.join(ARTIFACTS, ".gitignore")
    if not os.path.exists(ignore):
        with open(ignore, "w") as f:
            f.write("# written by the tests: screenshots and executed notebooks, not sources\n*\n")
    return ARTIFACTS


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    # .ci/run fails on this reason in its summary: there the browser must be there
    pytest.skip("needs Chromium to open the report: not installed (apt-get install chromium)")


def _chrome(*args, timeout=180) -> subprocess.CompletedProcess:
    profile = tempfile.mkdtemp(prefix="chromium-profile-")
    try:
        cmd = [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               "--disable-dev-shm-usage", "--hide-scrollbars", f"--user-data-dir={profile}", *args]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    finally:
        shutil.rmtree(profile, ignore_errors=True)


class _Elements(html.parser.HTMLParser):
    """Attributes of every element, by tag."""

    def __init__(self):
        super().__init__()
        self.tags: dict[str, list[dict]] = {}

    def handle_starttag(self, tag, attrs):
        self.tags.setdefault(tag, []).append(dict(attrs))

    handle_startendtag = handle_starttag


def test_report_renders_in_chromium(report_file):
    url = "file://" + os.path.abspath(report_file)
    p = _chrome("--virtual-time-budget=20000", "--dump-dom", url)
    assert p.returncode == 0, p.stderr[-2000:]
    dom = _Elements()
    dom.feed(p.stdout)
    body = dom.tags["body"][0]
    imgs = dom.tags.get("img", [])
    assert body.get("data-check") == "ok", (body, [(i.get("id"), i.get("class"), i.get("data-ok")) for i in imgs])
    assert int(body["data-images"]) == len(imgs) == 9 and int(body["data-images-ok"]) == 9
    assert all(i.get("data-ok") == "1" for i in imgs)
    ids = {i.get("id") for i in imgs}
    assert {"fig-best-vs-ant", "fig-curves-000", "fig-curves-001", "best-animation"} <= ids
    assert int(body["data-lineage-nodes"]) == 10 and int(body["data-lineage-edges"]) == 7
    assert body["data-lineage-drawn"] == "1"

    shot = os.path.join(artifacts_dir(), "report.png")
    if os.path.exists(shot):
        os.remove(shot)
    p = _chrome("--virtual-time-budget=20000", f"--screenshot={shot}", "--window-size=1200,2400", url)
    assert p.returncode == 0 and os.path.isfile(shot), p.stderr[-2000:]
    import imageio.v3 as iio

    im = iio.imread(shot)[..., :3]
    assert im.shape[:2] == (2400, 1200), im.shape
    assert im.std() > 10  # not a blank page
    colors = np.unique(im.reshape(-1, 3)[::7], axis=0)
    assert len(colors) > 200  # text, figures and photos, not a flat fill
    # the figures band (below the tables) is not blank either
    assert im[600:2400].std() > 10


def test_the_report_s_lines_say_how_long_each_stage_took(tmp_path, monkeypatch, capsys):
    """Each stage's line carries its own seconds, so that they add up to the total the last line
    gives (they carried the time since the start: "(31s)" after lines that read as 6 s)."""
    from evojax_morph.cli import report as cli

    def write(run_dir, out, frames, pictures, progress=None, on_check=None):
        time.sleep(0.6)  # reading the run
        for stage, s in (("figures", 0.1), ("replay check", 1.2)):
            progress(stage)
            time.sleep(s)
        path = tmp_path / "report.html"
        path.write_text("x")
        return str(path)

    monkeypatch.setattr(cli, "write", write)
    assert cli.main([str(tmp_path), "--no-render"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [re.sub(r"\d+ s$", "N s", x) for x in lines[:3]] == ["  reading the run... N s", "  figures... N s",
                                                                 "  replay check... N s"], lines
    seconds = [int(x.rsplit(" ", 2)[1]) for x in lines[:3]]
    total = int(re.fullmatch(rf"wrote {tmp_path}/report.html \(0.0 MB\) in (\d+) s", lines[3]).group(1))
    assert total >= 2 and abs(sum(seconds) - total) <= 1, lines  # rounded each
