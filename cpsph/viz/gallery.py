"""The gallery's records, tables and index (plain Python: no pictures made here).

A notebook declares its figures (``FIGURES = {"fig01": {...}}``), draws them into the gallery folder and
calls :func:`record` once per figure with what it measured; ``python -m cpsph.viz.gallery DIR [--scaling
FILE]`` then writes ``DIR/table2.md``, ``DIR/table3.md`` (from ``cpsph scaling --json`` lines) and
``DIR/README.md``, every figure inline with its caption, the paper figure it regenerates, the resolution,
the command and one sentence comparing it with the paper. :func:`table1` is written by notebook 01.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from .. import paper
from ..config import env

# the paper's tables (docs/method.md section 6)
PAPER_TABLE1 = paper.TABLE1
TABLE1_TIMES = paper.TABLE1_TIMES
PAPER_CPUS = paper.CPUS
PAPER_PER_STEP = paper.S_PER_STEP
PAPER_FIRST_STEP_81 = {cpus: s for (n, cpus), s in paper.FIRST_STEP.items() if n == 81}


EXTRA_FIGURES = ("stability", "speed_accuracy")  # past the paper: notebooks 06 and 07
# screenshots of the interactive views and of ParaView, copied here from the tests' build/browser and
# build/paraview (not drawn by `make gallery`): listed when present
SCREENSHOTS = (
    ("explore_notebook.png", "`explore(result)` in JupyterLab, headless Chromium (`tests/test_browser.py`): "
     "dirichlet-constant, n = 9, after the test dragged the time slider to t = 0.02 and the plane to x = 0.26."),
    ("explore_app.png", "The case explorer, `cpsph explore dirichlet-constant` (`tests/test_browser.py`): "
     "n = 9 run from the page, its field and its red star on the speed-accuracy chart."),
    ("paraview.png", "ParaView 5.11 (Debian 12), `pvpython cpsph/tools/paraview_view.py DIR --screenshot` "
     "(`tests/test_paraview.py`): the XDMF of `cpsph run dirichlet-constant --n 9 --out DIR` at t = 0.5."),
)  # fmt: skip


def gallery_dir() -> Path:
    """Where the notebooks write their figures: ``$CPSPH_GALLERY`` when set (``make gallery`` sets it to the
    repository's ``gallery/``, the one place that writes the tracked gallery), else :func:`figures_dir`, a
    per-user folder, so a notebook run in the lab or as a script leaves the repository as it was."""
    folder = env("CPSPH_GALLERY")
    return Path(folder) if folder else figures_dir()


def figures_dir() -> Path:
    """The per-user folder of figures drawn outside ``make gallery``: ``figures/`` in the user's cache folder
    (platformdirs' ``user_cache_path("cpsph")``: ``$XDG_CACHE_HOME/cpsph`` or ``~/.cache/cpsph`` on Linux,
    ``~/Library/Caches/cpsph`` on macOS), beside the run cache's default place."""
    try:
        from platformdirs import user_cache_path

        base = user_cache_path("cpsph", appauthor=False)
    except ImportError:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "cpsph"
    return base / "figures"


def size() -> str:
    """The notebooks' size parameter: ``$CPSPH_SIZE`` (``tiny`` | ``quick`` | ``paper``), default ``quick``."""
    value = env("CPSPH_SIZE")
    if value not in ("tiny", "quick", "paper"):
        raise ValueError(f"CPSPH_SIZE: {value!r}; known: tiny, quick, paper")
    return value


def record(fig: str, declared: dict, *, resolution: str, comparison: str, notebook: str, numbers=None, folder=None):
    """Write ``<folder>/<fig>.json``: the declared caption and paper figure plus what this run measured."""
    folder = Path(folder) if folder else gallery_dir()
    folder.mkdir(parents=True, exist_ok=True)
    entry = {
        "figure": fig,
        **declared,
        "resolution": resolution,
        "comparison": comparison,
        "notebook": notebook,
        "size": size(),
        "numbers": numbers or {},
    }
    (folder / f"{fig}.json").write_text(json.dumps(entry, indent=1) + "\n")
    return entry


def _cell(ours, paper):
    if ours is None:
        return "-"
    return f"{ours:.5f} ({paper:.5f})" if paper is not None else f"{ours:.5f}"


def table1(rows, *, folder=None, note: str = "", best=None) -> str:
    """``rows = [(n, d0, dt, [centre error at 0.02, 0.1, 0.3, 0.5])]`` -> ``table1.md`` (the paper's in brackets).

    ``best = (method, {n: [centre errors]})`` adds that scheme's errors at the same n and times.
    """
    label, extra = best if best is not None else (None, {})
    times = ("0.02", "0.1", "0.3", "0.5")
    head = "| n | d0 | dt | " + " | ".join(f"t = {t}" for t in times)
    rule = "|---|---|---|" + "---|" * len(times)
    if label:
        head += " | " + " | ".join(f"{label}, t = {t}" for t in times)
        rule += "---|" * len(times)
    lines = [
        "# Table 1: absolute error at the centre (0.5, 0.5, 0.5), dirichlet-constant",
        "",
        "Each cell: cpsph (the paper's Table 1 in brackets, dt = 1e-4). "
        + note
        + (
            f" The last columns: {label}, the most accurate scheme of notebook 07, same particles and dt rule."
            if label
            else ""
        ),
        "",
        head + " |",
        rule,
    ]
    for n, d0, dt, errs in rows:
        paper = PAPER_TABLE1.get(n, (None,) * 4)
        cells = " | ".join(_cell(e, p) for e, p in zip(errs, paper))
        if label:
            cells += " | " + " | ".join(f"{e:.2e}" if e is not None else "-" for e in extra.get(n, (None,) * 4))
        lines.append(f"| {n} | {d0:.4g} | {dt:.3g} | {cells} |")
    text = "\n".join(lines) + "\n"
    folder = Path(folder) if folder else gallery_dir()
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "table1.md").write_text(text)
    return text


