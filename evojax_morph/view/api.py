"""Everything for exploring a run directory under one name (code written before the split).

The functions live where their concern does: :mod:`evojax_morph.view.query` (a run as plain
data: summaries, populations, curves, lineage), :mod:`evojax_morph.view.draw` (that data as
HTML, SVG and PNG) and :mod:`evojax_morph.render` (MuJoCo pictures: body stills, a policy's
GIF). Import those directly; this module only re-exports them. The functions that render
choose MuJoCo's OpenGL backend first (``render.setup_gl``); importing changes nothing.
"""

from __future__ import annotations

from evojax_morph.view.draw import (best_vs_ant_png, data_uri, fitness_curves_png, html_table, images_html,
    lineage_svg, png_bytes)
from evojax_morph.view.query import (Lineage, ancestry, births, curves, describe_ops, lineage, population, summary,
    versus_ant)
from evojax_morph.view.render import Animation, BODY_SIZE, animate, body_image, body_images

__all__ = [
    "summary", "versus_ant", "population", "curves", "ancestry", "lineage", "Lineage", "births", "describe_ops",
    "html_table", "fitness_curves_png", "best_vs_ant_png", "lineage_svg", "png_bytes", "data_uri", "images_html",
    "body_image", "body_images", "animate", "Animation", "BODY_SIZE",
]
