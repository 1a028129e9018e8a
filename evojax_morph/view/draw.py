"""Plain data drawn as HTML, SVG and PNG: what the notebook displays and the report embeds.

The inputs are :mod:`evojax_morph.view.query`'s rows and :class:`~evojax_morph.view.query.Lineage`
(or a run directory to query), images as arrays or bytes; the outputs are strings and
bytes, shown anywhere: in a notebook (``IPython.display.HTML / SVG / Image``) or inlined
into one page. Nothing here needs OpenGL (MuJoCo pictures come from
:mod:`evojax_morph.view.render`).

* :func:`html_table` (rows as a ``<table>``), :func:`lineage_svg` (the family tree);
* :func:`fitness_curves_png`, :func:`best_vs_ant_png` (the paper's figures, as PNG bytes);
* :func:`png_bytes`, :func:`data_uri`, :func:`images_html` (images side by side).
"""

from __future__ import annotations

import base64
import html
import math
import os
import tempfile
from typing import Any, Iterable, Sequence

import numpy as np

from evojax_morph.store import figures, rundir
from evojax_morph.view import query

# ---------------------------------------------------------------------------------------
# Tables


def _fmt(v: Any, digits: int) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else ""
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.{digits}f}"
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(x, digits) for x in v)
    return str(v)


def html_table(rows: Sequence[dict], columns: Sequence[str] | None = None, digits: int = 2,
               table_id: str | None = None, highlight: str | None = None) -> str:
    """An HTML ``<table>`` of ``rows`` (dicts); ``columns`` picks and orders the keys
    (default: the first row's). Floats get ``digits`` decimals, None is blank. A row whose
    ``highlight`` key is truthy gets ``class="hl"`` (bold)."""
    if not rows:
        return "<p><em>(no rows)</em></p>"
    columns = list(columns or rows[0].keys())
    attr = f' id="{html.escape(table_id)}"' if table_id else ""
    out = [f'<table class="ej-table"{attr} style="border-collapse:collapse;font-size:13px">', "<thead><tr>"]
    out += [f'<th style="border-bottom:1px solid #888;padding:2px 8px;text-align:left">{html.escape(c)}</th>'
            for c in columns]
    out.append("</tr></thead><tbody>")
    for r in rows:
        hl = highlight and r.get(highlight)
        out.append('<tr class="hl" style="font-weight:bold">' if hl else "<tr>")
        for c in columns:
            v = r.get(c)
            align = "right" if isinstance(v, (int, float)) and not isinstance(v, bool) else "left"
            out.append(f'<td style="padding:2px 8px;text-align:{align}">{html.escape(_fmt(v, digits))}</td>')
        out.append("</tr>")
    out.append("</tbody></table>")
    return "".join(out)


# ---------------------------------------------------------------------------------------
# Figures (PNG bytes, redrawn from the CSV files)


def _plot_bytes(fn, *args) -> bytes:
    with tempfile.TemporaryDirectory() as d:
        path = fn(*args, out=os.path.join(d, "figure.png"))
        with open(path, "rb") as f:
            return f.read()


def fitness_curves_png(run_dir: str | os.PathLike, gen: int) -> bytes:
    """The paper's figure for generation ``gen`` (eval return per body over training) as PNG
    bytes (:func:`evojax_morph.store.figures.fitness_curves`, drawn into memory)."""
    return _plot_bytes(figures.fitness_curves, run_dir, gen)


def best_vs_ant_png(run_dir: str | os.PathLike) -> bytes:
    """Best and mean evolved fitness per generation against the Ant, as PNG bytes."""
    return _plot_bytes(figures.best_vs_ant, run_dir)


# ---------------------------------------------------------------------------------------
# Lineage


def _color(t: float | None) -> str:
    """Fitness in [0, 1] -> a blue-to-yellow colour (viridis-like); None -> grey."""
    if t is None:
        return "#bbbbbb"
    stops = [(0.267, 0.005, 0.329), (0.229, 0.322, 0.546), (0.128, 0.567, 0.551), (0.369, 0.789, 0.383),
             (0.993, 0.906, 0.144)]
    t = min(max(t, 0.0), 1.0) * (len(stops) - 1)
    i = min(int(t), len(stops) - 2)
    f = t - i
    c = [a + (b - a) * f for a, b in zip(stops[i], stops[i + 1])]
    return "#" + "".join(f"{int(round(v * 255)):02x}" for v in c)


