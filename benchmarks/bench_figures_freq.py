"""Per-figure CPU seconds of the frequency-domain figures (LOES fit, bandwidth chart, loop Bode/Nichols):
``fbwhq.plots`` before (a copy of ``src/fbwhq/plots.py`` at BEFORE, loaded from git) against now, in one
process, alternately; and how many pixels of their PNGs differ.

Inputs: the design dicts of a design cache folder (``{"case": id, "result": DesignResult.to_dict()}``, as
``fbwhq report --all --design --cache DIR`` writes them); the LOES fit figure and bandwidth chart are drawn
from ``result["equivalent"]`` as ``fbwhq.report.build._equivalent_figures`` draws them, the loop figure from
the design dict as the report's ``_run_design`` draws it (n = 1500).
Per figure kind and case: the medians over REPEATS of the CPU seconds (``time.process_time``) of the build
alone and of build + ``plots.save_figure`` (PNG and SVG), each version in turn (old, new, old, new, ...),
and the fraction of PNG pixels that differ between the two versions. The load average is printed before
and after (2 shared cores: seconds are inflated by the load; compare the ratios).

Run: ``PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_figures_freq.py CACHE_DIR [--cases 1a,2e]
[--kinds loes,bandwidth,loops] [--repeats 5] [--out benchmarks/results/figures-freq.md]``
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

import numpy as np

from _revision import module_at
from fbwhq import plots
from fbwhq.criteria import load_spec

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "0b668c0"


def _old_plots(before=None):
    return module_at(before or BEFORE, "src/fbwhq/plots.py", "fbwhq._plots_before")


from fbwhq.report.build import _tau_limits  # noqa: E402  (as the report marks the LOES fits)


def _make(mod, kind, cid, d):
    eq = d.get("equivalent") or {}
    if kind == "loes":
        return mod.loes_fit_plot(eq.get("fits") or {}, title=f"Case {cid} design: equivalent low-order systems",
                                 tau_limits=_tau_limits(eq))
    if kind == "bandwidth":
        return mod.bandwidth_plot(eq["bandwidth"], load_spec("mil-std-1797a"), d.get("category"),
                                  aircraft_class=d.get("class"))
    return mod.loop_plots(d, title=f"Case {cid}: loops broken at the actuator inputs")


#: the function that lays each version's frequency figures out (session 7: ``_grid_place``; session 8: ``_constrained_grid``)
LAYOUTS = ("_grid_place", "_constrained_grid")


def _time_layout(mod, acc: list) -> None:
    """Wrap ``mod``'s layout function so that each call adds its CPU seconds to ``acc[0]``."""
    for name in LAYOUTS:
        fn = getattr(mod, name, None)
        if fn is None:
            continue

        def timed(*a, _fn=fn, **kw):
            t0 = time.process_time()
            try:
                return _fn(*a, **kw)
            finally:
                acc[0] += time.process_time() - t0

        setattr(mod, name, timed)
        return


