"""``python -m evojax_morph.render RUN_DIR [--generation G] [--individual I] [--out DIR] ...``:
a run's body rendered (a still and a video of its policy) and its CPU replay checked
(``view/render.py``)."""

from __future__ import annotations

import argparse

from evojax_morph.body import genome as G
from evojax_morph.cli import command, xla_cache
from evojax_morph.store import rundir
from evojax_morph.store.generation import load_generation
from evojax_morph.view.gl import RenderError
from evojax_morph.view.render import (DEFAULT_EVERY, DEFAULT_FRAMES, DEFAULT_SIZE, MIN_EPISODES, MIN_SECONDS,
                                      Video, render_individual)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
        return w, h
    except ValueError:
        raise argparse.ArgumentTypeError(f"must look like 320x240, got {text!r}") from None


def main(argv: list[str] | None = None) -> int:
    p = command.Parser(
        prog="python -m evojax_morph.render",
        description="Render a run's trained body (PNG still + GIF/MP4 of its policy) and check the CPU replay.",
    )
    p.add_argument("run_dir")
    p.add_argument("--generation", type=int, help="default: the last complete generation")
    p.add_argument("--individual", type=int, help="default: the generation's fittest")
    p.add_argument("--out", help="output directory (default: RUN_DIR/renders)")
    p.add_argument("--format", choices=("gif", "mp4"), default="gif")
    p.add_argument("--frames", type=int, default=DEFAULT_FRAMES, help=f"most frames (default {DEFAULT_FRAMES})")
    p.add_argument("--every", type=int, default=DEFAULT_EVERY, help="a frame every N control steps (default 2)")
    p.add_argument("--size", type=_size, default=DEFAULT_SIZE, help="video WIDTHxHEIGHT (default 320x240)")
    p.add_argument("--seed", type=int, default=0, help="reset-noise seed of the replay (default 0)")
    p.add_argument("--episodes", type=int,
                   help=f"episodes replayed for the returns (default: td3.eval_episodes, at least {MIN_EPISODES})")
    p.add_argument("--min-seconds", type=float, default=MIN_SECONDS,
                   help=f"an episode that ends early is rendered on to this length (default {MIN_SECONDS:g})")
    p.add_argument("--allow-mismatch", action="store_true",
                   help="exit 0 even if the open-loop check finds the two simulators apart (default: exit 1)")
    args = p.parse_args(argv)
    xla_cache.enable()  # before JAX is imported: the replay check's program is kept for the next render
    try:  # render_individual checks the request before it chooses the OpenGL backend
        video = Video(args.format, args.frames, args.seed, args.every, tuple(args.size), args.episodes,
                      args.min_seconds)
        res = render_individual(args.run_dir, args.generation, args.individual, args.out, video,
                                progress=lambda m: print(m, flush=True))
    except (rundir.RunDirError, RenderError, G.GenomeError) as e:
        return command.fail(e)
    except OSError as e:  # the output was checked, yet a disk can fill or a folder vanish
        return command.fail(f"{e.filename or args.out}: cannot write: {e.strerror or e}", code=1)
    g = load_generation(args.run_dir, res.generation)
    genome = g.genomes[res.individual]
    print(f"generation {res.generation}, individual {res.individual} ({g.roles[res.individual]}, fitness "
          f"{g.fitness[res.individual]:.2f}): {_count(len(genome.legs), 'leg')}, "
          f"{_count(genome.num_segments, 'segment')}")
    print(f"wrote {res.still}")
    print(f"wrote {res.video} ({res.frames} frames)")
    if res.ended is not None:
        print(res.ending())
    return command.replay_verdict(res.check, args.allow_mismatch)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"
