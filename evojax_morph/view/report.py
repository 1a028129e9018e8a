"""A run directory as one self-contained HTML page, to share a run as a page and pictures:
:mod:`evojax_morph.view.query`'s data, drawn by :mod:`evojax_morph.view.draw` and :mod:`evojax_morph.view.render`.

    python -m evojax_morph.report RUN_DIR [-o OUT.html] [--frames N] [--no-render]

The page (every image inline as a base64 ``data:`` URI; no network, no other file) holds:
the run's headline numbers and its fitness rule (``run.fitness``), with a note for every
generation where most bodies trained never beat their t = 0 evaluation; its resolved config
(collapsible); the per-generation summary table (fitness.csv, with metrics.csv's env steps
and wall time, each generation's diversity: distinct leg counts and joint patterns, mean
genome distance, and how many bodies never beat their t = 0 evaluation); generation 0's verdict
(:mod:`evojax_morph.view.learned`: per trained body its t = 0 and last fitness, whether it learned,
k of N, the Ant against 3000; the command prints it too); the best-vs-Ant figure and
the Ant comparison table (best vs Ant per generation, worded by
:func:`evojax_morph.store.summary.ant_comparison`); the paper's fitness-curve figure of every
generation (redrawn from curves.csv into memory); a lineage tree of the whole run (inline
SVG: generations as columns, bodies as nodes, parent -> child edges, survivors linked across
generations, the Ant marked, the best body's ancestry in red) with a table of
every birth and its operators; a MuJoCo still of every body of the last generation; and a
GIF of the best body's policy walking (CPU MuJoCo replay, see ``view.render``) with
its replay check (``replay.ReplayCheck``: the same episodes, numbers and words as ``render``,
and the same exit status: the command exits 1 when its open-loop part fails, after writing
the page, unless ``--allow-mismatch``).

``--no-render`` leaves out the stills and the animation (no OpenGL needed). Default output:
``RUN_DIR/report.html`` (``-o`` elsewhere; missing folders are made); the path written is
printed. The run directory and the output are checked first, then the OpenGL backend, then
the page is built. Exit status 0 (1: the replay check's open loop failed, as above); 2 with one line on stderr for a bad run directory, a damaged
file, an output that cannot be written, a missing OpenGL library or a rendering failure; 1
when writing fails after those checks (a full disk).

A small script at the end of the page checks, once it has loaded, that every image decoded
(``naturalWidth > 0``) and that the lineage SVG has nodes, and records the result as
``data-*`` attributes (``<body data-check="ok">``, ``<img data-ok="1">``) so that a
headless browser's ``--dump-dom`` shows whether the page rendered.
"""

from __future__ import annotations

import datetime
import html
import json
import os

import numpy as np

from evojax_morph import files
from evojax_morph.store import rundir, run_config
from evojax_morph.store.generation import load_generation
from evojax_morph.store.summary import summarize
from evojax_morph.td3 import fitness as F
from evojax_morph.view import draw, gl, learned, query, render

SUMMARY_COLUMNS = ("generation", "bodies", "children", "best_individual", "best_fitness", "mean_fitness",
                   "ant_fitness", "vs_ant", "env_steps", "wall_s", "distinct_legs", "distinct_joints",
                   "genome_distance", "never_beat_t0")
POPULATION_COLUMNS = ("individual", "role", "fitness", "fitness_step", "train_return", "t0_return", "origin",
                      "parents", "ops", "body", "legs", "segments", "hinges", "balls")
DEFAULT_FRAMES = 150

_CSS = """
body{font-family:-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:24px;color:#222;max-width:1150px}
h1{font-size:22px;margin:0 0 4px} h2{font-size:17px;margin:28px 0 8px;border-bottom:1px solid #ddd}
.muted{color:#666;font-size:12px} pre{background:#f6f6f6;padding:8px;font-size:11px;overflow:auto}
.kpi{display:flex;gap:24px;flex-wrap:wrap;margin:10px 0} .kpi div{background:#f3f6fa;padding:8px 14px;border-radius:6px}
.kpi b{display:block;font-size:18px} img.figure{max-width:100%;border:1px solid #eee}
.note{background:#fff6e0;border-left:4px solid #e0a000;padding:4px 12px;font-size:13px}
.figs img.figure{width:calc(50% - 8px);height:auto;box-sizing:border-box}
.figs{display:flex;flex-wrap:wrap;gap:10px} .scroll{overflow-x:auto;border:1px solid #eee}
table.ej-table tr:nth-child(even){background:#fafafa} details summary{cursor:pointer;font-weight:bold}
"""

