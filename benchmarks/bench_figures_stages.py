"""Where drawing the report's pages costs CPU: per figure kind, the plot function (its own layout run
apart) and the save (PNG + SVG), through ``build_report`` from stored designs.

    python benchmarks/bench_figures_stages.py --designs DIR [--repeat N] [--memo-ab] [CASE ...]

``DIR`` holds ``{"case": id, "result": DesignResult.to_dict()}`` JSON files (a report design cache, e.g. the
campaign's); they are re-keyed under a pinned code hash in a private copy, so that no design is recomputed
(the cache key hashes the package's source). The cases' pages (default 1a 1d 2e 2g) and the index figures
over them are drawn ``--repeat`` times (default 5) in this one process; per kind the medians of the CPU
seconds (``time.process_time``) of the plot function, of the layout it runs (``plots._execute_layout`` /
``plots.tight_layout``, part of the plot function's seconds) and of ``plots.save_figure``.

``--memo-ab``: an experiment instead, alternated in one process: the save's tick/text memos
(``plots._save_memos``) kept on each figure from its layout run into its save (``share``) against as they are
(``base``); CPU seconds of the whole drawing and sha256 of all PNG and all SVG bytes per mode.
Seconds on a shared machine are inflated by the load beside them: compare ratios.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import hashlib
import json
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path


def _pinned_cache(designs: Path, cases) -> Path:
    import fbwhq.report.campaign as C
    from fbwhq.model import load_model
    from fbwhq.seed.cases import cg_partner

    C.code_hash = lambda: "bench-figures-stages-pinned"
    tmp = Path(tempfile.mkdtemp(prefix="figstages-cache-"))
    stored = {}
    for p in designs.glob("*.json"):
        d = json.loads(p.read_text(encoding="utf-8"))
        stored.setdefault(d["case"], d)
    for cid, d in stored.items():
        m = load_model(cid)
        k = C.design_key(m, cg_partner(m), robust=True)
        (tmp / f"{k}.json").write_text(json.dumps(dict(d, key=k)), encoding="utf-8")
    return tmp


def _kind(path) -> str:
    stem = Path(path).stem
    for k in ("design-splane", "design-steps", "design-loops", "splane", "loes", "bandwidth"):
        if stem.endswith("-" + k):
            return k
    if stem.startswith(("ladder-", "dutch-roll-", "cap-")):
        return stem.split("-")[0] if stem.startswith("ladder") else stem.rsplit("-", 2)[0]
    return "c.g. locus"


_FUNCS = {"splane_plot": "s-plane (both)", "loes_fit_plot": "loes", "bandwidth_plot": "bandwidth",
          "root_locus_cg_plot": "c.g. locus", "level_ladder_plot": "ladder", "dutch_roll_plane_plot": "dutch-roll",
          "cap_plot": "cap"}


def _hashes(folder: Path) -> dict:
    out = {}
    for ext in ("png", "svg"):
        h = hashlib.sha256()
        for p in sorted(folder.glob(f"*.{ext}")):
            h.update(p.name.encode())
            h.update(p.read_bytes())
        out[ext] = h.hexdigest()[:16]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", default=["1a", "1d", "2e", "2g"])
    ap.add_argument("--designs", required=True, help="folder of design JSONs (a report design cache)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--memo-ab", action="store_true", help="the memo-sharing experiment instead")
    args = ap.parse_args(argv)

    import fbwhq.report.campaign as C
    from fbwhq import plots
    from fbwhq.report import build as B
    from fbwhq.report import build_report

    cache = _pinned_cache(Path(args.designs), args.cases)
    out = Path(tempfile.mkdtemp(prefix="figstages-"))
    T: dict = collections.defaultdict(float)
    N: collections.Counter = collections.Counter()
    cur = [None]
    load0 = os.getloadavg()

    def draw():
        build_report(args.cases, out / "rep", design=True, robust=True, quiet=True, force=True)

    try:
        with C.use_cache(cache):
            build_report(args.cases[:1], out / "warm", design=True, robust=True, quiet=True, force=True)
            if args.memo_ab:
                orig = plots._save_memos

                @contextlib.contextmanager
                def share(fig):
                    L = plots._MEMO_LOCAL
                    if getattr(L, "fig", None) is not None:
                        with orig(fig):
                            yield
                        return
                    with orig(fig):
                        kept = vars(fig).get("_bench_memo_kept")
                        if kept is not None:
                            L.ticks, L.texts = kept
                        try:
                            yield
                        finally:
                            vars(fig)["_bench_memo_kept"] = (L.ticks, L.texts)

                res: dict = {"base": [], "share": []}
                hs = {}
                for r in range(args.repeat):
                    for mode in (("base", "share") if r % 2 == 0 else ("share", "base")):
                        plots._save_memos = orig if mode == "base" else share
                        t = time.process_time()
                        draw()
                        res[mode].append(time.process_time() - t)
                        hs[mode] = _hashes(out / "rep")
                plots._save_memos = orig
                load1 = os.getloadavg()
                print(f"cases {' '.join(args.cases)}; {args.repeat} alternated runs; load average "
                      f"{load0[0]:.1f} -> {load1[0]:.1f}")
                for m, v in res.items():
                    print(f"{m:6s} median {statistics.median(v):.2f} CPU-s  runs {[round(x, 2) for x in v]}  {hs[m]}")
                print("ratio base/share of medians", round(statistics.median(res["base"]) / statistics.median(res["share"]), 3))
                return 0

            def wrap(mod, name, kind):
                f = getattr(mod, name)

                def g(*a, **k):
                    outer, cur[0] = cur[0], kind
                    t = time.process_time()
                    try:
                        return f(*a, **k)
                    finally:
                        T[("build", kind)] += time.process_time() - t
                        N[("build", kind)] += 1
                        cur[0] = outer
                setattr(mod, name, g)

            for name, kind in _FUNCS.items():
                wrap(plots, name, kind)
            wrap(B, "_steps_figure", "design-steps")
            ex, tl, sf = plots._execute_layout, plots.tight_layout, plots.save_figure

            def ex2(fig):
                t = time.process_time()
                ex(fig)
                T[("layout", cur[0])] += time.process_time() - t

            def tl2(fig, **kw):
                t = time.process_time()
                tl(fig, **kw)
                T[("layout", cur[0])] += time.process_time() - t

            def sf2(fig, path, *a, **k):
                t = time.process_time()
                r = sf(fig, path, *a, **k)
                kind = _kind(path)
                T[("save", kind)] += time.process_time() - t
                N[("save", kind)] += 1
                return r

            plots._execute_layout, plots.tight_layout, plots.save_figure = ex2, tl2, sf2
            runs = []
            for _ in range(args.repeat):
                T.clear()
                N.clear()
                t = time.process_time()
                draw()
                T[("all", "")] = time.process_time() - t
                runs.append(dict(T))
                counts = dict(N)
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    load1 = os.getloadavg()
    med = {k: statistics.median(r.get(k, 0.0) for r in runs) for k in runs[0]}
    print(f"cases {' '.join(args.cases)}; medians of {args.repeat} runs, CPU seconds; load average "
          f"{load0[0]:.1f} -> {load1[0]:.1f} (2 shared cores); {_hashes(out / 'rep')}")
    print(f"{'what':<8} {'kind':<16} {'n':>3} {'CPU-s':>7}")
    for k in sorted(med, key=str):
        print(f"{k[0]:<8} {str(k[1]):<16} {counts.get(k, ''):>3} {med[k]:>7.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
