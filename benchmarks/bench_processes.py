"""Whole-process times of fbwhq commands against the time to import their dependencies (ratios, one run).

    PYTHONPATH=src python benchmarks/bench_processes.py [analyse] [design] [campaign] [--repeat 5] [--case 2e]

* ``analyse``: ``python -m fbwhq analyse 1a`` against ``python -c "import numpy, scipy.linalg"``
  (goal <= 1.5x);
* ``design``: ``python -m fbwhq design 2e --target level1`` (``--case``: another case) against
  ``python -c "import numpy, scipy.linalg, control, casadi, cvxpy, clarabel"`` (goal <= 2x);
* ``campaign``: ``python -m fbwhq report --all --design --out DIR`` with a cold design cache (a new
  ``--cache`` folder) and then warm (the same folder), against the same dependency baseline
  (goals <= 20x cold, <= 2x warm). The warm run finds the designs *and* the rendered pages and
  figures in that folder (``DIR/pages``, the report's page cache, issue 16), so it draws nothing.

Each command and its baseline run interleaved, ``--repeat`` times (the campaign once cold and once
warm, its baseline ``--repeat`` times around them); the medians give the ratios. The load average
is recorded (1, 5 and 15 minutes before and after each part, and the 1-minute one before every timed
run): on a shared machine only the ratios are comparable. Each part can be run alone (give its name);
the others' earlier results are kept. Where the time of one design goes: benchmarks/profile_design.py. Writes
benchmarks/results/processes.md and processes.json (merged with earlier runs of other parts).
Not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).parent
PY = sys.executable
BASE_ANALYSE = [PY, "-c", "import numpy, scipy.linalg"]
BASE_DESIGN = [PY, "-c", "import numpy, scipy.linalg, control, casadi, cvxpy, clarabel"]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(HERE.parent / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


#: The 1-minute load average before every timed run of this process (recorded per part).
LOADS: list = []


def timed(cmd) -> float:
    LOADS.append(round(os.getloadavg()[0], 2))
    t = time.perf_counter()
    r = subprocess.run(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    dt = time.perf_counter() - t
    if r.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr.strip()[-400:]}")
    return dt


def pair(cmd, base, repeat):
    timed(cmd), timed(base)  # warm the file cache and byte-compiled modules
    tc, tb = [], []
    for _ in range(repeat):
        tc.append(timed(cmd))
        tb.append(timed(base))
    mc, mb = statistics.median(tc), statistics.median(tb)
    return {"command": cmd[1:], "baseline": base[1:], "seconds": tc, "baseline_seconds": tb,
            "median": mc, "baseline_median": mb, "ratio": mc / mb}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("parts", nargs="*", default=["analyse", "design", "campaign"])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--case", default="2e", help="the case of the design part (default 2e, the goal's case)")
    ap.add_argument("--table-only", action="store_true", help="rewrite processes.md from processes.json, run nothing")
    args = ap.parse_args(argv)
    path = HERE / "results" / "processes.json"
    out = json.loads(path.read_text()) if path.exists() else {}
    if args.table_only:
        write_results(out, path)
        return out
    fb = [PY, "-m", "fbwhq"]
    for part in args.parts:
        load0 = os.getloadavg()
        LOADS.clear()
        if part == "analyse":
            r = pair(fb + ["analyse", "1a"], BASE_ANALYSE, args.repeat)
            r["goal"] = 1.5
        elif part == "design":
            r = pair(fb + ["design", args.case, "--target", "level1"], BASE_DESIGN, max(3, args.repeat // 2))
            r["goal"] = 2.0
        elif part == "campaign":
            with tempfile.TemporaryDirectory() as tmp:
                cache, rep = Path(tmp) / "cache", Path(tmp) / "report"
                cmd = fb + ["report", "--all", "--design", "--quiet", "--out", str(rep), "--cache", str(cache)]
                tb = [timed(BASE_DESIGN) for _ in range(max(1, args.repeat // 2))]
                cold = timed(cmd)
                tb += [timed(BASE_DESIGN) for _ in range(max(1, args.repeat // 2))]
                warm = timed(cmd)
                tb += [timed(BASE_DESIGN) for _ in range(max(1, args.repeat // 2))]
            mb = statistics.median(tb)
            r = {"command": cmd[1:-4] + ["--out", "DIR", "--cache", "DIR"], "baseline": BASE_DESIGN[1:],
                 "cold_seconds": cold, "warm_seconds": warm, "baseline_seconds": tb, "baseline_median": mb,
                 "ratio_cold": cold / mb, "ratio_warm": warm / mb, "goal_cold": 20.0, "goal_warm": 2.0,
                 "page_cache": True}
        else:
            raise SystemExit(f"unknown part {part!r}: expected analyse, design or campaign")
        r["load_average_before"], r["load_average_after"] = load0, os.getloadavg()
        r["load_average_per_run"] = list(LOADS)
        r["cpus"], r["date"] = os.cpu_count(), time.strftime("%Y-%m-%dT%H:%M:%S")
        out[part if part != "design" or args.case == "2e" else f"design:{args.case}"] = r
        print(part, json.dumps({k: v for k, v in r.items() if "ratio" in k or "median" in k or k.endswith("_seconds")
                                and not isinstance(v, list)}, indent=None))
    write_results(out)
    return out


def write_results(out: dict, path: Path = HERE / "results" / "processes.json") -> str:
    """Write ``out`` to processes.json and its table to processes.md (also: ``--table-only``)."""
    lines = ["# Whole-process times against dependency imports (`benchmarks/bench_processes.py`)", "",
             "Medians of interleaved runs on this machine; load averages recorded because the 2 cores are shared "
             "(compare the ratios).", "",
             "| command | baseline | command [s] | baseline [s] | ratio | goal | load avg (before, after) |",
             "|---|---|---|---|---|---|---|"]
    for part, r in out.items():
        la = f"{r['load_average_before'][0]:.1f}, {r['load_average_after'][0]:.1f}"
        if r.get("load_average_per_run"):
            la += f" (runs {min(r['load_average_per_run']):.1f}-{max(r['load_average_per_run']):.1f})"
        base = "python -c \"import " + r["baseline"][-1].removeprefix("import ") + "\""
        if part == "campaign":
            for kind in ("cold", "warm"):
                ok = r[f"ratio_{kind}"] <= r[f"goal_{kind}"]
                what = "cold cache" if kind == "cold" else ("warm design and page cache" if r.get("page_cache")
                                                           else "warm cache")
                lines.append(f"| `fbwhq report --all --design` ({what}) | `{base}` | {r[f'{kind}_seconds']:.1f} | "
                             f"{r['baseline_median']:.2f} | {r[f'ratio_{kind}']:.1f}× | ≤ {r[f'goal_{kind}']:g}× "
                             f"({'met' if ok else 'NOT met'}) | {la} |")
        else:
            ok = r["ratio"] <= r["goal"]
            cmd = "fbwhq " + " ".join(r["command"][2:])
            lines.append(f"| `{cmd}` | `{base}` | {r['median']:.2f} | {r['baseline_median']:.2f} | {r['ratio']:.2f}× | "
                         f"≤ {r['goal']:g}× ({'met' if ok else 'NOT met'}) | {la} |")
    text = "\n".join(lines) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    for p, body in ((path, json.dumps(out, indent=1) + "\n"), (path.with_suffix(".md"), text)):
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(body, encoding="utf-8")
        os.replace(tmp, p)
    print(text)
    return text


if __name__ == "__main__":
    main()
