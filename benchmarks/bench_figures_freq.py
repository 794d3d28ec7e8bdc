"""Per-figure build + save seconds of the frequency-domain figures (LOES fit, bandwidth chart, loop
Bode/Nichols): ``fbwhq.plots`` before (a copy of ``src/fbwhq/plots.py`` at BEFORE, loaded from git) against
now, in one process, alternately.

Inputs: the design dicts of a design cache folder (``{"case": id, "result": DesignResult.to_dict()}``, as
``fbwhq report --all --design --cache DIR`` writes them); the LOES fit figure and bandwidth chart are drawn
from ``result["equivalent"]`` as ``fbwhq.report.build._equivalent_figures`` draws them, the loop figure from
``result["loop_at_inputs"]`` as the report's ``_run_design`` draws it for a live design (n = 1500).
Per figure and case: the median of REPEATS builds + ``save_figure`` (PNG and SVG) of each version,
alternating old/new, and whether the PNG bytes are equal. The load average is printed before and after.

Run: ``PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_figures_freq.py CACHE_DIR [--cases 1a,2e]
[--kinds loes,bandwidth,loops] [--repeats 5] [--out benchmarks/results/figures-freq.md]``
"""

from __future__ import annotations

import argparse
import datetime
import glob
import importlib.util
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fbwhq import plots
from fbwhq.criteria import load_spec
from fbwhq.loops.broken import LoopAtInputs

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "22a9ed0"


def _old_plots():
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{BEFORE}:src/fbwhq/plots.py"], check=True,
                         capture_output=True, text=True).stdout
    path = Path(tempfile.gettempdir()) / f"fbwhq_plots_{BEFORE}.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("fbwhq._plots_before", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def _tau_limits(eq):   # as fbwhq.report.build._equivalent_figures
    lims = {}
    for ax, key in (("pitch", "time_delay_pitch"), ("roll", "time_delay_roll")):
        g = (eq.get("details") or {}).get(key) or {}
        l1 = ((g.get("bounds") or {}).get("1") or [{}])[0]
        if l1.get("max") is not None:
            lims[ax] = (l1["max"], eq.get("delay_spec") or "")
    return lims


def _make(mod, kind, cid, d):
    eq = d.get("equivalent") or {}
    if kind == "loes":
        return mod.loes_fit_plot(eq.get("fits") or {}, title=f"Case {cid} design: equivalent low-order systems",
                                 tau_limits=_tau_limits(eq))
    if kind == "bandwidth":
        return mod.bandwidth_plot(eq["bandwidth"], load_spec("mil-std-1797a"), d.get("category"),
                                  aircraft_class=d.get("class"))
    return mod.loop_plots(LoopAtInputs.from_dict(d["loop_at_inputs"]),
                          title=f"Case {cid}: loops broken at the actuator inputs")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cache")
    ap.add_argument("--cases", default="1a,1d,2e")
    ap.add_argument("--kinds", default="loes,bandwidth,loops")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=str(ROOT / "benchmarks/results/figures-freq.md"))
    a = ap.parse_args(argv)
    designs = {}
    for f in sorted(glob.glob(os.path.join(a.cache, "*.json"))):
        doc = json.loads(Path(f).read_text())
        designs[doc["case"]] = doc["result"]
    old = _old_plots()
    tmp = Path(tempfile.mkdtemp())
    load0 = os.getloadavg()
    rows = []
    for kind in a.kinds.split(","):
        for cid in a.cases.split(","):
            d = designs[cid]
            t = {"old": [], "new": []}
            for _ in range(a.repeats):
                for name, mod in (("old", old), ("new", plots)):
                    t0 = time.perf_counter()
                    mod.save_figure(_make(mod, kind, cid, d), tmp / f"{name}.png")
                    t[name].append(time.perf_counter() - t0)
            same = (tmp / "old.png").read_bytes() == (tmp / "new.png").read_bytes()
            mo, mn = statistics.median(t["old"]), statistics.median(t["new"])
            rows.append((kind, cid, mo, mn, same))
            print(f"{kind:9s} {cid}: before {mo:.3f} s, now {mn:.3f} s, {mo / mn:.2f}x, PNG bytes equal {same}",
                  flush=True)
    load1 = os.getloadavg()
    lines = ["# Frequency-domain figures: build + save_figure (PNG + SVG) seconds, before and now", "",
             f"Written by `benchmarks/bench_figures_freq.py` ({datetime.datetime.now(datetime.timezone.utc):%Y-%m-%dT%H:%M}Z). "
             f"Before = `src/fbwhq/plots.py` at {BEFORE}, loaded beside the current module; medians of "
             f"{a.repeats} alternating runs per figure; 2 shared CPU cores, load average "
             f"{load0[0]:.1f} -> {load1[0]:.1f} (seconds are inflated by the load; compare the ratios).", "",
             "| figure | case | before [s] | now [s] | before/now | PNG bytes equal |", "|---|---|---|---|---|---|"]
    for kind, cid, mo, mn, same in rows:
        lines.append(f"| {kind} | {cid} | {mo:.3f} | {mn:.3f} | {mo / mn:.2f}x | {'yes' if same else 'no'} |")
    for kind in dict.fromkeys(r[0] for r in rows):
        sel = [r for r in rows if r[0] == kind]
        so, sn = sum(r[2] for r in sel), sum(r[3] for r in sel)
        lines.append(f"| {kind}, all cases above | | {so:.3f} | {sn:.3f} | {so / sn:.2f}x | |")
    Path(a.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
