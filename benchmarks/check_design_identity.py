"""Design all 18 bundled cases robustly (as the campaign does) and compare each DesignResult.to_dict()
(minus 'timings' and 'seconds' fields) with the pinned cache /tmp/s8/pinned/*.json 'result'.
Also prints the per-stage CPU sums (timings) of this run. Usage: check.py [workers] [cases...]"""
import json, glob, sys, time, warnings
warnings.simplefilter("ignore")
from fbwhq.model import load_model, list_cases
from fbwhq.report import campaign

def strip(x):
    if isinstance(x, dict):
        return {k: strip(v) for k, v in x.items() if k not in ("timings", "seconds")}
    if isinstance(x, list):
        return [strip(v) for v in x]
    return x

pinned = {}
for f in glob.glob("/tmp/s8/pinned/*.json"):
    d = json.load(open(f))
    pinned[d["case"]] = d["result"]
workers = int(sys.argv[1]) if len(sys.argv) > 1 else 2
cases = sys.argv[2:] or sorted(pinned)
ms = [load_model(c) for c in cases]
t = time.monotonic()
out = campaign.design_all(ms, robust=True, progress=False, workers=workers, cache=False)
wall = time.monotonic() - t
bad = 0
stages = {}
for c, r in zip(cases, out):
    if not isinstance(r, dict):
        print("ERROR", c, r); bad += 1; continue
    for k, v in r.get("timings", {}).items():
        stages[k] = stages.get(k, 0) + v
    a, b = json.dumps(strip(r), sort_keys=True), json.dumps(strip(pinned[c]), sort_keys=True)
    if a != b:
        bad += 1
        # locate first differing key
        ra, rb = strip(r), strip(pinned[c])
        diffk = [k for k in set(ra) | set(rb) if json.dumps(ra.get(k), sort_keys=True) != json.dumps(rb.get(k), sort_keys=True)]
        print("DIFF", c, sorted(diffk))
print(f"{len(cases) - bad}/{len(cases)} identical; wall {wall:.1f}s;", {k: round(v, 2) for k, v in stages.items()})
sys.exit(1 if bad else 0)
