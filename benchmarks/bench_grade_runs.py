"""The grade_many ratios of issue 16 over several whole runs of bench_grade_many.py, with their median.

    PYTHONPATH=src python benchmarks/bench_grade_runs.py [--runs 3] [-- ARGS for bench_grade_many]
    PYTHONPATH=src python benchmarks/bench_grade_runs.py --from DIR1 DIR2 DIR3   # runs already made

Each run is one ``bench_grade_many.main()`` (every path interleaved in one process, medians of its
repeats); on a shared machine a run's ratios move with the load, so the goals are judged on the
median over the runs. Writes benchmarks/results/grade_many_runs.md and copies the median run's
table to benchmarks/results/grade_many.md / .json. Not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).parent
GOALS = [("symmetric", "eig_vectors", 1.5), ("coupled", "eig_vectors", 0.6), ("symmetric", "control_loop", 5.0),
         ("symmetric", "grade_many_2_threads", None), ("coupled", "grade_many_2_threads", None)]
#: session-4 aims above the goals (issue 16 follow-up): shown beside the goals, judged the same way
AIMS = {("symmetric", "eig_vectors"): 1.8, ("coupled", "eig_vectors"): 0.75}
#: with ``-- --before REV``: the current grade_many's speed-up over REV's, same run
BEFORE = [("symmetric", "grade_many_before"), ("coupled", "grade_many_before")]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--from", dest="dirs", nargs="*", default=None, help="directories holding grade_many.json")
    ap.add_argument("rest", nargs="*", help="arguments for bench_grade_many.py (after --)")
    args = ap.parse_args(argv)
    dirs = [Path(d) for d in args.dirs] if args.dirs else []
    if not dirs:
        sys.path.insert(0, str(HERE))
        import bench_grade_many

        tmp = Path(tempfile.mkdtemp(prefix="grade_runs_"))
        for i in range(args.runs):
            d = tmp / f"run{i + 1}"
            bench_grade_many.main(list(args.rest) + ["--out", str(d / "grade_many")])
            dirs.append(d)
    runs = [json.loads((d / "grade_many.json").read_text()) for d in dirs]
    rel = lambda r, s, k: r["stacks"][s]["relative_to_grade_many"][k]  # noqa: E731
    relc = lambda r, s, k: r["stacks"][s].get("relative_to_grade_many_cpu", {}).get(k, float("nan"))  # noqa: E731
    lines = [f"# grade_many ratios over {len(runs)} runs (`benchmarks/bench_grade_runs.py`, {time.strftime('%Y-%m-%d')})",
             "", f"Each run: `benchmarks/bench_grade_many.py` ({runs[0]['n_models']} models of case {runs[0]['case']}, "
             f"every path interleaved {runs[0]['repeat']} times in one process, ratios of the median times). "
             "The machine (2 CPUs) was shared with other jobs: the load averages are beside each run.", "",
             "| stack | grade_many against | goal (aim) | " + " | ".join(f"run {i + 1}" for i in range(len(runs)))
             + " | median | median, CPU time |",
             "|---|---|---|" + "---|" * (len(runs) + 2)]
    for s, k, g in GOALS:
        # the threads row: speed-up of two threads over one (rate ratio), above 1 = the second core helped
        vals = [(1 / rel(r, s, k)) if g is None else rel(r, s, k) for r in runs]
        med = statistics.median(vals)
        aim = AIMS.get((s, k))
        goal = "—" if g is None else f"≥ {g}×" + (f" (≥ {aim}×)" if aim else "")
        verdict = "" if g is None else (" (met)" if med >= g else " (NOT met)")
        if aim and g is not None:
            verdict += "; aim met" if med >= aim else "; aim not met"
        what = "itself on two threads (speed-up)" if g is None else k.replace("_", " ")
        cpu = "—" if g is None else f"{statistics.median([relc(r, s, k) for r in runs]):.2f}×"
        lines.append(f"| {s} | {what} | {goal} | " + " | ".join(f"{v:.2f}×" for v in vals)
                     + f" | {med:.2f}×{verdict} | {cpu} |")
    for s, k in BEFORE:
        if all(k in r["stacks"][s]["relative_to_grade_many"] for r in runs):
            # rel = rate of grade_many now / rate of the --before revision's: above 1, now is faster
            vals = [rel(r, s, k) for r in runs]
            cpu = statistics.median([relc(r, s, k) for r in runs])
            lines.append(f"| {s} | speed-up over the `--before` revision | — | " + " | ".join(f"{v:.2f}×" for v in vals)
                         + f" | {statistics.median(vals):.2f}× | {cpu:.2f}× |")
    lines += ["", "Load average (1 min) before / after each run: " + "; ".join(
        f"run {i + 1}: {r['environment']['load_average_before'][0]:.1f} / {r['environment']['load_average_after'][0]:.1f}"
        for i, r in enumerate(runs)) + ".",
              "", "\"Itself on two threads\": the rate of grade_many on the stack's two halves in two threads over its "
              "rate in one (above 1: the second core helped).", ""]
    text = "\n".join(lines) + "\n"
    print(text)
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / "grade_many_runs.md").write_text(text, encoding="utf-8")
    key = [rel(r, "symmetric", "eig_vectors") for r in runs]
    mid = sorted(range(len(runs)), key=lambda i: key[i])[len(runs) // 2]
    for ext in (".md", ".json"):
        shutil.copyfile(dirs[mid] / f"grade_many{ext}", out / f"grade_many{ext}")
    print(f"wrote {out / 'grade_many_runs.md'}; {out / 'grade_many.md'} is run {mid + 1} (the median symmetric ratio)")


if __name__ == "__main__":
    main()
