"""PNG writing of the report's figures: ``fbwhq._png`` (``plots._FAST_PNG = True``) against matplotlib's writer
(``matplotlib.image.imsave`` -> Pillow at ``plots.PNG_COMPRESS_LEVEL``; ``plots._FAST_PNG = False``).

    python benchmarks/bench_png.py --cache DIR [--repeat N] [--saves] [--out FILE] [CASE ...]

The figures are those ``fbwhq report CASE ... --design`` draws (every page kind and the index figures),
built from the robust designs stored in a design cache (as benchmarks/bench_figures_save.py does;
cases 1a 1d 2e by default). Each figure's Agg buffer is captured as the report writes it; then

* ``writer``: each buffer written to a file by ``plots._write_png`` with ``_FAST_PNG`` off (matplotlib's
  writer) and on (``fbwhq._png``, zlib), in rotating order, ``--repeat`` times: CPU ms per figure (medians, per kind), bytes per kind;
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

    writers = ["matplotlib", "zlib"]

    def use(w):
        plots._FAST_PNG = w != "matplotlib"

    t = {w: collections.defaultdict(list) for w in writers}
    size = {w: {} for w in writers}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeat):
            for stem, buf in bufs.items():
                for w in writers[r % len(writers):] + writers[:r % len(writers)]:     # (rotating order)
                    use(w)
                    p = Path(tmp) / f"{stem}-{w}.png"
                    c = time.process_time()
                    plots._write_png(p, _Canvas(buf), 100, dict(plots.PNG_METADATA))
                    t[w][stem].append(time.process_time() - c)
                    size[w][stem] = p.stat().st_size
        for stem, buf in bufs.items():
            for w in writers:
                assert (np.asarray(Image.open(Path(tmp) / f"{stem}-{w}.png")) == buf).all(), (stem, w)
    use("zlib")
    head = " | ".join(f"{w} ms/fig" for w in writers)
    lines = [f"PNG writing (plots._write_png: encode + write), {len(bufs)} figures of cases {' '.join(args.cases)} "
             f"(+ index), median of {args.repeat} writes each, the writers in rotating order; load average "
             f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}; every file decoded by Pillow to the Agg buffer", "",
             f"| kind | n | {head} | speed-up | kB: " + " / ".join(writers) + " | size |",
             "|---|---|" + "---|" * len(writers) + "---|---|---|"]

    def row(label, stems, bold=False):
        ms = {w: sum(statistics.median(t[w][s]) for s in stems) for w in writers}
        kb = {w: sum(size[w][s] for s in stems) for w in writers}
        b = "**" if bold else ""
        return (f"| {b}{label}{b} | {len(stems)} | " + " | ".join(f"{1e3 * ms[w] / len(stems):.2f}" for w in writers)
                + " | " + " / ".join(f"{b}{ms['matplotlib'] / ms[w]:.2f}x{b}" for w in writers[1:])
                + " | " + " / ".join(f"{kb[w] / 1e3:.1f}" for w in writers)
                + " | " + " / ".join(f"{b}{100 * (kb[w] / kb['matplotlib'] - 1):+.1f} %{b}" for w in writers[1:]) + " |")

    for kind, stems in sorted(kinds.items()):
        lines.append(row(kind, stems))
    lines.append(row("all", list(bufs), bold=True))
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
