"""CPU seconds of the index's across-case figures (level ladders, Dutch-roll planes, CAP charts) and of the
figures with log axes (loop Bode/Nichols, LOES fit): ``fbwhq.plots`` before (a copy of ``src/fbwhq/plots.py`` at
BEFORE, loaded from git) against now, in one process, alternately; and how many pixels of their PNGs differ.

Session 8 (issue 16): the index figures are laid out once by ``plots._grid_layout`` (``plots._one_axes_layout``)
instead of constrained layout, and every log axis labels its ticks as plain text (``plots._PlainLogFormatter``:
``10⁻¹`` instead of the mathtext ``$\\mathdefault{10^{-1}}$``, parsed per string and renderer).

Inputs: the index figures of the campaign (``fbwhq report --all``: every bundled model graded), as
``fbwhq.report.build._index_figures`` draws them; with ``--cache DIR`` (a design cache folder:
``{"case": id, "result": DesignResult.to_dict()}``) also the loop and LOES figures of ``--cases``, as the report draws
them. Per figure: the medians over REPEATS of the CPU seconds (``time.process_time``) of the build alone and of
build + ``plots.save_figure`` (PNG and SVG), each version in turn (old, new, old, new, ...), and the fraction of
PNG pixels that differ between the two versions. The load average is printed before and after (2 shared cores:
seconds are inflated by the load; compare the ratios).

Run: ``PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_figures_index.py [--cache DIR]
[--cases 1a,2e] [--repeats 5] [--out benchmarks/results/figures-index.md]``
"""

from __future__ import annotations

import argparse
import datetime
import glob
import json
import os
import statistics
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from _revision import module_at
from fbwhq import plots

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "0b668c0"


def _old_plots(before=None):
    return module_at(before or BEFORE, "src/fbwhq/plots.py", "fbwhq._plots_before")


def _index_calls():
    """[(file stem, function name, args, kwargs)] of the index figures, as report.build._index_figures makes them."""
    from fbwhq.analysis import analyse
    from fbwhq.criteria import load_spec
    from fbwhq.grading import grade
    from fbwhq.model import list_cases, load_model
    from fbwhq.report.build import _index_figures

    spec = load_spec("mil-f-8785c")
    cases = []
    for c in list_cases():
        m = load_model(c["id"])
        cases.append(SimpleNamespace(assessment=grade(m, spec, analysis=analyse(m))))
    calls = []

    def recorder(name):
        def call(*a, **k):
            calls.append([name, a, k])
            return len(calls) - 1
        return call

    fake = SimpleNamespace(level_ladder_plot=recorder("level_ladder_plot"), cap_plot=recorder("cap_plot"),
                           dutch_roll_plane_plot=recorder("dutch_roll_plane_plot"),
                           save_figure=lambda i, path: calls[i].insert(0, Path(path).stem))
    _index_figures(cases, spec, Path(tempfile.gettempdir()), fake)
    return [tuple(c) for c in calls]


from fbwhq.report.build import _tau_limits  # noqa: E402  (as the report marks the LOES fits)


def _design_jobs(cache, cases):
    designs = {}
    for f in sorted(glob.glob(os.path.join(cache, "*.json"))):
        doc = json.loads(Path(f).read_text())
        if "result" in doc:
            designs[doc["case"]] = doc["result"]
    jobs = []
    for cid in cases:
        d = designs[cid]
        eq = d.get("equivalent") or {}
        jobs.append((f"loops-{cid}", lambda mod, d=d, cid=cid: mod.loop_plots(
            d, title=f"Case {cid}: loops broken at the actuator inputs")))
        if eq.get("fits"):
            jobs.append((f"loes-{cid}", lambda mod, eq=eq, cid=cid: mod.loes_fit_plot(
                eq["fits"], title=f"Case {cid} design: equivalent low-order systems", tau_limits=_tau_limits(eq))))
    return jobs


