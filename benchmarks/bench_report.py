"""Time of the HTML/Markdown report against the analysis it reports, for every bundled case.

    python benchmarks/bench_report.py [--repeat N] [--no-design] [CASE ...]
    python benchmarks/bench_report.py --campaign [--repeat N] [--cache DIR] [CASE ...]
    python benchmarks/bench_report.py --schedule --out DIR --cache DIR [--timeline FILE] [CASE ...]

``--schedule`` (issue 16, one pool): runs ``fbwhq report --all --design --out DIR --cache DIR`` (or the CASEs)
in this process, as ``fbwhq.cli.main`` does (run it under ``/usr/bin/time -v`` for the whole process), then
prints the one-pool schedule's timeline: each design, page and index job with its worker, start, end and
CPU seconds (the workers' own clocks), the busy and idle core-seconds, and the design stages recorded in the
results (``DesignResult.timings``); ``--timeline FILE`` also writes it as JSON.

``--campaign`` (issue 16, the cold ``report --all --design``): (1) every figure of the report saved
with plain two-pass ``Figure.savefig`` (the reference) and with ``fbwhq.plots.save_figure`` (one
drawing per format), alternately, same figure, medians; bytes compared; (2) the campaign's structure:
the design wait (``prefetch_designs``) and the drawing, serial (``workers=None``: this process) and
on two workers (``workers=2``), with the designs from the cache (filled by the first run), page cache
off; the two reports compared byte for byte. Medians of ``--repeat`` alternated runs.

For each case: the time of ``analyse`` + ``grade`` alone (the baseline, best of N), the time of
``build_report([case], ...)`` (best of N; with ``design=True`` when ``fbwhq.design`` exists), and
their ratio; then the whole batch in one report. Times are wall-clock seconds in this run; compare
ratios, not seconds, between machines.
"""

from __future__ import annotations

import argparse
import importlib.util
import tempfile
import time
from pathlib import Path


def best_of(n, fn):
    best = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None) -> int:
    from fbwhq.analysis import analyse
    from fbwhq.grading import grade
    from fbwhq.model import list_cases, load_model
    from fbwhq.report import build_report

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", help="case ids (default: every bundled case)")
    ap.add_argument("--repeat", type=int, default=3, help="best of N runs per timing (default 3)")
    ap.add_argument("--no-design", action="store_true", help="never run the design step")
    ap.add_argument("--campaign", action="store_true", help="figure saving and campaign structure (see above)")
    ap.add_argument("--cache", default=None, help="design cache folder for --campaign (default: a temporary one)")
    ap.add_argument("--skip-figures", action="store_true", help="--campaign: the campaign structure only")
    ap.add_argument("--schedule", action="store_true", help="the campaign in this process and its timeline (see above)")
    ap.add_argument("--out", default=None, help="--schedule: the report folder")
    ap.add_argument("--timeline", default=None, help="--schedule: write the timeline as JSON here")
    args = ap.parse_args(argv)
    if args.campaign:
        return campaign(args)
    if args.schedule:
        return schedule(args)

    cases = args.cases or [c["id"] for c in list_cases()]
    design = not args.no_design and importlib.util.find_spec("fbwhq.design") is not None
    print(f"report benchmark: {len(cases)} case(s), design={'on' if design else 'off (fbwhq.design not available)' if not args.no_design else 'off'}, "
          f"best of {args.repeat}")
    print(f"{'case':<20} {'analyse+grade [s]':>18} {'report [s]':>11} {'ratio':>8}")
    tot_base = tot_rep = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for i, case in enumerate(cases):
            def base(case=case):
                m = load_model(case)
                grade(m, analysis=analyse(m))

            out = Path(tmp) / f"r{i}"
            t_base = best_of(args.repeat, base)
            t_rep = best_of(args.repeat, lambda: build_report([case], out, design=design, quiet=True))
            tot_base += t_base
            tot_rep += t_rep
            print(f"{case:<20} {t_base:>18.4f} {t_rep:>11.3f} {t_rep / t_base:>8.0f}")
        print(f"{'sum':<20} {tot_base:>18.4f} {tot_rep:>11.3f} {tot_rep / tot_base:>8.0f}")
        t0 = time.perf_counter()
        build_report(cases, Path(tmp) / "all", design=design, quiet=True)
        t_all = time.perf_counter() - t0
        n_png = len(list((Path(tmp) / "all").glob("*.png")))
    print(f"one report of all {len(cases)} cases: {t_all:.2f} s = {t_all / len(cases):.3f} s per case "
          f"({n_png} PNG files); ratio to the summed analyse+grade: {t_all / tot_base:.0f}")
    return 0


#: Figure kinds by file name (case figures end so, index figures start so).
_KINDS = ("design-splane", "design-steps", "design-loops", "splane", "loes", "bandwidth", "ladder", "cap", "cg",
          "dutch-roll")


