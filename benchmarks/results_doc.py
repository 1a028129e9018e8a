"""The blocks of ``benchmarks/RESULTS.md`` that a script prints, written by that script, so
that the figures they hold cannot drift from the CSVs in the repository:

    python benchmarks/results_doc.py            # rewrite every block from the committed CSVs
    python benchmarks/results_doc.py --check    # exit 1 naming the blocks that differ
    python benchmarks/results_doc.py --plot     # and draw benchmarks/speed.png from the rows

A block is a comment naming the command, then a ``text`` fence holding its output:

    <!-- results_doc: parity.py compare --task walk --no-table -->
    ```text
    ...
    ```

Only commands that read files and compute nothing heavy are allowed: ``parity.py compare``,
which reads ``benchmarks/parity/<task>/*.csv``, and ``rows NAME FIGURE ...``, the latest row of
each configuration (device, size, options) of ``benchmarks/results/NAME.csv`` with its date,
commit and device, then the figures named (``python -m benchmarks`` writes those rows, ``add``
those of a GPU call's --json). ``tests/test_results_doc.py`` runs the check.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import shlex
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "RESULTS.md")
RESULTS_DIR = os.path.join(HERE, "results")  # rows.RESULTS, without importing it here
BLOCK = re.compile(r"(<!-- results_doc: (?P<cmd>[^\n]*?) -->\n```text\n)(?P<out>.*?)(```\n)", re.S)


def latest(path: str) -> list[dict]:
    """The rows of a results CSV, the last of each configuration (device, size, options), by date."""
    import rows  # a sibling, standard library only

    last = {}
    for r in sorted(rows.read(path), key=lambda r: r["date"]):  # stable: a day's rows stay in file order
        last[(r["device"], r["size"], r["options"])] = r
    return sorted(last.values(), key=lambda r: r["date"])


def rows_table(name: str, figures: list[str]) -> str:
    """A text table of ``latest`` rows of ``RESULTS_DIR/NAME.csv``: day, commit, device, size, status,
    the ``figures`` (blank where a row has none), then the options."""
    path = os.path.join(RESULTS_DIR, f"{name}.csv")
    rs = latest(path)
    if not rs:
        raise SystemExit(f"error: rows {name}: no rows in {path}")
    unknown = [f for f in figures if f not in rs[0]]
    if unknown:
        raise SystemExit(f"error: rows {name}: no column {', '.join(unknown)} in {path}")
    head = ["day", "commit", "device", "size", "status", *figures, "options"]
    body = [[r["date"][:10], r["commit"], r["device"].removeprefix("NVIDIA "), r["size"], r["status"],
             *(r[f] for f in figures), r["options"]] for r in rs]
    width = [max(len(str(x)) for x in col) for col in zip(head, *body)]
    lines = ["  ".join(str(x).ljust(w) for x, w in zip(line, width)).rstrip() for line in [head, *body]]
    return "\n".join(lines) + "\n"


def _number(x: str) -> float | None:
    try:
        return float(x)
    except (TypeError, ValueError):
        return None


def speed_points() -> dict[str, list[tuple[float, float, str]]]:
    """(envs, steps/s, device) per series, from the rows: bare physics (padded mixed bodies and
    the plain Ant, at P x E envs) and training agent-steps/s (at P x E)."""
    series = {"physics: padded mixed": [], "physics: plain Ant": [], "train: agent-steps/s": []}
    for name, columns in (("physics", (("padded_phys_s", "physics: padded mixed"), ("plain_phys_s", "physics: plain Ant"))),
                          ("train", (("agent_steps_s", "train: agent-steps/s"),))):
        for r in latest(os.path.join(RESULTS_DIR, f"{name}.csv")):
            envs = _number(r.get("batch")) or ((_number(r.get("P")) or 0) * (_number(r.get("E")) or 0))
            for column, label in columns:
                y = _number(r.get(column))
                if envs and y:
                    series[label].append((envs, y, r["device"].removeprefix("NVIDIA ")))
    return series


def plot_speed(path: str = os.path.join(HERE, "speed.png")) -> None:
    """Steps/s against envs, log axes: physics (padded and plain) and training side by side, one
    marker per series and one colour per device."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = speed_points()
    devices = sorted({d for points in series.values() for _, _, d in points})
    colour = {d: f"C{i}" for i, d in enumerate(devices)}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.0))
    for ax, bench, ylabel in zip(axes, ("physics", "train"), ("physics steps/s", "agent-steps/s (training)")):
        for (label, points), marker in zip(series.items(), "os^"):
            for d in devices if label.startswith(bench) else ():
                xy = [(x, y) for x, y, dev in points if dev == d]
                if xy:
                    ax.scatter(*zip(*xy), marker=marker, color=colour[d], label=f"{label.split(': ')[1]} ({d})", alpha=0.8)
        ax.set(xscale="log", yscale="log", xlabel="envs (bodies x envs a body)", ylabel=ylabel,
               title=f"{bench}.csv, the latest row of each configuration")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80, metadata={"Software": None})
    plt.close(fig)
    print(f"wrote {path}")


def output(cmd: str) -> str:
    """What ``cmd`` (``parity.py compare ...`` or ``rows NAME FIGURE ...``) prints, run in this process."""
    argv = shlex.split(cmd)
    if argv[:1] == ["rows"] and len(argv) >= 2:
        return rows_table(argv[1], argv[2:])
    if argv[:2] != ["parity.py", "compare"]:
        raise SystemExit(f"error: {RESULTS}: results_doc runs only 'parity.py compare ...' and 'rows NAME ...', got {cmd!r}")
    import parity  # a sibling, on sys.path as this script's folder (tests/test_results_doc.py puts it there)

    buf = io.StringIO()
    # run where the command is written from (a --dir is relative to benchmarks/), whatever the caller's folder
    with contextlib.redirect_stdout(buf), contextlib.chdir(HERE):
        rc = parity.main(argv[1:])
    if rc:
        raise SystemExit(f"error: {cmd!r} exited {rc}")
    return buf.getvalue()


def stale(text: str) -> list[tuple[str, str]]:
    """(command, its current output) of every block whose text differs from it."""
    return [(m["cmd"], out) for m in BLOCK.finditer(text) if (out := output(m["cmd"])) != m["out"]]


def rewrite(text: str) -> str:
    return BLOCK.sub(lambda m: m.group(1) + output(m["cmd"]) + m.group(4), text)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--check", action="store_true", help="exit 1 if a block differs from its command's output")
    p.add_argument("--plot", action="store_true", help="also draw benchmarks/speed.png from the rows")
    a = p.parse_args(argv)
    with open(RESULTS, encoding="utf-8") as f:
        text = f.read()
    from rows import check_or_rewrite  # a sibling, standard library only

    n = len(BLOCK.findall(text))
    stale_names = [f"the block of '{cmd}'" for cmd, _ in stale(text)] if a.check else []
    rc, changed = check_or_rewrite(RESULTS, text, a.check, stale_names, rewrite, "results_doc.py")
    if not a.check:
        print(f"{RESULTS}: {n} blocks, {'rewritten' if changed else 'already current'}")
    if a.plot:
        plot_speed()
    return rc


if __name__ == "__main__":
    sys.exit(main())