_CHECK_JS = """
(function () {
  function check() {
    var imgs = Array.prototype.slice.call(document.images), ok = 0;
    imgs.forEach(function (im) {
      var good = im.complete && im.naturalWidth > 0 && im.naturalHeight > 0;
      im.setAttribute('data-ok', good ? '1' : '0');
      if (good) ok++;
    });
    var svg = document.getElementById('lineage-tree');
    var nodes = svg ? svg.querySelectorAll('g.node').length : 0;
    var edges = svg ? svg.querySelectorAll('.edge').length : 0;
    var drawn = false;
    if (svg) { var b = svg.getBBox(); drawn = b.width > 0 && b.height > 0; }
    var body = document.body;
    body.setAttribute('data-images', imgs.length);
    body.setAttribute('data-images-ok', ok);
    body.setAttribute('data-lineage-nodes', nodes);
    body.setAttribute('data-lineage-edges', edges);
    body.setAttribute('data-lineage-drawn', drawn ? '1' : '0');
    body.setAttribute('data-check', (imgs.length > 0 && ok === imgs.length && nodes > 0 && drawn) ? 'ok' : 'fail');
  }
  // Synchronously at 'load' (every image has loaded or failed by then): an asynchronous
  // check (img.decode promises) sometimes ran after a headless --dump-dom had already
  // dumped the page, leaving no verdict at all.
  function run() { check(); }
  if (document.readyState === 'complete') run(); else window.addEventListener('load', run);
})();
"""


# run.fitness in a few words, for the page's line on it (config.Run.fitness's --help-all text has the whole of it)
_RULES = {"max": "the maximum over every evaluation, t = 0 included: the seed's rule",
          "max-trained": "the maximum over the evaluations after the warm-up: what training taught",
          "mean-last": "the mean of the last run.fitness_last evaluations"}


class ReportError(Exception):
    """A one-line reason the report could not be written."""


def _section(sid: str, title: str, body: str) -> str:
    return f'<section id="{sid}"><h2>{html.escape(title)}</h2>{body}</section>'


def _img(data: bytes, img_id: str | None, alt: str, cls: str = "figure", mime: str = "image/png") -> str:
    i = f' id="{img_id}"' if img_id else ""
    return f'<img{i} class="{cls}" alt="{html.escape(alt)}" src="{draw.data_uri(data, mime)}"/>'


def _fitness_reward_text(config: dict) -> str:
    """What the fitness return weighs (a run's config.json ``env.fitness``), in one sentence."""
    env = config.get("env", {}) if isinstance(config.get("env"), dict) else {}
    given = env.get("fitness", {}) if isinstance(env.get("fitness"), dict) else {}
    set_ = {k: v for k, v in given.items() if v is not None}
    if not set_:
        return "The fitness return is the training return (env.fitness sets no weight)."
    weights = ", ".join(f"{k} {v:g}" if isinstance(v, (int, float)) else f"{k} {v}" for k, v in set_.items())
    return (f"The fitness return weighs the training's terms by env.fitness ({weights}; the others as "
            "trained): the same episodes, scored by another reward.")


def _num(v, digits=1) -> str:
    return "n/a" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f"{v:.{digits}f}"


def _config_html(config: dict) -> str:
    parts = ['<details id="config"><summary>Config (config.json)</summary>']
    for key in sorted(config, key=lambda k: (["run", "env", "td3", "evolve"] + [k]).index(k)):
        parts.append(f'<details class="config-section" open><summary>{html.escape(key)}</summary>'
                     f'<pre>{html.escape(json.dumps(config[key], indent=1))}</pre></details>')
    parts.append("</details>")
    return "".join(parts)


def _learned_section(run_dir: str, gens: list[int]) -> str:
    """Generation 0's verdict (``view.learned``): per trained body its t = 0 and last fitness and
    whether it beat the one by the margin; k of N learned; the Ant against its target."""
    if 0 not in gens:
        return ""
    rows = learned.verdict(load_generation(run_dir, 0))
    said = "".join(f"<p><b>{html.escape(line)}</b></p>" for line in learned.summary_lines(rows))
    return _section("learned", "Did generation 0 learn?", said + draw.html_table(learned.table(rows), table_id="learned-table")
                    + f'<p class="muted">Fitness returns (curves.csv\'s fitness_return). t0_fitness: the evaluation '
                      f'before any update; last_{learned.LAST}_mean: the mean of the last {learned.LAST} evaluations; '
                      f'learned: the last mean is at least {learned.LEARN_MARGIN:g} above both the t = 0 fitness and '
                      f'standing still ({learned.STANDING:g}), a margin fixed before the runs '
                      '(evojax_morph/view/learned.py says why); best: the best evaluation. The Ant\'s target '
                      f'({learned.ANT_TARGET:g}) is read off its best evaluation.</p>')


