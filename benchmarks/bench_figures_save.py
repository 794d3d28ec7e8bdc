"""Time of drawing and saving the report's figures (PNG + SVG): this tree's ``fbwhq.plots`` against a revision's.

    python benchmarks/bench_figures_save.py --cache DIR [--rev REV] [--repeat N] [--draw] [--out FILE] [CASE ...]

The figures are the ones ``fbwhq report CASE ... --design`` draws (every kind of fbwhq.report.build:
s-planes, c.g. loci, design s-plane, steps, LOES fit, bandwidth chart, and the index's ladders,
Dutch-roll planes, CAP charts), built by ``build_report`` from the robust designs stored in a design
cache (``{"case": id, "result": DesignResult.to_dict()}`` files: fill one with
``fbwhq report --all --design --out OUT --cache DIR``; cases 1a 1d 2e 2g by default). The revision's plots.py (``git show REV:src/fbwhq/plots.py``, default 0b668c0, the
session-8 base) is loaded beside this tree's as ``fbwhq._plots_rev``.

Default: the figures are captured (pickled) just before they are saved; each is then unpickled afresh
and saved alternately by the revision's ``save_figure`` and by this tree's, ``--repeat`` times
(medians per figure, summed per kind, CPU seconds). This tree's text memos, kept across the saves
of a process, are emptied at the start of each pass over the figures (a worker's first figure).
``--draw``: whole ``build_report`` runs of the cases (building every figure, its layouts and both
saves), the revision's plots module and this tree's alternately, both modules' text memos emptied
before each run; CPU seconds, medians. Both compare every PNG and SVG byte for byte (the answer must be: all equal).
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


ROOT = Path(__file__).resolve().parents[1]


def load_rev(rev: str):
    """``rev``'s src/fbwhq/plots.py as the module ``fbwhq._plots_rev``."""
    from _revision import module_at

    return module_at(rev, "src/fbwhq/plots.py", "fbwhq._plots_rev")


def _clear_text_memos(plots):
    for m in getattr(plots, "_TEXT_MEMOS", {}).values():
        m.clear()


def draw(cases, cache: Path, old, repeat: int):
    """CPU seconds of ``build_report(cases)`` with ``old`` and with this tree's plots alternately, and
    whether every file was the same."""
    import sys

    import fbwhq
    import fbwhq.report.campaign as camp
    from fbwhq import plots
    from fbwhq.report import build

    stored = {}
    for f in cache.glob("*.json"):
        d = json.loads(f.read_text())
        stored[d["case"]] = d["result"]
    real_prefetch = camp.prefetch_designs
    camp.prefetch_designs = lambda design_fn, models, **kw: (lambda model, **k: camp._Stored(stored[model.id]))
    times = {"old": [], "new": []}
    same = True
    try:
        with tempfile.TemporaryDirectory() as tmp:
            build.build_report(list(cases[:1]), Path(tmp) / "warm", design=True, robust=True, quiet=True)
            for r in range(repeat):
                files = {}
                for which in (("old", "new") if r % 2 == 0 else ("new", "old")):
                    mod = old if which == "old" else plots
                    fbwhq.plots, sys.modules["fbwhq.plots"] = mod, mod
                    _clear_text_memos(plots)
                    _clear_text_memos(old)   # (both: the revision's memos stayed warm across its runs before)
                    out = Path(tmp) / which
                    t0 = time.process_time()
                    build.build_report(list(cases), out, design=True, robust=True, quiet=True, force=True)
                    times[which].append(time.process_time() - t0)
                    files[which] = {p.name: p.read_bytes() for p in out.iterdir() if p.suffix in (".png", ".svg")}
                same &= files["old"] == files["new"] and len(files["new"]) > 0
    finally:
        fbwhq.plots, sys.modules["fbwhq.plots"] = plots, plots
        camp.prefetch_designs = real_prefetch
    return times, same, len(files["new"])


