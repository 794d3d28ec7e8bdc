"""Time of saving the report's figures (PNG + SVG): ``fbwhq.plots.save_figure`` against its reference.

    python benchmarks/bench_figures_save.py [--cache DIR] [--repeat N] [--out FILE] [CASE ...]

The figures are the ones ``fbwhq report CASE ... --design`` draws (every kind of fbwhq.report.build:
s-planes, c.g. loci, design s-plane, steps, LOES fit, bandwidth chart, and the index's ladders,
Dutch-roll planes, CAP charts), built by ``build_report`` from the robust designs stored in a design
cache (``{"case": id, "result": DesignResult.to_dict()}`` files; default /tmp/c5/cache, cases 1a 2e 1d)
and captured (pickled) just before they are saved. Each figure is then unpickled afresh and saved
alternately by ``plots._save_figure_reference`` (the save path before session 5) and by
``plots.save_figure``, ``--repeat`` times; medians per figure, summed per kind. The new path starts
each save with an empty mathtext memo (the cold case; a campaign worker keeps it across its figures:
the warm total is printed too). Compared on every figure: the SVG's text strings (the same multiset),
the PNG's pixels (fraction that differ, largest channel difference: the layout, now decided once with
the text extents of both formats, moves axes by a pixel or two).
Seconds on shared cores are inflated by the load beside them: compare ratios.
"""

from __future__ import annotations

import argparse
import datetime
import io
import json
import os
import pickle
import statistics
import tempfile
import time
from pathlib import Path

KINDS = ("splane", "cg", "design-splane", "design-steps", "loes", "bandwidth", "ladder", "dutch-roll", "cap")


def kind_of(name: str) -> str:
    for k in ("design-splane", "design-steps", "splane", "loes", "bandwidth", "ladder", "dutch-roll", "cap", "cg"):
        if k in name:
            return k
    return "other"


def capture(cases, cache: Path) -> dict[str, bytes]:
    """{figure file stem: pickled Figure} of the report of ``cases`` with the stored designs."""
    import fbwhq.report.campaign as camp
    from fbwhq import plots
    from fbwhq.report import build

    stored = {}
    for f in cache.glob("*.json"):
        d = json.loads(f.read_text())
        stored[d["case"]] = d["result"]
    missing = [c for c in cases if c not in stored]
    if missing:
        raise SystemExit(f"no stored design for {missing} in {cache}")

    def prefetch(design_fn, models, **kw):
        return lambda model, **k: camp._Stored(stored[model.id])

    figs: dict[str, bytes] = {}
    real_prefetch, real_save = camp.prefetch_designs, plots.save_figure

    def grab(fig, path, *a, **k):
        figs[Path(path).stem] = pickle.dumps(fig)
        return real_save(fig, path, *a, **k)

    camp.prefetch_designs, plots.save_figure = prefetch, grab
    try:
        with tempfile.TemporaryDirectory() as tmp:
            build.build_report(list(cases), Path(tmp) / "r", design=True, robust=True, quiet=True)
    finally:
        camp.prefetch_designs, plots.save_figure = real_prefetch, real_save
    return figs


def pixels(data: bytes):
    import numpy as np
    from PIL import Image

    im = Image.open(io.BytesIO(data))
    im.load()
    return np.asarray(im)


def svg_texts(svg: bytes) -> list[str]:
    import xml.etree.ElementTree as ET

    root = ET.fromstring(svg)
    return sorted("".join(el.itertext()) for el in root.iter("{http://www.w3.org/2000/svg}text"))


def main(argv=None) -> int:
    import numpy as np

    from fbwhq import plots

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", default=["1a", "2e", "1d"])
    ap.add_argument("--cache", default="/tmp/c5/cache", help="design cache folder (read only)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out", default=None, help="write the Markdown table here")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()
    figs = capture(args.cases, Path(args.cache))
    per = {name: {"old": [], "new": []} for name in figs}
    sizes = {name: {} for name in figs}
    warm = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for r in range(args.repeat):
            tw = 0.0
            for name, blob in figs.items():
                for which in (("old", "new") if r % 2 == 0 else ("new", "old")):
                    fig = pickle.loads(blob)
                    fn = plots._save_figure_reference if which == "old" else plots.save_figure
                    if which == "new":
                        plots._MATHTEXT.clear()
                    t0 = time.perf_counter()
                    fn(fig, tmp / f"{which}-{name}.png")
                    per[name][which].append(time.perf_counter() - t0)
                fig = pickle.loads(blob)          # warm: the mathtext memo kept from the figures before
                t0 = time.perf_counter()
                plots.save_figure(fig, tmp / f"warm-{name}.png")
                tw += time.perf_counter() - t0
            warm.append(tw)
        for name in figs:
            o, n = (tmp / f"old-{name}.png").read_bytes(), (tmp / f"new-{name}.png").read_bytes()
            so, sn = (tmp / f"old-{name}.svg").read_bytes(), (tmp / f"new-{name}.svg").read_bytes()
            assert svg_texts(so) == svg_texts(sn), f"{name}: SVG texts differ"
            po, pn = pixels(o).astype(int), pixels(n).astype(int)
            assert po.shape == pn.shape, name
            d = np.abs(po - pn).max(axis=-1)
            sizes[name] = {"old": len(o), "new": len(n), "diff": float((d > 0).mean()), "max": int(d.max()),
                           "svg_same": so == sn}
    load1 = os.getloadavg()
    rows = []
    for k in KINDS:
        names = [n for n in figs if kind_of(n) == k]
        if not names:
            continue
        o = sum(statistics.median(per[n]["old"]) for n in names)
        n_ = sum(statistics.median(per[n]["new"]) for n in names)
        rows.append((k, len(names), o, n_, sum(sizes[n]["old"] for n in names), sum(sizes[n]["new"] for n in names),
                     max(sizes[n]["diff"] for n in names), max(sizes[n]["max"] for n in names),
                     sum(sizes[n]["svg_same"] for n in names)))
    to, tn = sum(r[2] for r in rows), sum(r[3] for r in rows)
    so, sn = sum(r[4] for r in rows), sum(r[5] for r in rows)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    lines = [
        f"### {len(figs)} figures of `fbwhq report {' '.join(args.cases)} --design` ({stamp}, load average "
        f"{load0[0]:.1f} -> {load1[0]:.1f}, medians of {args.repeat}, old and new alternately)", "",
        "| kind | figures | reference [s] | save_figure [s] | ratio | PNG bytes ref -> new | PNG pixels differing (max), "
        "largest channel diff | SVG bytes identical |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k, cnt, o, n_, bo, bn, dfrac, dmax, same in rows:
        lines.append(f"| {k} | {cnt} | {o:.3f} | {n_:.3f} | {o / n_:.2f}x | {bo} -> {bn} ({bn / bo - 1:+.1%}) | "
                     f"{dfrac:.2%}, {dmax} | {same} of {cnt} |")
    lines.append(f"| **all** | {len(figs)} | {to:.3f} | {tn:.3f} | **{to / tn:.2f}x** | {so} -> {sn} ({sn / so - 1:+.1%}) "
                 "| | |")
    lines += ["", f"With the mathtext memo warm (kept across the figures, as in a campaign worker): "
              f"{statistics.median(warm):.3f} s for all ({to / statistics.median(warm):.2f}x). "
              "Every SVG carries the reference's text strings.", ""]
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