def _differing(a: Path, b: Path) -> float:
    from PIL import Image

    x, y = np.asarray(Image.open(a).convert("RGB")), np.asarray(Image.open(b).convert("RGB"))
    return float((x != y).any(axis=-1).mean()) if x.shape == y.shape else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default=None)
    ap.add_argument("--cases", default="1a,1d,2e,2g")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--before", default=BEFORE)
    ap.add_argument("--out", default=str(ROOT / "benchmarks/results/figures-index.md"))
    a = ap.parse_args(argv)
    old = _old_plots(a.before)
    jobs = [(stem, lambda mod, n=name, ar=args, kw=kw: getattr(mod, n)(*ar, **kw))
            for stem, name, args, kw in _index_calls()]
    if a.cache:
        jobs += _design_jobs(a.cache, a.cases.split(","))
    tmp = Path(tempfile.mkdtemp())
    for stem, make in jobs[:1] + jobs[-1:]:      # warm both (imports, fonts, the text memos' self-check)
        for name, mod in (("old", old), ("new", plots)):
            mod.save_figure(make(mod), tmp / f"warm-{name}.png")
    load0 = os.getloadavg()
    t = {stem: {"old": ([], []), "new": ([], [])} for stem, _ in jobs}
    for _ in range(a.repeats):                    # one pass = every figure, old then new
        for stem, make in jobs:
            for name, mod in (("old", old), ("new", plots)):
                t0 = time.process_time()
                fig = make(mod)
                t1 = time.process_time()
                mod.save_figure(fig, tmp / f"{stem}-{name}.png")
                t2 = time.process_time()
                t[stem][name][0].append(t1 - t0)
                t[stem][name][1].append(t2 - t0)
    load1 = os.getloadavg()
    rows = []
    for stem, _ in jobs:
        med = {k: (statistics.median(v[0]), statistics.median(v[1])) for k, v in t[stem].items()}
        diff = _differing(tmp / f"{stem}-old.png", tmp / f"{stem}-new.png")
        rows.append((stem, med["old"], med["new"], diff))
        print(f"{stem:22s} build {med['old'][0]:.3f} -> {med['new'][0]:.3f} s, build+save {med['old'][1]:.3f} -> "
              f"{med['new'][1]:.3f} s ({med['old'][1] / med['new'][1]:.2f}x), differing pixels {100 * diff:.2f} %")
    lines = ["# Index figures and log-axis figures: CPU seconds per figure (build; build + save_figure PNG + SVG), "
             "before and now", "", f"Written by `benchmarks/bench_figures_index.py` "
             f"({datetime.datetime.now(datetime.timezone.utc):%Y-%m-%dT%H:%M}Z). Before = `src/fbwhq/plots.py` at "
             f"{a.before}, loaded beside the current module; medians of {a.repeats} alternating runs per figure "
             f"(time.process_time); 2 shared CPU cores, load average {load0[0]:.1f} -> {load1[0]:.1f} (seconds are "
             "inflated by the load; compare the ratios).", "",
             "| figure | build before [s] | build now [s] | build+save before [s] | build+save now [s] "
             "| before/now | PNG pixels differing |", "|---|---|---|---|---|---|---|"]
    for stem, mo, mn, diff in rows:
        lines.append(f"| {stem} | {mo[0]:.3f} | {mn[0]:.3f} | {mo[1]:.3f} | {mn[1]:.3f} | {mo[1] / mn[1]:.2f}x | "
                     f"{100 * diff:.2f} % |")
    groups = {"index (all)": lambda s: not s.startswith(("loops-", "loes-")), "ladders": lambda s: s.startswith("ladder-"),
              "Dutch-roll planes": lambda s: s.startswith("dutch-roll-"), "CAP charts": lambda s: s.startswith("cap-"),
              "loops": lambda s: s.startswith("loops-"), "LOES": lambda s: s.startswith("loes-")}
    for label, sel in groups.items():
        rs = [r for r in rows if sel(r[0])]
        if not rs:
            continue
        bo, bn = sum(r[1][0] for r in rs), sum(r[2][0] for r in rs)
        so, sn = sum(r[1][1] for r in rs), sum(r[2][1] for r in rs)
        lines.append(f"| **{label}** ({len(rs)}) | {bo:.3f} | {bn:.3f} | {so:.3f} | {sn:.3f} | {so / sn:.2f}x | |")
        print(f"{label:22s} build {bo:.3f} -> {bn:.3f} s, build+save {so:.3f} -> {sn:.3f} s ({so / sn:.2f}x)")
    Path(a.out).write_text("\n".join(lines) + "\n")
    print(f"load {load0[0]:.2f} -> {load1[0]:.2f}; wrote {a.out}")


if __name__ == "__main__":
    main()
