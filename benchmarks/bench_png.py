"""PNG writing of the report's figures: ``fbwhq._png`` (``plots._FAST_PNG = True``) against matplotlib's writer
(``matplotlib.image.imsave`` -> Pillow at ``plots.PNG_COMPRESS_LEVEL``; ``plots._FAST_PNG = False``).

    python benchmarks/bench_png.py --cache DIR [--repeat N] [--saves] [--out FILE] [CASE ...]

The figures are those ``fbwhq report CASE ... --design`` draws (every page kind and the index figures),
built from the robust designs stored in a design cache (as benchmarks/bench_figures_save.py does;
cases 1a 1d 2e by default). Each figure's Agg buffer is captured as the report writes it; then

* ``writer``: each buffer written to a file by ``plots._write_png`` with ``_FAST_PNG`` on and off
  alternately, ``--repeat`` times: CPU ms per figure (medians, per kind) and the bytes per kind;
* ``--saves``: each figure (pickled before its save) unpickled and saved by ``plots.save_figure`` (PNG and
  SVG from one drawing) with the switch on and off alternately: CPU ms per save, medians per kind.

Every file is decoded by Pillow: the answer must be the same pixels both ways. Seconds on shared cores are
inflated by the load beside them: compare ratios.
"""

from __future__ import annotations

import argparse
import collections
import os
import pickle
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_figures_save import capture  # noqa: E402
from bench_figures_save import kind_of as _kind_of  # noqa: E402


def kind_of(stem: str) -> str:
    return "design-loops" if "loops" in stem else _kind_of(stem)


class _Canvas:
    def __init__(self, buf):
        self.buf = buf

    def buffer_rgba(self):
        return self.buf


def buffers(figs: dict[str, bytes]):
    """{stem: Agg buffer} of each pickled figure, saved once by ``plots.save_figure`` (its PNG's pixels)."""
    import numpy as np

    from fbwhq import plots

    out, real = {}, plots._write_png

    def spy(path, canvas, dpi, metadata=None):
        out[Path(path).stem] = np.array(canvas.buffer_rgba())
        return real(path, canvas, dpi, metadata)

    plots._write_png = spy
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for stem, blob in figs.items():
                plots.save_figure(pickle.loads(blob), Path(tmp) / f"{stem}.png")
    finally:
        plots._write_png = real
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cases", nargs="*", default=["1a", "1d", "2e"])
    ap.add_argument("--cache", type=Path, required=True, help="design cache folder (stored robust designs)")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--saves", action="store_true", help="also time whole save_figure calls")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)

    import numpy as np
    from PIL import Image

    from fbwhq import plots

    figs = capture(args.cases, args.cache)
    bufs = buffers(figs)
    kinds = collections.defaultdict(list)
    for stem in bufs:
        kinds[kind_of(stem)].append(stem)
    t = {on: collections.defaultdict(list) for on in (True, False)}
    size = {on: {} for on in (True, False)}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeat):
            for stem, buf in bufs.items():
                for on in (True, False) if _ % 2 == 0 else (False, True):      # (alternating order)
                    plots._FAST_PNG = on
                    p = Path(tmp) / f"{stem}-{on}.png"
                    c = time.process_time()
                    plots._write_png(p, _Canvas(buf), 100, dict(plots.PNG_METADATA))
                    t[on][stem].append(time.process_time() - c)
                    size[on][stem] = p.stat().st_size
        for stem, buf in bufs.items():
            a, b = (np.asarray(Image.open(Path(tmp) / f"{stem}-{on}.png")) for on in (True, False))
            assert (a == b).all() and (a == buf).all(), stem
    plots._FAST_PNG = True
    lines = [f"PNG writing, {len(bufs)} figures of cases {' '.join(args.cases)} (+ index), median of {args.repeat} "
             f"alternated writes each; load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}", "",
             "| kind | n | matplotlib ms/fig | fbwhq._png ms/fig | speed-up | matplotlib kB | fbwhq._png kB | size |",
             "|---|---|---|---|---|---|---|---|"]
    tot = {True: 0.0, False: 0.0}
    for kind, stems in sorted(kinds.items()):
        ms = {on: sum(statistics.median(t[on][s]) for s in stems) for on in (True, False)}
        kb = {on: sum(size[on][s] for s in stems) for on in (True, False)}
        for on in (True, False):
            tot[on] += ms[on]
        lines.append(f"| {kind} | {len(stems)} | {1e3 * ms[False] / len(stems):.2f} | {1e3 * ms[True] / len(stems):.2f} | "
                     f"{ms[False] / ms[True]:.2f}x | {kb[False] / 1e3:.1f} | {kb[True] / 1e3:.1f} | {100 * (kb[True] / kb[False] - 1):+.1f} % |")
    n = len(bufs)
    kb = {on: sum(size[on].values()) for on in (True, False)}
    lines.append(f"| **all** | {n} | {1e3 * tot[False] / n:.2f} | {1e3 * tot[True] / n:.2f} | **{tot[False] / tot[True]:.2f}x** | "
                 f"{kb[False] / 1e3:.1f} | {kb[True] / 1e3:.1f} | **{100 * (kb[True] / kb[False] - 1):+.1f} %** |")
    if args.saves:
        st = {on: collections.defaultdict(list) for on in (True, False)}
        with tempfile.TemporaryDirectory() as tmp:
            for r in range(max(3, args.repeat // 2)):
                for stem, blob in figs.items():
                    for on in (True, False) if r % 2 == 0 else (False, True):
                        plots._FAST_PNG = on
                        fig = pickle.loads(blob)
                        c = time.process_time()
                        plots.save_figure(fig, Path(tmp) / f"{stem}.png")
                        st[on][stem].append(time.process_time() - c)
        plots._FAST_PNG = True
        ms = {on: sum(statistics.median(v) for v in st[on].values()) for on in (True, False)}
        lines += ["", f"Whole saves (plots.save_figure, PNG + SVG from one drawing), {len(figs)} figures, medians: "
                  f"matplotlib's writer {1e3 * ms[False] / len(figs):.1f} ms/fig, fbwhq._png {1e3 * ms[True] / len(figs):.1f} "
                  f"ms/fig ({ms[False] - ms[True]:.3f} CPU-s less in all, {100 * (1 - ms[True] / ms[False]):.1f} % of the saves)"]
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
