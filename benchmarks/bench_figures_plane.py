"""Old against new drawing of the s-plane, step, ladder, Dutch-roll plane, CAP and c.g.-locus figures.

    python benchmarks/bench_figures_plane.py [--ref REV] [--designs DIR] [--repeat N] [CASE ...]

Each figure kind is built and saved (``fbwhq.plots.save_figure`` of this tree, PNG + SVG, for both)
with the reference ``fbwhq/plots.py`` (``git show REV:src/fbwhq/plots.py``, default the session-7 base
221bb31, loaded as a private module beside the package) and with this tree's, alternately (old first on
even repeats), same inputs, in one process; CPU seconds (``time.process_time``), medians of ``--repeat``
runs per figure, summed per kind; the PNG bytes of old and new are compared. The design figures (closed-loop s-plane, step
responses) need design dicts: ``--designs DIR`` holds ``{"case": id, "result": DesignResult.to_dict()}``
JSON files (a report design cache); without it they are skipped. Index figures (ladders, Dutch-roll
planes, CAP plots) are drawn over every bundled seed case, as ``fbwhq report --all`` draws them.
Seconds on a shared machine are inflated by the load beside them: compare the ratios.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def load_ref(rev: str):
    """The reference plots module (``rev``'s src/fbwhq/plots.py) as ``fbwhq._plots_ref``."""
    from _revision import module_at

    return module_at(rev, "src/fbwhq/plots.py", "fbwhq._plots_ref")


def old_steps_figure(plots, resp):
    """The design step figure as src/fbwhq/report/build.py drew it at 221bb31 (``plots.tight_layout`` where
    the reference module has it, else ``fig.tight_layout``, as at 22a9ed0)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    chans = list(resp.values())
    fig = Figure(figsize=(7.0, 2.6 * len(chans)))
    FigureCanvasAgg(fig)
    axs = np.atleast_1d(fig.subplots(len(chans), 1))
    for ax, ch in zip(axs, chans):
        pair = {f"open loop{'' if ch['open']['stable'] else ' (unstable)'}": (ch["t"], ch["open"]["y"]),
                "closed loop": (ch["t"], ch["closed"]["y"])}
        plots.step_plot(pair, ax=ax, ylabel=ch["label"].split(" to ")[0] + " per rad", title=ch["label"])
    if hasattr(plots, "tight_layout"):
        plots.tight_layout(fig)
    else:
        fig.tight_layout()
    return fig


def new_steps_figure(plots, resp):
    """The design step figure as this tree's build.py draws it (``_steps_figure`` when it exists)."""
    from fbwhq.report import build

    fn = getattr(build, "_steps_figure", None)
    return fn(plots, resp) if fn is not None else old_steps_figure(plots, resp)


def setup(case_ids, designs_dir):
    from fbwhq.analysis import analyse
    from fbwhq.criteria import load_spec
    from fbwhq.grading import grade
    from fbwhq.manoeuvre import manoeuvre_points
    from fbwhq.model import list_cases, load_model
    from fbwhq.seed.cases import partner_id

    spec = load_spec("mil-f-8785c")
    seed = [c["id"] for c in list_cases() if c["kind"] == "cases"]
    designs = {}
    if designs_dir:
        for f in glob.glob(os.path.join(designs_dir, "*.json")):
            d = json.loads(Path(f).read_text(encoding="utf-8"))
            designs[d["case"]] = d["result"]
    cases = {}
    for cid in seed:
        m = load_model(cid)
        a = analyse(m)
        cases[cid] = {"model": m, "analysis": a, "assessment": grade(m, spec, analysis=a), "design": designs.get(cid)}
    for cid in case_ids:
        pid = partner_id(cid, seed)
        if pid:
            lo_m, hi_m = sorted((cases[cid]["model"], cases[pid]["model"]), key=lambda x: x.condition.cg)
            d = hi_m.condition.cg - lo_m.condition.cg
            pts = manoeuvre_points(lo_m, hi_m, method="exact") + manoeuvre_points(lo_m, hi_m, method="paper")
            rng = (round(lo_m.condition.cg - 1.5 * d, 6), round(hi_m.condition.cg + 1.5 * d, 6))
            cases[cid]["cg"] = (lo_m, hi_m, pts, rng)
    return spec, cases


def jobs(spec, cases, case_ids):
    """[(kind, name, build(plots, new: bool) -> Figure)] as src/fbwhq/report/build.py calls them."""
    out = []
    for cid in case_ids:
        c = cases[cid]
        if "cg" in c:
            lo_m, hi_m, pts, rng = c["cg"]
            out.append(("cg", f"{cid}-cg",
                        lambda P, new, a=lo_m, b=hi_m, p=pts, r=rng: P.root_locus_cg_plot(a, b, p, r)))

        def sp(P, new, c=c, cid=cid):
            g = c["assessment"].grades
            regions = P.splane_regions(g["dutch_roll"].bounds, "Dutch roll") if "dutch_roll" in g else None
            return P.splane_plot(c["analysis"], regions=regions, title=f"Case {cid}: open-loop poles")
        out.append(("splane", f"{cid}-splane", sp))
        d = c["design"]
        if d:
            cl = (d.get("closed_loop") or {}).get("modes") or {}
            closed = {k: np.array([complex(*e) for e in m["eigenvalues"]]) for k, m in cl.items()}
            out.append(("design-splane", f"{cid}-design-splane",
                        lambda P, new, c=c, cl=closed, cid=cid: P.splane_plot(
                            c["analysis"], cl, title=f"Case {cid}: open-loop (×) and closed-loop (○) poles")))
            if d.get("responses"):
                out.append(("design-steps", f"{cid}-design-steps", lambda P, new, r=d["responses"]:
                            (new_steps_figure if new else old_steps_figure)(P, r)))
    graded = [c["assessment"] for c in cases.values()]
    for m in ("phugoid", "short_period", "cap", "dutch_roll", "roll", "spiral"):
        if any(m in g.grades for g in graded):
            out.append(("ladder", f"ladder-{m}", lambda P, new, m=m: P.level_ladder_plot(graded, m)))
    for cat, cls in sorted({(g.category, g.aircraft_class) for g in graded}):
        sel = [g for g in graded if g.category == cat and g.aircraft_class == cls]
        if any("dutch_roll" in g.values for g in sel):
            out.append(("dutch-roll", f"dutch-roll-{cat}-{cls}", lambda P, new, s=sel, cat=cat, cls=cls:
                        P.dutch_roll_plane_plot(s, spec, cat, aircraft_class=cls)))
        if any("cap" in g.values for g in sel):
            out.append(("cap", f"cap-{cat}-{cls}", lambda P, new, s=sel, cat=cat, cls=cls:
                        P.cap_plot(s, spec, cat, aircraft_class=cls)))
    return out


def alternated(build, name, old_plots, new_plots, repeat: int, out: Path, *, new_for_both: bool = False):
    """Make and save one figure ``repeat`` times with each side's plots module, old first on even repeats (both
    saved by this tree's ``save_figure`` into ``out/old``, ``out/new``): ``{side: (median make CPU-s, median
    save CPU-s)}``. ``build(plots, new)``; ``new_for_both``: ``new`` is True for both sides."""
    rows = {"old": [], "new": []}
    for r in range(repeat):
        for w in (("old", "new") if r % 2 == 0 else ("new", "old")):
            P = old_plots if w == "old" else new_plots
            t0 = time.process_time()
            fig = build(P, new_for_both or w == "new")
            t1 = time.process_time()
            new_plots.save_figure(fig, out / w / f"{name}.png")
            rows[w].append((t1 - t0, time.process_time() - t1))
    return {w: (statistics.median(b for b, _ in rows[w]), statistics.median(sv for _, sv in rows[w]))
            for w in rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", default=["1a", "1b", "1d", "1g", "2a", "2e", "2h"],
                    help="cases of the per-case figures")
    ap.add_argument("--ref", default="221bb31", help="git revision of the reference plots.py (default 221bb31)")
    ap.add_argument("--designs", default=None, help="folder of design JSONs (a report design cache)")
    ap.add_argument("--repeat", type=int, default=5, help="alternated repeats per figure (default 5)")
    ap.add_argument("--out", default=None, help="keep the last old/new PNG and SVG files here (old/, new/)")
    args = ap.parse_args(argv)

    from fbwhq import plots as new_plots

    old_plots = load_ref(args.ref)
    spec, cases = setup(args.cases, args.designs)
    todo = jobs(spec, cases, args.cases)
    load0 = os.getloadavg()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp())
    for w in ("old", "new"):
        (out / w).mkdir(parents=True, exist_ok=True)
    per: dict = {}
    same = [0, 0]
    for kind, name, build in todo:
        med = alternated(build, name, old_plots, new_plots, args.repeat, out)
        k = per.setdefault(kind, {"n": 0, "old": [0.0, 0.0], "new": [0.0, 0.0]})
        k["n"] += 1
        for w in ("old", "new"):
            k[w][0] += med[w][0]
            k[w][1] += med[w][1]
        same[0] += (out / "old" / f"{name}.png").read_bytes() == (out / "new" / f"{name}.png").read_bytes()
        same[1] += 1
    load1 = os.getloadavg()
    print(f"figures: per-case {', '.join(args.cases)}; index over {len(cases)} cases; CPU seconds, medians of "
          f"{args.repeat} alternated runs; reference {args.ref}; load average {load0[0]:.1f} -> {load1[0]:.1f} "
          "(2 shared cores)")
    print(f"{'kind':<14} {'n':>3} {'old build':>10} {'old save':>9} {'old total':>10} {'new build':>10} "
          f"{'new save':>9} {'new total':>10} {'old/new':>8}")
    tot = [0.0, 0.0]
    for kind, k in per.items():
        o, n_ = sum(k["old"]), sum(k["new"])
        tot[0] += o
        tot[1] += n_
        print(f"{kind:<14} {k['n']:>3} {k['old'][0]:>10.3f} {k['old'][1]:>9.3f} {o:>10.3f} {k['new'][0]:>10.3f} "
              f"{k['new'][1]:>9.3f} {n_:>10.3f} {o / n_:>8.2f}")
    print(f"{'all':<14} {sum(k['n'] for k in per.values()):>3} {'':>10} {'':>9} {tot[0]:>10.3f} {'':>10} {'':>9} "
          f"{tot[1]:>10.3f} {tot[0] / tot[1]:>8.2f}")
    print(f"PNG bytes old == new: {same[0]}/{same[1]} figures")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