def read_scaling(path) -> list[dict]:
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip().startswith("{")]


def tables_2_3(rows: list[dict], folder) -> tuple[str, str]:
    """Tables 2 and 3 from ``cpsph scaling --json`` rows, beside the paper's."""
    folder = Path(folder)
    cores = os.cpu_count()
    t2 = [
        "# Table 2: the first step (set-up) and a later step, seconds",
        "",
        f"cpsph `scaling` on this machine ({cores} cores; one numba thread per rank), dirichlet-constant. The "
        "paper's first step includes an all-pairs neighbour marking; cpsph's set-up (a KD-tree neighbour search "
        "and the weights; dt is given, so no spectral radius is estimated) is its counterpart.",
        "",
        "| n | particles | ranks | cpsph set-up | cpsph s/step | paper (81^3) first step | paper s/step (same n) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        first = PAPER_FIRST_STEP_81.get(r["ranks"])
        per = paper.s_per_step(r["n"], r["ranks"])
        t2.append(
            f"| {r['n']} | {r['particles']} | {r['ranks']} | {r['setup_s']:.2f} | {r['s_per_step']:.4f} | "
            f"{first if first is not None else '-'} | {per if per is not None else '-'} |"
        )
    t2 += ["", "Paper, 81^3 = 531441 particles: 1 CPU 3182 s first step, 68.67 s per step; 60 CPUs 58.4 s, 1.285 s."]
    ns = sorted({r["n"] for r in rows})
    ranks = sorted({r["ranks"] for r in rows})
    t3 = [
        "# Table 3: seconds per step by the number of processes, speed-up and efficiency",
        "",
        f"cpsph `scaling` on this machine ({cores} cores); each cell: s/step (speed-up, efficiency). "
        "The paper's rows (1 / 2 / 12 / 24 / 36 / 60 CPUs) follow.",
        "",
        "| n | particles | " + " | ".join(f"{k} rank{'s' if k > 1 else ''}" for k in ranks) + " |",
        "|---|---|" + "---|" * len(ranks),
    ]
    for n in ns:
        by = {r["ranks"]: r for r in rows if r["n"] == n}
        cells = [
            f"{by[k]['s_per_step']:.4f} ({by[k]['speedup']:.2f}, {by[k]['efficiency']:.2f})" if k in by else "-"
            for k in ranks
        ]
        t3.append(f"| {n} | {next(iter(by.values()))['particles']} | " + " | ".join(cells) + " |")
    t3 += ["", "| paper n | " + " | ".join(f"{c} CPU" for c in PAPER_CPUS) + " |", "|---|" + "---|" * len(PAPER_CPUS)]
    for n, per in PAPER_PER_STEP.items():
        t3.append(f"| {n} | " + " | ".join(f"{v:g}" for v in per) + " |")
    text2, text3 = "\n".join(t2) + "\n", "\n".join(t3) + "\n"
    (folder / "table2.md").write_text(text2)
    (folder / "table3.md").write_text(text3)
    return text2, text3


def readme(folder, *, command: str = "make gallery", minutes: float | None = None) -> str:
    """``folder/README.md`` from the figure records (``fig*.json``) and the tables present."""
    folder = Path(folder)
    records = sorted(folder.glob("fig*.json")) + [
        folder / f"{k}.json" for k in EXTRA_FIGURES if (folder / f"{k}.json").exists()
    ]
    entries = [json.loads(p.read_text()) for p in records]
    sizes = sorted({e["size"] for e in entries})
    out = [
        "# Gallery: the figures and tables of Jiang et al., Acta Physica Sinica 66, 130201 (2017)",
        "",
        f"Generated by `{command}` (notebook size: {', '.join(sizes) or '-'}) from the notebooks in "
        "[`notebooks/`](../notebooks); every figure's resolution is in its entry. Numeric values are markers, "
        "exact or reference solutions are lines, and the 3-D renders share one view across the panels of a "
        "figure, and one colour range unless the caption says each panel has its own. "
        "`make gallery SIZE=paper` uses the paper's resolutions.",
    ]
    if minutes is not None:
        out += [
            "",
            f"The last `{command}` took {minutes:.1f} minutes on a {os.cpu_count()}-core machine (runs found in "
            "the cache are read, not recomputed: with an empty cache it takes longer).",
        ]
    out += ["", "## Tables", ""]
    for name, what in (
        ("table1.md", "Table 1, centre errors, with the paper's numbers beside each cell"),
        ("table2.md", "Table 2, first-step and per-step times beside the paper's"),
        ("table3.md", "Table 3, per-step times by process count beside the paper's"),
    ):
        if (folder / name).exists():
            out.append(f"- [{name}]({name}): {what}.")
    if (folder / "table1.md").exists():
        out += ["", *(folder / "table1.md").read_text().splitlines()[2:]]
    advice = next((e["numbers"].get("advice") for e in entries if e["figure"] == "speed_accuracy"), None)
    if advice:
        out += ["", "## Which method to pick (from notebook 07's runs)", ""]
        out += [f"- {line}" for line in advice.values()]
    out += ["", "## Figures", ""]
    for e in entries:
        out += [
            f"### {e['figure']}: {e['title']}",
            "",
            f"![{e['figure']}]({e['figure']}.png)",
            "",
            f"{e['caption']}",
            "",
            f"- Regenerates: the paper's {e['paper']}.",
            f"- Resolution: {e['resolution']}.",
            f"- Command: `{command}` (notebook `notebooks/{e['notebook']}.py`, size `{e['size']}`).",
            f"- Against the paper: {e['comparison']}",
            "",
        ]
    shots = [(name, caption) for name, caption in SCREENSHOTS if (folder / name).exists()]
    if shots:
        out += ["## Interactive views and ParaView", ""]
        for name, caption in shots:
            out += [f"![{name[:-4]}]({name})", "", caption, ""]
    text = "\n".join(out)
    (folder / "README.md").write_text(text)
    return text


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m cpsph.viz.gallery", description=__doc__.splitlines()[0])
    p.add_argument("folder", nargs="?", default="gallery")
    p.add_argument("--scaling", help="a file of `cpsph scaling --json` lines (Tables 2-3)")
    p.add_argument("--command", default="make gallery")
    p.add_argument("--minutes", type=float, help="the gallery's wall time, for the index")
    args = p.parse_args(argv)
    if args.scaling and Path(args.scaling).exists():
        tables_2_3(read_scaling(args.scaling), args.folder)
    readme(args.folder, command=args.command, minutes=args.minutes)
    print(f"{args.folder}/README.md")


def e2_table(results) -> dict:
    """``{t: [(n, d0, e2), ...]}`` over ``results`` (one per resolution), for :func:`cpsph.viz.curves.e2_plot`."""
    table: dict = {}
    for r in results:
        for o in r.errors:
            if o["e2"] is not None:
                table.setdefault(o["t"], []).append((r.n, r.d0, o["e2"]))
    return table


def case_text(name: str) -> str:
    """The TOML text of built-in case ``name`` (what ``cpsph show NAME`` prints)."""
    from ..problem.case import builtin_text

    return builtin_text(name)


if __name__ == "__main__":
    main()