def build(run_dir: str | os.PathLike, frames: int = DEFAULT_FRAMES, pictures: bool = True, progress=None,
          on_check=None) -> str:
    """The report of ``run_dir`` as an HTML string. ``pictures=False`` skips the MuJoCo
    stills and the animation. ``on_check(check)``: called with the animation's replay check
    (``replay.ReplayCheck``), for the command's exit status. Raises RunDirError,
    gl.RenderError, GenomeError."""
    say = progress or (lambda msg: None)
    run_dir = os.fspath(run_dir)
    config = run_config.read_config(run_dir)
    gens = rundir.generations(run_dir)
    if not gens:
        raise rundir.RunDirError(f"{run_dir}: no complete generation yet (no gen_*/{rundir.FITNESS})")
    if pictures:
        gl.setup_gl()  # after the run's checks (a bad run is what to hear of), before mujoco is imported
    last = gens[-1]
    summary = query.summary(run_dir)
    lin = query.lineage(run_dir)
    g_last = load_generation(run_dir, last)
    best = summarize(g_last.fitness, g_last.roles).best_index
    best = g_last.best() if best is None else best  # no evolved body: the fittest of all
    s_last = summary[-1]
    name = os.path.basename(os.path.abspath(run_dir))

    parts = [f"<h1>evojax-morph run <code>{html.escape(name)}</code></h1>",
             f'<div class="muted">{html.escape(os.path.abspath(run_dir))} · report written '
             f'{datetime.datetime.now().strftime("%Y-%m-%d %H:%M")}</div>']
    run_cfg = config.get("run", {}) if isinstance(config.get("run"), dict) else {}
    parts.append('<div class="kpi" id="overview">'
                 f'<div>generations<b>{len(gens)}{"" if "generations" not in run_cfg else " / " + str(run_cfg["generations"])}</b></div>'
                 f'<div>bodies per generation<b>{s_last["bodies"]}</b></div>'
                 f'<div>best fitness (gen {last})<b>{_num(s_last["best_fitness"])}</b></div>'
                 f'<div>Ant (gen {last})<b>{_num(s_last["ant_fitness"])}</b></div>'
                 f'<div>best vs Ant<b id="vs-ant">{html.escape(s_last["vs_ant"])}</b></div>'
                 f'<div>env steps per body (gen {last})<b>{s_last["env_steps"] if s_last["env_steps"] is not None else "n/a"}</b></div>'
                 "</div>")
    rule = query.fitness_rule(config)
    notes = [F.t0_note([True] * r["never_beat_t0"] + [False] * (r["trained"] - r["never_beat_t0"]),
                       f"generation {r['generation']}", rule) for r in summary]
    parts.append(f'<p class="muted" id="fitness-rule">fitness: run.fitness {html.escape(rule)} '
                 f'({html.escape(_RULES.get(rule, ""))}); each body\'s fitness_step is the env step of the '
                 'evaluation that gave it (mean-last: the first averaged), its train_return the training return '
                 'of that evaluation, its t0_return the evaluation at t = 0, before any update. '
                 f'{html.escape(_fitness_reward_text(config))}</p>')
    if any(notes):
        parts.append('<div class="note" id="t0-note">' + "".join(f"<p>{html.escape(n)}</p>" for n in notes if n)
                     + "</div>")
    parts.append(_section("run-config", "Config", _config_html(config)))
    shown = [{**r, "never_beat_t0": f"{r['never_beat_t0']} of {r['trained']}"} for r in summary]
    parts.append(_section("summary", "Per-generation summary",
                          draw.html_table(shown, SUMMARY_COLUMNS, table_id="summary-table")
                          + '<p class="muted">best/mean over evolved bodies (mean of finite fitness); '
                            'vs_ant: best/ant where the Ant\'s fitness is positive, else best - ant; '
                            'env_steps per body; wall_s from metrics.csv; diversity of the evolved bodies: '
                            'distinct_legs (leg counts), distinct_joints (joint patterns: the joint kinds of '
                            'each leg), genome_distance (mean over pairs: segment slots of another joint kind '
                            '+ length and body size differences in metres); never_beat_t0: the bodies trained in '
                            'the generation (kept survivors are not) whose fitness is not above their t = 0 '
                            'evaluation.</p>'))

    parts.append(_learned_section(run_dir, gens))

    say("figures")
    ant_body = ('<div class="figs">' + _img(draw.best_vs_ant_png(run_dir), "fig-best-vs-ant", "best evolved fitness vs the Ant")
                + f'<div>{draw.html_table(query.versus_ant(summary), table_id="ant-table")}</div></div>')
    parts.append(_section("ant", "Best evolved body vs the Ant", ant_body))
    say("lineage")
    svg = draw.lineage_svg(lin, highlight=(last, best), svg_id="lineage-tree")
    births = query.births(lin)
    lineage_body = (f'<p class="muted">Columns are generations, rows individual slots. Hover a node for its '
                    f'fitness and operators; red: the ancestry of generation {last}\'s best body (individual {best}).</p>'
                    f'<div class="scroll">{svg}</div>'
                    f'<details id="births"><summary>Every birth ({len(births)}) and its operators</summary>'
                    f'{draw.html_table(births, table_id="births-table")}</details>')
    parts.append(_section("lineage", "Lineage", lineage_body))

    pop = query.population(run_dir, last)
    bodies = draw.html_table(pop, POPULATION_COLUMNS, table_id="population-table", highlight="best")
    if pictures:
        say(f"stills of {g_last.size} bodies")
        env_cfg = run_config.env_config(config)
        images = [render.body_image(g, env_cfg) for g in g_last.genomes]
        caps = [f"ind {r['individual']}{' (Ant)' if r['role'] == rundir.ROLE_ANT else ''}{' best' if r['best'] else ''}: "
                f"{_num(r['fitness'])}, {r['legs']} leg{'' if r['legs'] == 1 else 's'} / {r['segments']} seg" for r in pop]
        bodies = draw.images_html(images, caps, img_class="body") + bodies
    else:
        bodies = '<p class="muted">(pictures left out: --no-render)</p>' + bodies
    parts.append(_section("bodies", f"The bodies of generation {last}", bodies))

    if pictures:
        say(f"animation of individual {best}")
        anim = render.animate(run_dir, last, best, frames=frames, progress=say)
        res = anim.result
        ending = f" {html.escape(res.ending()[:1].upper() + res.ending()[1:])}." if res.ended else ""
        parts.append(_section(
            "animation", f"The best body walking (generation {last}, individual {best})",
            _img(anim.gif, "best-animation", "the best body's policy walking", cls="animation", mime="image/gif")
            + f'<p class="muted" id="animation-note">{res.frames} frames of the saved policy replayed in CPU MuJoCo.{ending} '
              'The replay check (as <code>python -m evojax_morph.render</code> states it):</p>'
            + '<ul id="replay-check">' + "".join(f"<li>{html.escape(line)}</li>" for line in res.check.lines()) + "</ul>"))
        if on_check is not None:
            on_check(res.check)
    curves = "".join(_img(draw.fitness_curves_png(run_dir, gen), f"fig-curves-{gen:03d}",
                          f"fitness curves of generation {gen}") for gen in gens)
    parts.append(_section("curves", "Fitness curves (evaluation return over training, per body)",
                          f'<div class="figs">{curves}</div>'))

    parts.append(f"<script>{_CHECK_JS}</script>")
    return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>evojax-morph report: {html.escape(name)}</title><style>{_CSS}</style></head>"
            f"<body>{''.join(parts)}</body></html>\n")


def output_path(run_dir: str | os.PathLike, out: str | None = None) -> tuple[str, str]:
    """(the run directory, the report's path, default RUN_DIR/report.html), both checked: a run
    directory, and a file that can be written (RunDirError, ReportError)."""
    run_dir = rundir.check_run_dir(run_dir)
    out = out or os.path.join(run_dir, "report.html")
    check_output(out)
    return run_dir, out


def check_output(out: str) -> None:
    """ReportError naming ``out`` when the report cannot be written there."""
    try:
        files.check_output_file(out, "report file")
    except files.OutputError as e:
        raise ReportError(str(e)) from None


def write(run_dir: str | os.PathLike, out: str | None = None, frames: int = DEFAULT_FRAMES, pictures: bool = True,
          progress=None, on_check=None) -> str:
    """Write the report (default ``RUN_DIR/report.html``, atomically, its missing folders
    created); returns the path. Whether ``out`` can be written is checked first, before the
    seconds of rendering (ReportError)."""
    run_dir, out = output_path(run_dir, out)
    page = build(run_dir, frames=frames, pictures=pictures, progress=progress, on_check=on_check)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    files.atomic_write(out, page)
    return out