def _differing(a: Path, b: Path) -> float:
    from PIL import Image

    x, y = np.asarray(Image.open(a)), np.asarray(Image.open(b))
    return float((x != y).any(axis=-1).mean()) if x.shape == y.shape else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cache")
    ap.add_argument("--cases", default="1a,1d,1g,1i,2b,2e")
    ap.add_argument("--kinds", default="loops,loes,bandwidth")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--before", default=BEFORE)
    ap.add_argument("--out", default=str(ROOT / "benchmarks/results/figures-freq.md"))
    a = ap.parse_args(argv)
    designs = {}
    for f in sorted(glob.glob(os.path.join(a.cache, "*.json"))):
        doc = json.loads(Path(f).read_text())
        designs[doc["case"]] = doc["result"]
    old = _old_plots(a.before)
    lay = {"old": [0.0], "new": [0.0]}
    _time_layout(old, lay["old"])
    _time_layout(plots, lay["new"])
    tmp = Path(tempfile.mkdtemp())
    for kind in a.kinds.split(","):          # warm both (imports, fonts, the text memos' self-check)
        for name, mod in (("old", old), ("new", plots)):
            mod.save_figure(_make(mod, kind, "1a", designs["1a"]), tmp / f"warm-{name}.png")
    load0 = os.getloadavg()
    rows = []
    for kind in a.kinds.split(","):
        for cid in a.cases.split(","):
            d = designs[cid]
            t = {"old": ([], [], []), "new": ([], [], [])}
            for _ in range(a.repeats):
                for name, mod in (("old", old), ("new", plots)):
                    lay[name][0] = 0.0
                    t0 = time.process_time()
                    fig = _make(mod, kind, cid, d)
                    t1 = time.process_time()
                    mod.save_figure(fig, tmp / f"{name}.png")
                    t2 = time.process_time()
                    t[name][0].append(t1 - t0)
                    t[name][1].append(t2 - t0)
                    t[name][2].append(lay[name][0])
            diff = _differing(tmp / "old.png", tmp / "new.png")
            med = {k: tuple(statistics.median(x) for x in v) for k, v in t.items()}
            rows.append((kind, cid, med["old"], med["new"], diff))
            print(f"{kind:9s} {cid}: layout {1000 * med['old'][2]:.1f} -> {1000 * med['new'][2]:.1f} ms, "
                  f"build {med['old'][0]:.3f} -> {med['new'][0]:.3f} s, build+save "
                  f"{med['old'][1]:.3f} -> {med['new'][1]:.3f} s ({med['old'][1] / med['new'][1]:.2f}x), "
                  f"differing pixels {100 * diff:.2f} %", flush=True)
    load1 = os.getloadavg()
    lines = ["# Frequency-domain figures: CPU seconds per figure (build; build + save_figure PNG + SVG), before and now",
             "", f"Written by `benchmarks/bench_figures_freq.py` "
             f"({datetime.datetime.now(datetime.timezone.utc):%Y-%m-%dT%H:%M}Z). Before = `src/fbwhq/plots.py` at "
             f"{a.before}, loaded beside the current module; medians of {a.repeats} alternating runs per figure "
             f"(time.process_time); 2 shared CPU cores, load average {load0[0]:.1f} -> {load1[0]:.1f} (seconds are "
             "inflated by the load; compare the ratios).", "",
             "Layout: the CPU of the layout call alone (before `_grid_place`, now `_constrained_grid`; the texts it "
             "measures go into the text memos the save then reads, so part of it is not extra).", "",
             "| figure | case | layout before [ms] | layout now [ms] | build before [s] | build now [s] "
             "| build+save before [s] | build+save now [s] | before/now | PNG pixels differing |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for kind, cid, mo, mn, diff in rows:
        lines.append(f"| {kind} | {cid} | {1000 * mo[2]:.1f} | {1000 * mn[2]:.1f} | {mo[0]:.3f} | {mn[0]:.3f} | "
                     f"{mo[1]:.3f} | {mn[1]:.3f} | {mo[1] / mn[1]:.2f}x | {100 * diff:.2f} % |")
    for kind in dict.fromkeys(r[0] for r in rows):
        sel = [r for r in rows if r[0] == kind]
        so, sn = sum(r[2][1] for r in sel), sum(r[3][1] for r in sel)
        bo, bn = sum(r[2][0] for r in sel), sum(r[3][0] for r in sel)
        lo, ln = sum(r[2][2] for r in sel) / len(sel), sum(r[3][2] for r in sel) / len(sel)
        lines.append(f"| {kind}, all cases above (layout: mean) | | {1000 * lo:.1f} | {1000 * ln:.1f} | {bo:.3f} | "
                     f"{bn:.3f} | {so:.3f} | {sn:.3f} | {so / sn:.2f}x | |")
    Path(a.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