def lineage_svg(run_dir: str | os.PathLike | query.Lineage, highlight: tuple[int, int] | None = None,
                svg_id: str = "lineage") -> str:
    """An inline SVG of the run's lineage: generations as columns, bodies as nodes
    (coloured by fitness, the best of each generation ringed, the Ant a black square),
    edges parent -> child (solid: the body's parent, dashed: the co-parent whose legs were
    pooled in; grey: survivors kept into the next generation). ``highlight``: a node
    (generation, individual) whose ancestry is drawn in red. Every node is a
    ``<g class="node">`` with a ``<title>`` tooltip (fitness, origin, operators)."""
    lin = run_dir if isinstance(run_dir, query.Lineage) else query.lineage(run_dir)
    gens = lin.generations
    if not gens:
        return f'<svg id="{html.escape(svg_id)}" xmlns="http://www.w3.org/2000/svg" width="10" height="10"></svg>'
    rows = 1 + max(i for _, i in lin.nodes)
    big = rows > 40
    row_h = 10 if big else 30
    col_w = 80 if big else 230
    r = 3.5 if big else 9
    left, top, bottom = 60, 40, 30
    width = max(left + 30 + col_w * (len(gens) - 1) + (60 if big else 210), 760)
    height = top + row_h * rows + bottom
    col = {g: left + 30 + k * col_w for k, g in enumerate(gens)}

    def xy(k):
        return col[k[0]], top + row_h * k[1] + row_h / 2

    fit = [n["fitness"] for n in lin.nodes.values() if n["fitness"] is not None]
    lo, hi = (min(fit), max(fit)) if fit else (0.0, 1.0)
    span = hi - lo if hi > lo else 1.0
    marked = lin.ancestors(*highlight) if highlight and tuple(highlight) in lin.nodes else set()

    out = [f'<svg id="{html.escape(svg_id)}" class="lineage" xmlns="http://www.w3.org/2000/svg" '
           f'width="{width}" height="{height}" viewBox="0 0 {width} {height}" '
           'style="font-family:sans-serif;background:#fff">']
    for g in gens:
        out.append(f'<text x="{col[g]}" y="20" text-anchor="middle" font-size="12" font-weight="bold">gen {g}</text>')
    if not big:
        for i in range(rows):
            out.append(f'<text x="8" y="{top + row_h * i + row_h / 2 + 4}" font-size="10" fill="#666">ind {i}</text>')
    styles = {"survived": 'stroke="#b0b0b0" stroke-width="1.5"',
              "parent": 'stroke="#3465a4" stroke-width="1.6"',
              "co-parent": 'stroke="#3465a4" stroke-width="1.2" stroke-dasharray="4 3"'}
    for e in lin.edges:
        (x1, y1), (x2, y2) = xy(e["src"]), xy(e["dst"])
        style = styles[e["kind"]]
        if e["src"] in marked and e["dst"] in marked:
            style = style.replace("#3465a4", "#cc0000").replace("#b0b0b0", "#cc0000")
        cls = "edge " + e["kind"]
        if e["kind"] == "survived":
            out.append(f'<line class="{cls}" x1="{x1 + r}" y1="{y1}" x2="{x2 - r}" y2="{y2}" {style}/>')
        else:
            mx = (x1 + x2) / 2
            out.append(f'<path class="{cls}" d="M{x1 + r},{y1} C{mx},{y1} {mx},{y2} {x2 - r},{y2}" fill="none" {style}/>')
    for k, n in lin.nodes.items():
        x, y = xy(k)
        t = None if n["fitness"] is None else (n["fitness"] - lo) / span
        fill = _color(t)
        stroke = "#cc0000" if k in marked else "#222"
        sw = 2.5 if (n["best"] or k in marked) else 0.8
        fit_txt = "n/a" if n["fitness"] is None else f"{n['fitness']:.1f}"
        ops = query.describe_ops(n["ops"])
        title = (f"generation {k[0]}, individual {k[1]} ({n['role']}): fitness {fit_txt}; {n['origin']}"
                 + (f"; {ops}" if ops and n["origin"] == "child" else "") + ("; best of its generation" if n["best"] else ""))
        out.append(f'<g class="node {n["origin"]}" data-gen="{k[0]}" data-ind="{k[1]}"><title>{html.escape(title)}</title>')
        if n["role"] == rundir.ROLE_ANT:
            out.append(f'<rect x="{x - r}" y="{y - r}" width="{2 * r}" height="{2 * r}" fill="#111" stroke="{stroke}" '
                       f'stroke-width="{sw}"/>')
            if not big:
                out.append(f'<text x="{x + r + 4}" y="{y + 4}" font-size="10" font-weight="bold" stroke="#fff" '
                           f'stroke-width="3" paint-order="stroke">Ant {fit_txt}</text>')
        else:
            out.append(f'<circle cx="{x}" cy="{y}" r="{r}" fill="{fill}" stroke="{stroke}" stroke-width="{sw}"/>')
            if n["best"]:
                out.append(f'<circle cx="{x}" cy="{y}" r="{r + 3}" fill="none" stroke="{stroke}" stroke-width="1"/>')
            if not big:
                label = fit_txt + (f"  {ops}" if n["origin"] == "child" else "")
                out.append(f'<text x="{x + r + 5}" y="{y + 4}" font-size="9" fill="#333" stroke="#fff" '
                           f'stroke-width="3" paint-order="stroke">{html.escape(label)}</text>')
        out.append("</g>")
    # legend
    ly = height - 12
    out.append(f'<g class="legend" font-size="10"><line x1="{left}" y1="{ly}" x2="{left + 24}" y2="{ly}" {styles["parent"]}/>'
               f'<text x="{left + 28}" y="{ly + 3}">parent (body)</text>'
               f'<line x1="{left + 110}" y1="{ly}" x2="{left + 134}" y2="{ly}" {styles["co-parent"]}/>'
               f'<text x="{left + 138}" y="{ly + 3}">co-parent (legs)</text>'
               f'<line x1="{left + 230}" y1="{ly}" x2="{left + 254}" y2="{ly}" {styles["survived"]}/>'
               f'<text x="{left + 258}" y="{ly + 3}">survived</text>'
               f'<rect x="{left + 315}" y="{ly - 5}" width="10" height="10" fill="#111"/>'
               f'<text x="{left + 330}" y="{ly + 3}">Ant baseline</text>'
               f'<text x="{left + 405}" y="{ly + 3}">colour: fitness {lo:.1f} (dark) .. {hi:.1f} (yellow)</text></g>')
    out.append("</svg>")
    return "".join(out)


