"""Are the campaign's robust designs unchanged, bit for bit? (issue 16: design speed-ups must keep every number.)

    PYTHONPATH=src python benchmarks/check_design_identity.py PINNED_DIR [--workers N] [CASE ...]

Designs the bundled cases (default: every 1x and 2x case) as the campaign does
(:func:`fbwhq.report.campaign.design_all`, ``robust=True``, no cache; ``--workers 2``: a pool of 2, whose workers run
BLAS on one thread, as ``fbwhq report --all --design`` does) and compares each result's JSON, without the wall-time
fields (``timings`` and every ``seconds``), with the ``"result"`` of the design-cache entries in ``PINNED_DIR``
(``*.json`` of a campaign run with the reference code, e.g. ``fbwhq report --all --design --cache PINNED_DIR``).
Prints the cases that differ and the top-level keys where they do, and the stage times of this run (wall seconds
summed over the cases, from ``DesignResult.timings``); exits 1 when any case differs or fails. Not a test: it runs
the whole campaign's designs (about 25 CPU-s).
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import time
import warnings


def strip(x):
    """``x`` without its wall-time fields (``timings``, ``seconds``), at every depth."""
    if isinstance(x, dict):
        return {k: strip(v) for k, v in x.items() if k not in ("timings", "seconds")}
    if isinstance(x, list):
        return [strip(v) for v in x]
    return x


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pinned", help="folder of design-cache entries (*.json) made with the reference code")
    ap.add_argument("cases", nargs="*", help="case ids (default: every case in the pinned folder)")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from fbwhq.model import load_model
    from fbwhq.report import campaign

    pinned = {}
    for f in glob.glob(os.path.join(a.pinned, "*.json")):
        with open(f, encoding="utf-8") as fh:
            d = json.load(fh)
        pinned[d["case"]] = d["result"]
    cases = a.cases or sorted(pinned)
    missing = [c for c in cases if c not in pinned]
    if missing:
        print(f"not in {a.pinned}: {missing}")
        return 1
    t = time.monotonic()
    out = campaign.design_all([load_model(c) for c in cases], robust=True, progress=False, workers=a.workers,
                              cache=False)
    wall = time.monotonic() - t
    bad, stages = 0, {}
    for c, r in zip(cases, out):
        if not isinstance(r, dict):
            print("ERROR", c, r)
            bad += 1
            continue
        for k, v in r.get("timings", {}).items():
            stages[k] = stages.get(k, 0.0) + v
        ra, rb = strip(r), strip(pinned[c])
        if json.dumps(ra, sort_keys=True) != json.dumps(rb, sort_keys=True):
            bad += 1
            keys = sorted(k for k in set(ra) | set(rb)
                          if json.dumps(ra.get(k), sort_keys=True) != json.dumps(rb.get(k), sort_keys=True))
            print("DIFF", c, keys)
    print(f"{len(cases) - bad}/{len(cases)} identical; wall {wall:.1f} s; stage wall seconds summed:",
          {k: round(v, 2) for k, v in stages.items()}, f"; load {os.getloadavg()}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
