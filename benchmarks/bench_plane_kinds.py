"""The four plane figure kinds of the campaign (open-loop s-plane, design s-plane, design steps, c.g. locus), as the
report draws them for all 18 bundled cases, with a revision's ``src/fbwhq/plots.py`` (old) and this tree's (new),
alternately, in one process; make and save CPU seconds (``time.process_time``), medians of ``--repeat`` per figure,
summed per kind; the PNG and SVG bytes of old and new compared.

    python benchmarks/bench_plane_kinds.py --designs DIR [--ref REV] [--repeat N] [--cases N] [--kinds K,...]

``--designs DIR``: a report design cache (``{"case", "result"}`` JSON files, e.g. the campaign's robust designs).
Both sides save with this tree's ``save_figure`` and draw the steps through this tree's
``report.build._steps_figure`` (given the side's plots module); the c.g. locus once per pair (by its case of the
smaller id), as the report draws it. Seconds on a shared machine are inflated by the load: compare the ratios.
"""

from __future__ import annotations

import argparse
import collections
import os
import tempfile
from pathlib import Path

import bench_figures_plane as B


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", required=True, help="folder of design JSONs (a report design cache)")
    ap.add_argument("--ref", default="bd199a7", help="git revision of the reference plots.py (default bd199a7)")
    ap.add_argument("--repeat", type=int, default=4, help="alternated repeats per figure (default 4)")
    ap.add_argument("--cases", type=int, default=18, help="the first N bundled cases (default 18)")
    ap.add_argument("--kinds", default="cg,splane,design-splane,design-steps")
    ap.add_argument("--out", default=None, help="keep the last old/new PNG and SVG files here (old/, new/)")
    args = ap.parse_args(argv)

    from fbwhq import plots as new_plots
    from fbwhq.model import list_cases
    from fbwhq.seed.cases import partner_id

    old_plots = B.load_ref(args.ref)
    seed = [c["id"] for c in list_cases() if c["kind"] == "cases"][:args.cases]
    spec, cases = B.setup(seed, args.designs)
    kinds = args.kinds.split(",")
    todo = [j for j in B.jobs(spec, cases, seed) if j[0] in kinds]
    todo = [j for j in todo if j[0] != "cg" or (partner_id(j[1][:-3], seed) or "") > j[1][:-3]]
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp())
    for w in ("old", "new"):
        (out / w).mkdir(parents=True, exist_ok=True)
    per = collections.defaultdict(lambda: {"old": [0.0, 0.0], "new": [0.0, 0.0]})
    n, same = collections.Counter(), collections.Counter()
    load0 = os.getloadavg()[0]
    for kind, name, build in todo:
        med = B.alternated(build, name, old_plots, new_plots, args.repeat, out, new_for_both=True)
        for w in ("old", "new"):
            per[kind][w][0] += med[w][0]
            per[kind][w][1] += med[w][1]
        n[kind] += 1
        for ext in ("png", "svg"):
            same[kind, ext] += (out / "old" / f"{name}.{ext}").read_bytes() == (out / "new" / f"{name}.{ext}").read_bytes()
    print(f"reference {args.ref}; {len(seed)} cases; CPU s, medians of {args.repeat} alternated runs; "
          f"load average {load0:.1f} -> {os.getloadavg()[0]:.1f} (2 shared cores)")
    print(f"{'kind':<14} {'n':>3} {'old make':>9} {'old save':>9} {'new make':>9} {'new save':>9} {'old/new':>8} "
          f"{'PNG same':>9} {'SVG same':>9}")
    tot = [0.0, 0.0]
    for kind, d in per.items():
        o, nn = sum(d["old"]), sum(d["new"])
        tot[0] += o
        tot[1] += nn
        print(f"{kind:<14} {n[kind]:>3} {d['old'][0]:>9.3f} {d['old'][1]:>9.3f} {d['new'][0]:>9.3f} {d['new'][1]:>9.3f} "
              f"{o / nn:>8.3f} {same[kind, 'png']:>5}/{n[kind]:<3} {same[kind, 'svg']:>5}/{n[kind]:<3}")
    print(f"{'all':<14} {sum(n.values()):>3} {'':>9} {tot[0]:>9.3f} {'':>9} {tot[1]:>9.3f} {tot[0] / tot[1]:>8.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