# ---------------------------------------------------------------------------------------
# Images


def png_bytes(image: np.ndarray) -> bytes:
    """An (H, W, 3 or 4) uint8 image as PNG bytes."""
    import imageio.v3 as iio

    return iio.imwrite("<bytes>", np.asarray(image), extension=".png")


def data_uri(data: bytes, mime: str = "image/png") -> str:
    """``data:MIME;base64,...`` for inlining bytes into HTML."""
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def images_html(images: Iterable[np.ndarray | bytes], captions: Iterable[str] | None = None,
                img_class: str = "body") -> str:
    """HTML showing images side by side (a wrapping row of ``<figure>``s with captions);
    arrays become inline PNGs, bytes are taken as PNG (or GIF) files."""
    images = list(images)
    captions = list(captions) if captions is not None else [""] * len(images)
    out = ['<div class="ej-images" style="display:flex;flex-wrap:wrap;gap:8px">']
    for im, cap in zip(images, captions):
        data = im if isinstance(im, (bytes, bytearray)) else png_bytes(im)
        mime = "image/gif" if bytes(data[:3]) == b"GIF" else "image/png"
        out.append(f'<figure style="margin:0;text-align:center;font-size:11px">'
                   f'<img class="{html.escape(img_class)}" src="{data_uri(bytes(data), mime)}" alt="{html.escape(cap)}"/>'
                   f'<figcaption>{html.escape(cap)}</figcaption></figure>')
    out.append("</div>")
    return "".join(out)