def main(argv=None) -> int:
    from fbwhq import plots

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", default=["1a", "1d", "2e", "2g"])
    ap.add_argument("--cache", required=True, help="design cache folder (read only; see above)")
    ap.add_argument("--rev", default="0b668c0", help="git revision of the plots.py to compare with")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--draw", action="store_true", help="whole build_report runs instead of the saves alone")
    ap.add_argument("--out", default=None, help="write the Markdown table here")
    args = ap.parse_args(argv)
    old = load_rev(args.rev)
    load0 = os.getloadavg()
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    if args.draw:
        times, same, n = draw(args.cases, Path(args.cache), old, args.repeat)
        load1 = os.getloadavg()
        o, n_ = statistics.median(times["old"]), statistics.median(times["new"])
        lines = [f"### Drawing the pages of `fbwhq report {' '.join(args.cases)} --design` from stored designs "
                 f"({stamp}, load average {load0[0]:.1f} -> {load1[0]:.1f}, {args.repeat} runs each, alternately)", "",
                 f"- {args.rev} plots.py: {o:.2f} CPU-s (runs {', '.join(f'{x:.2f}' for x in times['old'])})",
                 f"- this tree: {n_:.2f} CPU-s (runs {', '.join(f'{x:.2f}' for x in times['new'])})",
                 f"- ratio of medians **{o / n_:.2f}x**; {n} PNG/SVG files, every byte the same in every run: "
                 f"{same}", ""]
    else:
        figs = capture(args.cases, Path(args.cache))
        per = {name: {"old": [], "new": []} for name in figs}
        same = {name: True for name in figs}
        differ: list[str] = []
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            for r in range(args.repeat):
                _clear_text_memos(plots)
                _clear_text_memos(old)       # (both: the revision's memos would otherwise stay warm across passes)
                for name, blob in figs.items():
                    got = {}
                    for which in (("old", "new") if r % 2 == 0 else ("new", "old")):
                        fig = pickle.loads(blob)
                        fn = old.save_figure if which == "old" else plots.save_figure
                        t0 = time.process_time()
                        fn(fig, tmp / f"{which}-{name}.png")
                        per[name][which].append(time.process_time() - t0)
                        got[which] = ((tmp / f"{which}-{name}.png").read_bytes(),
                                      (tmp / f"{which}-{name}.svg").read_bytes())
                    same[name] &= got["old"] == got["new"]
                    if got["old"] != got["new"]:
                        png_, svg_ = (("same" if a == b else "differs") for a, b in zip(got["old"], got["new"]))
                        differ.append(f"{name} (pass {r + 1}: PNG {png_}, SVG {svg_})")
                        keep = Path(tempfile.gettempdir()) / "bench-figures-save-differ"
                        keep.mkdir(exist_ok=True)
                        for w, (png, svg) in got.items():
                            (keep / f"{name}-{r}-{w}.png").write_bytes(png)
                            (keep / f"{name}-{r}-{w}.svg").write_bytes(svg)
        load1 = os.getloadavg()
        lines = [f"### Saving the {len(figs)} figures of `fbwhq report {' '.join(args.cases)} --design` ({stamp}, "
                 f"load average {load0[0]:.1f} -> {load1[0]:.1f}, medians of {args.repeat}, alternately)", "",
                 f"| kind | figures | {args.rev} save_figure [CPU-s] | save_figure [CPU-s] | ratio "
                 "| PNG+SVG bytes identical |",
                 "|---|---|---|---|---|---|"]
        to = tn = 0.0
        for k in KINDS:
            names = [nm for nm in figs if kind_of(nm) == k]
            if not names:
                continue
            o = sum(statistics.median(per[nm]["old"]) for nm in names)
            n_ = sum(statistics.median(per[nm]["new"]) for nm in names)
            to, tn = to + o, tn + n_
            lines.append(f"| {k} | {len(names)} | {o:.3f} | {n_:.3f} | {o / n_:.2f}x | "
                         f"{sum(same[nm] for nm in names)} of {len(names)} |")
        lines.append(f"| **all** | {len(figs)} | {to:.3f} | {tn:.3f} | **{to / tn:.2f}x** | "
                     f"{sum(same.values())} of {len(figs)} |")
        lines.append("")
        if differ:
            lines += ["Differing: " + "; ".join(differ), ""]
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
