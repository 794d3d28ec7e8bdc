"""Where the time of ``fbwhq design CASE --target level1`` goes: wall time of each stage, or a cProfile table.

    PYTHONPATH=src python benchmarks/profile_design.py [CASE ...]              # stages (default 2e)
    PYTHONPATH=src python benchmarks/profile_design.py 2e --cprofile [--prof FILE]

**Stages** (default; no profiler): each case runs in a fresh ``python`` process (so its imports are
cold, as for the command), which times with ``time.perf_counter``: the imports ``fbwhq design`` makes
before designing (``fbwhq.cli``, ``fbwhq.design``, ``fbwhq.seed.cases``), the dependencies the design
imports on first use (python-control, Clarabel, scipy.optimize and fbwhq's synthesis back ends, imported
here up front so that no stage below pays for them; anything still imported during the design is
listed), loading the case and its c.g. partner, the design itself through the command line's own code
path (``fbwhq.cli.main(["design", CASE, "--target", "level1"])``: robust design, checks, command path)
split into the stages of :data:`fbwhq.design.orchestrate.STAGES` (``DesignResult.timings``) with every
attempt (``attempts[i].seconds``), and the output (``to_dict`` + the JSON text, and the text report).
The load average is recorded; on a shared machine compare shares, not seconds.

**cProfile** (``--cprofile``): profiles the whole command in this process (imports included), or reads
an earlier profile (``--prof``, e.g. from ``python -m cProfile -o FILE -m fbwhq design 2e``): the
cumulative time of the functions that matter, as a share of the command, with call counts and time per
call. cProfile adds overhead to every Python call, so the shares (not the seconds) are the result.

Both write benchmarks/results/design-profile.json (merged with earlier runs) and design-profile.md (the
stage tables, the last cProfile table, then design-profile-analysis.md). The whole-process time without
either is in benchmarks/results/processes.md. Not a test.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import io
import json
import os
import pstats
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent

# (label, substring of "file:line(function)" in pstats keys); first match wins per label
ROWS = [
    ("whole command (cli main)", "cli.py", "main"),
    ("design() orchestration", "orchestrate.py", "design"),
    ("one method + its loop, grades and gate (attempt)", "orchestrate.py", "attempt"),
    ("structured synthesis (structured_design)", "structured.py", "structured_design"),
    ("  SQP loops (_sqp, all starts)", "structured.py", "_sqp"),
    ("    QP sub-problems (_solve_qp: Clarabel, the problem as matrices)", "structured.py", "_solve_qp"),
    ("    constraint evaluation (_constraints, via _merit)", "structured.py", "_constraints"),
    ("      names carried by continuity (_Groups._carry)", "structured.py", "_carry"),
    ("      named from scratch (closed_loop_groups, eigenvector participation)", "structured.py", "_scratch"),
    ("      invariant-subspace restrictions (near a coalescence only)", "structured.py", "_restriction"),
    ("  spectral projectors, all callers (Schur + Sylvester)", "modes.py", "spectral_projector"),
    ("  LQR start and the lqr method (lqr_design)", "lqr.py", "lqr_design"),
    ("  pole-placement start (place_modes, with the control import)", "place.py", "place_modes"),
    ("target check of each answer (satisfied)", "targets.py", "satisfied"),
    ("loop, grades and gate of each method (_evaluate)", "orchestrate.py", "_evaluate"),
    ("  acceptance gate (margins, disk margin, responses)", "gate.py", "acceptance_gate"),
    ("robust design choice (_robust_choice, incl. its attempts)", "orchestrate.py", "_robust_choice"),
    ("checks: robustness (batched grading, all calls)", "checks.py", "robustness"),
    ("checks: closed-loop assessments, all callers", "checks.py", "closed_loop_assessment"),
    ("command path + equivalent systems (command_path_step)", "command.py", "command_path_step"),
    ("  LOES fits (fit_loes)", "loes.py", "fit_loes"),
    ("checks: manoeuvre points", "checks.py", "manoeuvre"),
    ("checks: loop margins", "checks.py", "loop_margins"),
    ("checks: step responses", "checks.py", "step_responses"),
]


def _find(stats, fname, func):
    best = None
    for (f, line, fn), (cc, nc, tt, ct, callers) in stats.stats.items():
        if f.endswith(fname) and fn == func:
            if best is None or ct > best[1]:
                best = (nc, ct)
    return best


#: Imported up front by the stage run (first use inside the design otherwise): python-control (pole placement,
#: with matplotlib and scipy.signal), Clarabel (the structured SQP's QPs), scipy.optimize (LOES fits, manoeuvre
#: points) and fbwhq's back ends. All of them are in the CLI's design path; the design's own time is then compute.
LAZY_IMPORTS = ("control", "clarabel", "scipy.optimize", "fbwhq.synthesis.structured", "fbwhq.synthesis.place",
                "fbwhq.synthesis.lqr", "fbwhq.synthesis.structured_multi", "fbwhq.loes", "fbwhq.equivalent",
                "fbwhq.manoeuvre")


def stage_run(case: str) -> dict:
    """One ``fbwhq design CASE --target level1`` in this (fresh) process, timed stage by stage."""
    t = {}
    t0 = time.perf_counter()
    import fbwhq.cli as cli  # noqa: PLC0415  (what `python -m fbwhq` imports before main)
    import fbwhq.design  # noqa: PLC0415,F401  (what _cmd_design imports first)
    import fbwhq.seed.cases  # noqa: PLC0415,F401
    t["imports: fbwhq.cli, fbwhq.design, fbwhq.seed.cases"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    import importlib  # noqa: PLC0415

    for m in LAZY_IMPORTS:
        importlib.import_module(m)
    t["imports on first use: " + ", ".join(m.removeprefix("fbwhq.") for m in LAZY_IMPORTS)] = time.perf_counter() - t0
    before = set(sys.modules)
    captured, load = [], {}
    dmod, mmod = sys.modules["fbwhq.design"], sys.modules["fbwhq.model"]  # (fbwhq.design is the function)
    real_design, real_load = dmod.design, mmod.load_model

    def timed_load(*a, **k):
        t1 = time.perf_counter()
        try:
            return real_load(*a, **k)
        finally:
            load["s"] = load.get("s", 0.0) + time.perf_counter() - t1

    def keep(*a, **k):
        res = real_design(*a, **k)
        captured.append(res)
        return res

    dmod.design, mmod.load_model = keep, timed_load
    try:
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            rc = cli.main(["design", case, "--target", "level1"])
        main_s = time.perf_counter() - t0
    finally:
        dmod.design, mmod.load_model = real_design, real_load
    res = captured[0]
    new = sorted(m for m in set(sys.modules) - before if not m.startswith("_"))
    t0 = time.perf_counter()
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        cli.emit_json(res.to_dict())  # what `fbwhq design --json` prints
    t_json = time.perf_counter() - t0
    text = buf.getvalue()
    t0 = time.perf_counter()
    body = str(res)
    t_text = time.perf_counter() - t0
    stages = dict(res.timings or {})
    design_s = sum(stages.values())
    return {"case": case, "rc": rc, "method": res.method, "target_met": bool(res.target_met),
            "imports": t, "main_seconds": main_s, "load_model_seconds": load.get("s", 0.0), "stages": stages,
            "design_seconds": design_s, "attempts": [(a["method"], a.get("seconds")) for a in res.attempts],
            "output_seconds": {"--json (to_dict + emit_json)": t_json, "text (str)": t_text},
            "json_chars": len(text), "text_chars": len(body),
            "imported_during_design": [m for m in new if m.count(".") == 0 or m.startswith("fbwhq.")]}


def stage_table(r: dict) -> list:
    total = r["main_seconds"] + sum(r["imports"].values())
    la = r.get("load_average", [float("nan")] * 2)
    lines = [f"### `fbwhq design {r['case']} --target level1` by stage ({r.get('date', '')}, load average "
             f"{la[0]:.1f} -> {la[1]:.1f})", "",
             f"Kept {r['method']}, target met: {r['target_met']}. Shares of the imports + `cli.main` "
             f"({total:.2f} s; the output rows are re-timed after it).", "",
             "| stage | seconds | share |", "|---|---|---|"]
    for k, v in r["imports"].items():
        lines.append(f"| {k} | {v:.3f} | {v / total:.0%} |")
    lines.append(f"| load the case and its c.g. partner | {r['load_model_seconds']:.3f} | "
                 f"{r['load_model_seconds'] / total:.0%} |")
    for k, v in r["stages"].items():
        lines.append(f"| design: {k} | {v:.3f} | {v / total:.0%} |")
    design_s = sum(r["stages"].values())
    lines.append(f"| design() total (wall) | {design_s:.3f} | {design_s / total:.0%} |")
    for k, v in r["output_seconds"].items():
        lines.append(f"| output: {k} | {v:.3f} | {v / total:.0%} |")
    lines += ["", "Attempts (each method's synthesis, loop, grades and gate; nominal first, then the robust "
              "candidates): " + "; ".join(f"{m} {s:.2f} s" for m, s in r["attempts"]) + "."]
    if r["imported_during_design"]:
        lines += ["", "Imported during the design (not pre-imported): " + ", ".join(r["imported_during_design"]) + "."]
    return lines


def write_md(doc: dict) -> Path:
    lines = ["# Where `fbwhq design CASE --target level1` spends its time", "",
             "Written by `benchmarks/profile_design.py` (docstring: what is timed and how). Seconds on 2 shared "
             "cores are inflated by the load beside them: compare shares.", "", "## Stages (wall time, no profiler)", ""]
    for case in sorted(doc.get("stages", {})):
        lines += stage_table(doc["stages"][case]) + [""]
    if doc.get("cprofile"):
        lines += ["## cProfile", ""] + doc["cprofile"]
    path = HERE / "results" / "design-profile.md"
    analysis = HERE / "results" / "design-profile-analysis.md"
    text = "\n".join(lines).rstrip() + "\n"
    if analysis.exists():
        text += "\n" + analysis.read_text(encoding="utf-8")
    for p, body in ((path, text), (path.with_suffix(".json"), json.dumps(doc, indent=1) + "\n")):
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(body, encoding="utf-8")
        os.replace(tmp, p)
    print(text)
    print(f"wrote {path}")
    return path


def cprofile_table(args) -> list:
    load0 = os.getloadavg()
    if args.prof:
        stats = pstats.Stats(args.prof)
        source = f"profile file {args.prof} (load at profiling time not recorded here)"
    else:
        from fbwhq.cli import main as cli_main

        pr = cProfile.Profile()
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            pr.runcall(cli_main, ["design", args.case[0], "--target", "level1"])
        wall = time.perf_counter() - t0
        stats = pstats.Stats(pr)
        source = (f"in-process cProfile of `fbwhq design {args.case[0]} --target level1` ({wall:.1f} s with the "
                  "profiler)")
    total = _find(stats, "cli.py", "main")
    tot = total[1] if total else max(ct for (_, _, _, ct, _) in stats.stats.values())
    load = "" if args.prof else f"; load average {load0[0]:.1f} (2 shared cores)"
    lines = [f"Source: {source}{load}. Shares of the command's cumulative "
             "time (cProfile inflates Python-call-heavy code; compare shares).", "",
             "| part | calls | cumulative [s] | share | per call [ms] |", "|---|---|---|---|---|"]
    for label, fname, func in ROWS:
        r = _find(stats, fname, func)
        if r is None:
            lines.append(f"| {label} | - | - | - | - |")
            continue
        nc, ct = r
        lines.append(f"| {label} | {nc} | {ct:.2f} | {ct / tot:.0%} | {1e3 * ct / max(nc, 1):.1f} |")
    return lines + [""]



def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="*", default=["2e"])
    ap.add_argument("--cprofile", action="store_true", help="a cProfile table of the first case instead of stages")
    ap.add_argument("--prof", help="with --cprofile: read this profile instead of running one")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # worker: one stage run, JSON on stdout
    args = ap.parse_args(argv)
    if args.one:
        sys.stdout.write(json.dumps(stage_run(args.one)) + "\n")
        return 0
    path = HERE / "results" / "design-profile.json"
    doc = json.loads(path.read_text(encoding="utf-8")) if path.exists() else {}
    if args.cprofile:
        doc["cprofile"] = cprofile_table(args)
    else:
        env = dict(os.environ)
        env["PYTHONPATH"] = str(HERE.parent / "src") + os.pathsep + env.get("PYTHONPATH", "")
        env.setdefault("OPENBLAS_NUM_THREADS", "1")  # what the command line sets for itself (fbwhq._startup)
        for case in args.case:
            la0 = os.getloadavg()
            p = subprocess.run([sys.executable, __file__, "--one", case], env=env, capture_output=True, text=True,
                               check=False)
            if p.returncode != 0:
                raise SystemExit(f"stage run of {case} failed ({p.returncode}): {p.stderr.strip()[-600:]}")
            r = json.loads(p.stdout.strip().splitlines()[-1])
            r["load_average"], r["date"] = [la0[0], os.getloadavg()[0]], time.strftime("%Y-%m-%dT%H:%M:%S")
            doc.setdefault("stages", {})[case] = r
    write_md(doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