def _files(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def campaign(args) -> int:
    import os
    import statistics
    import pickle

    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from fbwhq import plots
    from fbwhq.model import list_cases, load_model
    from fbwhq.report import build as report_build
    from fbwhq.report import build_report
    from fbwhq.report import campaign as camp

    cases = args.cases or [c["id"] for c in list_cases(None)]
    load0 = os.getloadavg()
    real_save = plots.save_figure

    def two_pass(fig, path, dpi=100, *, svg=True):   # save_figure before the one-pass change, verbatim
        with matplotlib.rc_context({"svg.hashsalt": "fbwhq", "path.simplify": True}):
            fig.savefig(path, format="png", dpi=dpi, metadata=dict(plots.PNG_METADATA))
        if svg:
            with matplotlib.rc_context({"svg.hashsalt": "fbwhq", "path.simplify": True, "svg.fonttype": "none"}):
                fig.savefig(Path(path).with_suffix(".svg"), format="svg", metadata={"Date": None, "Creator": None})

    per: dict = {}
    same = [0, 0]

    def timed(fig, path, dpi=100, *, svg=True):
        path = Path(path)
        kind = next((k for k in _KINDS if path.stem.endswith("-" + k) or path.stem.startswith(k + "-")), path.stem)
        for r in range(args.repeat):
            for which in ((0, 1) if r % 2 else (1, 0)):
                f = pickle.loads(pickle.dumps(fig))
                FigureCanvasAgg(f)
                out = path.with_name(f"{'AB'[which]}-{path.name}")
                t0 = time.perf_counter()
                (two_pass if which == 0 else real_save)(f, out, dpi, svg=svg)
                per.setdefault(kind, ([], []))[which].append(time.perf_counter() - t0)
        for suffix in (".png", ".svg"):
            a_, b_ = (path.with_name(f"{w}-{path.name}").with_suffix(suffix) for w in "AB")
            same[0] += a_.read_bytes() == b_.read_bytes()
            same[1] += 1
            a_.unlink()
            b_.unlink()
        return real_save(fig, path, dpi, svg=svg)

    with tempfile.TemporaryDirectory() as tmp, camp.use_cache(args.cache or Path(tmp) / "cache"):
        t0 = time.perf_counter()
        camp.design_all([load_model(c) for c in cases])  # fills the cache (or finds it filled)
        t_fill = time.perf_counter() - t0
        print(f"designs of {len(cases)} case(s) (design_all, every core; cold when the cache was empty): "
              f"{t_fill:.1f} s")
        if not args.skip_figures:
            plots.save_figure = timed
            try:
                build_report(cases, Path(tmp) / "figs", design=True, quiet=True)
            finally:
                plots.save_figure = real_save
            print(f"figure saving, {len(cases)} case(s), {sum(len(v[0]) for v in per.values()) // args.repeat} figures, "
                  f"{args.repeat} alternated repeats; bytes equal: {same[0]}/{same[1]} files")
            print(f"{'figure':<16} {'n':>4} {'two-pass [s]':>13} {'one-pass [s]':>13} {'ratio':>7}")
            all_r = []
            for kind, (a_, b_) in sorted(per.items()):
                all_r += [x / y for x, y in zip(a_, b_)]
                print(f"{kind:<16} {len(a_) // args.repeat:>4} {statistics.median(a_):>13.3f} {statistics.median(b_):>13.3f} "
                      f"{statistics.median(a_) / statistics.median(b_):>7.2f}")
            print(f"median of the per-figure ratios: {statistics.median(all_r):.2f}")

        phases: dict = {}
        real_pre, real_par = camp.prefetch_designs, report_build._draw_parallel

        def pre(*a, **k):
            t = time.perf_counter()
            try:
                return real_pre(*a, **k)
            finally:
                phases["design wait"] = time.perf_counter() - t

        def par(*a, **k):
            t = time.perf_counter()
            try:
                return real_par(*a, **k)
            finally:
                phases["pages on workers"] = time.perf_counter() - t

        camp.prefetch_designs, report_build._draw_parallel = pre, par
        rows, outs = {"before": [], None: [], 2: []}, {}   # "before": this process, two-pass saving (the old code)
        try:
            for r in range(args.repeat):
                for w in (("before", None, 2) if r % 2 == 0 else (2, None, "before")):
                    phases.clear()
                    out = Path(tmp) / f"w{w}-{r}"
                    t = time.perf_counter()
                    plots.save_figure = two_pass if w == "before" else real_save
                    try:
                        build_report(cases, out, design=True, quiet=True, workers=None if w == "before" else w)
                    finally:
                        plots.save_figure = real_save
                    rows[w].append((time.perf_counter() - t, dict(phases)))
                    outs[w] = _files(out)
        finally:
            camp.prefetch_designs, report_build._draw_parallel = real_pre, real_par
        print(f"\ncampaign structure (designs from the cache, filled in {t_fill:.1f} s), medians of {args.repeat}:")
        for w, rs in rows.items():
            tot = statistics.median(x[0] for x in rs)
            wait = statistics.median(x[1].get("design wait", 0.0) for x in rs)
            par_t = statistics.median(x[1].get("pages on workers", 0.0) for x in rs)
            print(f"{'before (two-pass, this process)' if w == 'before' else f'workers={w}'}: whole build {tot:.2f} s; design wait {wait:.2f} s; pages on workers {par_t:.2f} s; "
                  f"the rest (load, analyse, grade, serial pages, index) {tot - wait - par_t:.2f} s")
        t1 = statistics.median(x[0] for x in rows[None])
        t2 = statistics.median(x[0] for x in rows[2])
        t0_ = statistics.median(x[0] for x in rows["before"])
        print(f"before / serial: {t0_ / t1:.2f}x; serial / 2 workers: {t1 / t2:.2f}x; before / 2 workers: {t0_ / t2:.2f}x; "
              f"reports byte-identical: {outs[None] == outs[2] == outs['before']}")
    print(f"load average {load0[0]:.1f} -> {os.getloadavg()[0]:.1f} (2 shared cores)")
    return 0


def schedule(args) -> int:
    import json
    import os

    from fbwhq import cli
    from fbwhq.report import build as report_build

    if not args.out or not args.cache:
        raise SystemExit("--schedule needs --out DIR and --cache DIR")
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    c0 = os.times()
    rc = cli.main(["report", *(args.cases or ["--all"]), "--design", "--out", args.out, "--cache", args.cache, "--quiet"])
    wall = time.perf_counter() - t0
    c1 = os.times()
    tl = sorted(report_build._LAST_TIMELINE, key=lambda t: t["start"])
    print(f"fbwhq report {' '.join(args.cases or ['--all'])} --design: exit {rc}, {wall:.1f} s in cli.main; this "
          f"process {c1.user - c0.user + c1.system - c0.system:.1f} CPU-s, its workers "
          f"{c1.children_user - c0.children_user + c1.children_system - c0.children_system:.1f} CPU-s; "
          f"load average {load0[0]:.1f} -> {os.getloadavg()[0]:.1f}")
    if not tl:
        print("no task ran on the pool (everything from the caches)")
        return rc
    pids = sorted({t["pid"] for t in tl})
    print(f"{'kind':<7} {'label':<20} {'worker':>6} {'start':>7} {'end':>7} {'wall':>6} {'cpu':>6}")
    for t in tl:
        print(f"{t['kind']:<7} {t['label']:<20} {pids.index(t['pid']):>6} {t['start']:>7.2f} {t['end']:>7.2f} "
              f"{t['end'] - t['start']:>6.2f} {t['cpu']:>6.2f}")
    first, last = min(t["start"] for t in tl), max(t["end"] for t in tl)
    busy = sum(t["end"] - t["start"] for t in tl)
    span = last - first
    for kind in ("design", "page", "index"):
        sel = [t for t in tl if t["kind"] == kind]
        if sel:
            print(f"{kind}: {len(sel)} jobs, {sum(t['end'] - t['start'] for t in sel):.1f} s wall, "
                  f"{sum(t['cpu'] for t in sel):.1f} CPU-s, first start {min(t['start'] for t in sel):.2f}, "
                  f"last end {max(t['end'] for t in sel):.2f}")
    print(f"pool: {len(pids)} workers, from the first start {first:.2f} s to the last end {last:.2f} s after the "
          f"schedule began: {busy:.1f} of {len(pids) * span:.1f} worker-seconds busy ({busy / (len(pids) * span):.0%}), "
          f"idle {len(pids) * span - busy:.1f}")
    for w, pid in enumerate(pids):
        mine = [t for t in tl if t["pid"] == pid]
        gaps = sum(max(0.0, b["start"] - a["end"]) for a, b in zip(mine, mine[1:]))
        print(f"  worker {w}: {len(mine)} jobs, first start {mine[0]['start']:.2f}, last end {mine[-1]['end']:.2f}, "
              f"gaps between its jobs {gaps:.2f} s")
    stages: dict = {}
    for p in Path(args.cache).glob("*.json"):
        doc = json.loads(p.read_text(encoding="utf-8"))
        for k, v in (doc.get("result", {}).get("timings") or {}).items():
            stages.setdefault(k, {})[doc.get("case")] = v
    if stages:
        print("design stages recorded in the results [s], sum over the cases (2e):",
              ", ".join(f"{k} {sum(v.values()):.2f} ({v.get('2e', float('nan')):.2f})" for k, v in stages.items()))
    if args.timeline:
        Path(args.timeline).write_text(json.dumps({"wall": wall, "timeline": tl, "stages": stages}, indent=1))
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
