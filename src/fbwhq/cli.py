"""The ``fbwhq`` command line: one command map, each command a thin call into the library.

Exit status: 0 done (or target met), 1 ran but target not met, 2 bad input or usage, an output
that cannot be written (no space, permission) or an input too large (one line on stderr, never a
traceback), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM; temporary files removed), 3 an
internal error (a bug: one line; ``FBWHQ_DEBUG=1`` shows the traceback). Output paths are checked
before any work starts. Warnings of a successful run are collapsed to a few lines. Heavy
libraries are imported inside the commands that need them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import warnings

from ._io import check_out_dir, check_write_path, os_error_message, short
from .errors import FbwhqError

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        raise _UsageError(f"{self.prog}: {message} (see '{self.prog} --help')")


class _UsageError(Exception):
    pass


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every ``finally``/``except BaseException``
    removes its temporary files (the report's folder, an atomic write's file)."""


#: Most warning lines a run prints on stderr (repeats collapsed: "(N times)").
MAX_WARNING_LINES = 3


def _finite(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{short(text, 40)}: expected a number") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"{text}: expected a finite number")
    return x


def _sample_count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{short(text, 40)}: expected a whole number of samples") from None
    if not 1 <= n <= 100_000:
        raise argparse.ArgumentTypeError(f"{n}: expected a number of samples from 1 to 100000")
    return n


def _positive(text: str) -> float:
    x = _finite(text)
    if not x > 0:
        raise argparse.ArgumentTypeError(f"{text}: expected a number > 0")
    return x


def _in_range(lo, hi, what):
    def conv(text: str) -> float:
        x = _finite(text)
        if not lo <= x <= hi:
            raise argparse.ArgumentTypeError(f"{text}: expected {what} in [{lo:g}, {hi:g}]")
        return x
    conv.__name__ = what
    return conv


def _positive_in(hi, what):
    def conv(text: str) -> float:
        x = _finite(text)
        if not 0 < x <= hi:
            raise argparse.ArgumentTypeError(f"{text}: expected {what} in (0, {hi:g}]")
        return x
    conv.__name__ = what
    return conv


def _clean(x):
    """TOML-safe copy: numpy scalars and arrays to Python, NaN/inf to None (:func:`_plain`)."""
    return _plain(x, nonfinite=None)


_KEEP = object()


def _plain(x, nonfinite=_KEEP):
    """numpy scalars and arrays to Python, keys to str, tuples to lists; a non-finite float kept
    (default, for :func:`_encode`) or replaced by ``nonfinite``. The one walk of ``_clean`` (TOML)
    and ``_clean_types`` (JSON)."""
    if isinstance(x, dict):
        return {str(k): _plain(v, nonfinite) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v, nonfinite) for v in x]
    if hasattr(x, "tolist") and not isinstance(x, (str, bytes)):
        return _plain(x.tolist(), nonfinite)
    if nonfinite is not _KEEP and isinstance(x, float) and not math.isfinite(x):
        return nonfinite
    return x


def _with_flags(err: FbwhqError, args) -> FbwhqError:
    """The library names values, not flags: add the command-line wording to its message."""
    msg = str(err)
    hints = []
    if "category=" in msg and getattr(args, "category", None) is None:
        hints.append("give --category A|B|C")
    if msg.startswith("target = "):
        hints.append("see --target")
    if msg.startswith("method = "):
        hints.append("see --method")
    if "refusing to replace it" in msg:
        msg = msg.replace("or force it (force=True writes", "or give --force (it writes")
    if msg != str(err) and not hints:
        return type(err)(msg)
    if not hints:
        return err
    new = type(err)(f"{msg} ({'; '.join(hints)})")
    return new


SCHEMA_VERSION = 1  # of every JSON document the CLI prints (docs/json.md); bumped on a breaking change
_NONFINITE = {"inf": "inf", "-inf": "-inf", "nan": "nan"}


def _encode(x):
    """The one JSON encoding (docs/json.md): a non-finite number in an object (a float, or the
    strings "inf"/"-inf"/"nan" of the grader's to_dict) becomes null with a sibling
    ``<key>_nonfinite`` = "inf" | "-inf" | "nan"; in an array it becomes null."""
    if isinstance(x, dict):
        out = {}
        for k, v in x.items():
            k = str(k)
            tag = _nonfinite(v)
            if tag is not None:
                out[k] = None
                out[f"{k}_nonfinite"] = tag
            else:
                out[k] = _encode(v)
        return out
    if isinstance(x, (list, tuple)):
        return [None if _nonfinite(v) else _encode(v) for v in x]
    return x


def _nonfinite(v):
    if isinstance(v, str):
        return _NONFINITE.get(v)
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return None


def _versioned(doc):
    """``schema_version`` first; ``aircraft_class`` beside its older alias ``class``."""
    if not isinstance(doc, dict):
        return doc
    out = {"schema_version": SCHEMA_VERSION}
    out.update(doc)
    if "class" in doc and "aircraft_class" not in doc:
        out["aircraft_class"] = doc["class"]
    return out


def emit_json(doc) -> None:
    """Print one JSON document: versioned, NaN/inf encoded as documented in docs/json.md.

    An object gets ``schema_version``; the one array document (``fbwhq cases --json``, kept an
    array for compatibility) carries it in every row."""
    doc = _encode(_clean_types(doc))
    doc = [_versioned(r) for r in doc] if isinstance(doc, list) else _versioned(doc)
    sys.stdout.write(json.dumps(doc, indent=1, allow_nan=False) + "\n")


def _clean_types(x):
    """numpy scalars and arrays to Python (non-finite floats kept for ``_encode``): :func:`_plain`."""
    return _plain(x)


def _level_range(model, **kw):
    """(level_range, level_range_note) of the model's matrix family (fbwhq.seed.levels; None + why when none)."""
    from .seed.levels import level_range_doc

    return level_range_doc(model, **kw)


def _level_range_text(model, ranges, note, sensitivity=None) -> list[str]:
    """Text lines: the unsettled modes of a reconstructed case, the printed-digits statement for 1a."""
    from .seed.levels import MODE_LABEL, range_lines

    if ranges is not None:
        lines = range_lines(ranges)
        settled = [f"{MODE_LABEL.get(k, k)} {'worse than 3' if r['min'] == 4 else r['min']}"
                   for k, r in ranges.items() if r["settled"]]
        out = ["", f"reconstruction uncertainty: levels {note}:"]
        out += [f"  {x}" for x in lines] or ["  every graded mode has one level over the family"]
        if settled:
            out.append("  settled by the published data: " + ", ".join(settled))
        return out
    if model.provenance == "published" and sensitivity is not None:
        loose = [w for w in sensitivity if w.startswith("sensitivity:")]
        return ["", "reconstruction uncertainty: none (" + note.split(":")[0] + "); what its printed digits leave open:"] + (
            [f"  {w}" for w in loose] or ["  the sign of every mode's real part is settled by the printed digits"])
    if model.provenance == "published" and model.id == "1a":
        return ["", "reconstruction uncertainty: none (" + note.split(":")[0] + "); what its printed digits leave "
                "open: the 'sensitivity' warnings above"]
    if model.provenance == "reconstructed":
        return ["", f"reconstruction uncertainty: no level range shown: {note}"]
    return []


def _cmd_analyse(args) -> int:
    from .analysis import analyse
    from .model import load_model

    model = load_model(args.target, variant=args.variant)
    result = analyse(model)
    ranges, note = _level_range(result.model)
    if args.json:
        emit_json({**result.to_dict(), "level_range": ranges, "level_range_note": note})
    else:
        print(result)
        for line in _level_range_text(result.model, ranges, note):
            print(line)
    return 0


def _cmd_grade(args) -> int:
    from .grading import grade
    from .model import load_model

    result = grade(load_model(args.target, variant=args.variant), args.spec, aircraft_class=args.aircraft_class,
                   category=args.category)
    mdl = result.analysis.model if result.analysis is not None else None
    ranges, note = (_level_range(mdl, spec=args.spec, aircraft_class=result.aircraft_class,
                                 category=result.category) if mdl is not None else (None, "no model"))
    if args.json:
        emit_json({**result.to_dict(), "level_range": ranges, "level_range_note": note})
    else:
        print(result)
        sens = None
        if mdl is not None and mdl.provenance == "published" and mdl.significant_digits:
            from .analysis import analyse

            sens = analyse(mdl).warnings
        for line in _level_range_text(mdl, ranges, note, sens) if mdl is not None else []:
            print(line)
    return 0


def _cmd_manoeuvre(args) -> int:
    from .core.text import num, table
    from .errors import ModelError
    from .manoeuvre import manoeuvre_points, pair_problems
    from .model import load_model

    a = load_model(args.case_a, variant=args.variant)
    b = load_model(args.case_b, variant=args.variant)
    problems = pair_problems(a, b)
    if problems and not args.any_pair:
        raise ModelError(f"{a.id} and {b.id} are not a c.g. pair of one aircraft in one flight condition: "
                         + "; ".join(problems) + " (manoeuvre points interpolate A in the c.g. between them; "
                         "give --any-pair to compute them anyway)")
    points = manoeuvre_points(a, b, method=args.method)
    lo_cg, hi_cg = sorted([a.condition.cg, b.condition.cg])
    warnings = [f"not a c.g. pair: {p}; the points below mix two models and are not manoeuvre points of either"
                for p in problems]
    n_out = sum(1 for p in points if not p.within)
    if n_out:
        warnings.append(f"{n_out} of {len(points)} point(s) lie outside the pair's c.g. range {lo_cg:g} to {hi_cg:g}: "
                        "there A is extrapolated linearly, far from data")
    doc = {"cases": [a.id, b.id], "cg": [a.condition.cg, b.condition.cg], "method": args.method,
           "points": [p.to_dict() for p in points], "same_aircraft": not problems, "warnings": warnings}
    if args.json:
        emit_json(doc)
        return 0
    print(f"manoeuvre points of {a.id} (c.g. {a.condition.cg}) / {b.id} (c.g. {b.condition.cg}), method {args.method}")
    if args.method == "exact":
        print("searched: c.g. -0.5 to 1.5 m.a.c. (and the pair's range); A(x) interpolated linearly between the pair, "
              "extrapolated outside it")
    rows = [[p.mode, p.kind, num(p.cg, "{:.4f}"), "within" if p.within else "extrapolated", p.direction, p.quantity]
            for p in points]
    if rows:
        for line in table(["mode", "kind", "c.g. [mac]", "where", "unstable", "quantity"], rows, "<>><<<"):
            print(line)
        print("kind 1: an oscillatory pair's real part crosses zero; kind 2: a real root crosses zero; "
              "unstable: the side of the point on which the mode is unstable")
    else:
        print("none in the c.g. range searched")
    for w in warnings:
        print(f"warning: {w}")
    return 0


def _check_design_inputs(model) -> None:
    """A design needs inputs that move the airframe: refuse no inputs or an all-zero B in words."""
    import numpy as np

    if not model.inputs:
        raise FbwhqError(f"{model.id}: the model has no inputs (no 'inputs' and 'B'); expected the control "
                         "matrix B of the surfaces to design with")
    zero = [name for j, name in enumerate(model.inputs) if not np.any(model.B[:, j])]
    if len(zero) == len(model.inputs):
        raise FbwhqError(f"{model.id}: B is all zeros (inputs {short(list(model.inputs), 80)} move no state); "
                         "expected the control derivatives of at least one input")


def _cmd_design(args) -> int:
    from .design import design, save_design
    from .model import load_model
    from .seed.cases import cg_partner

    if not 0.0 <= args.margin < 1.0:
        raise _UsageError(f"fbwhq design: --margin {args.margin}: expected a fraction in [0, 1) (see 'fbwhq design --help')")
    model = load_model(args.target, variant=args.variant)
    _check_design_inputs(model)  # relia: a zero B is named before any synthesis
    from ._io import elapsed_notice  # (not from fbwhq.report: the design imports no report code)

    with elapsed_notice(f"fbwhq design: {model.id}, target {args.target_level}, method {args.method}"):
        res = design(model, target=args.target_level, method=args.method, spec=args.spec,
                     aircraft_class=args.aircraft_class, category=args.category, margin=args.margin,
                     cg_partner=cg_partner(model), gate=not args.no_gate, robust=args.robust,
                     robustness_samples=args.samples)
    if args.out:
        save_design(res, args.out)
    fam = None
    if args.family:  # issue 14 (fam): the same controller on every member of the case's matrix family
        from .report.family_designs import family_section, family_text

        fam = family_section(model, res)
    if args.json:
        emit_json(res.to_dict() if fam is None else {**res.to_dict(), "family": fam[0], "family_note": fam[1]})
    else:
        print(res)
        for line in family_text(*fam) if fam is not None else []:
            print(line)
        if args.out:
            print(f"wrote {args.out}")
    if not res.target_met:
        failed = res.gate.failed() if res.gate is not None else []
        why = ("the gate was not applied (--no-gate): target_met is false" if not res.gate_applied else
               f"acceptance gate failed: {', '.join(failed)}" if failed else "")
        sys.stderr.write(f"fbwhq design: target {args.target_level} not met for {res.case}: "
                         + "; ".join(x for x in [why] + res.reasons[:3] if x) + "\n")
        return 1
    return 0


def _cmd_import(args) -> int:
    import dataclasses
    import warnings

    from . import importers
    from .errors import ModelError
    from .model import model_to_dict, save_model

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", importers.TrimWarning)
        if args.kind == "derivatives":
            for flag, val in (("--g", args.g), ("--cd-alpha", args.cd_alpha)):
                if val is not None:
                    raise ModelError(f"fbwhq import derivatives: {flag} is for AVL files; give it in the "
                                     "derivatives file ([condition] g, [derivatives] CD_alpha)")
            model = importers.from_derivatives(args.file)
            if args.category:
                model = model.replace(condition=dataclasses.replace(model.condition, category=args.category))
        else:
            if args.mass is None or args.inertia is None:
                raise ModelError("fbwhq import avl: --mass KG and --inertia IXX,IYY,IZZ,IXZ are needed")
            try:
                ixx, iyy, izz, ixz = (float(x) for x in args.inertia.split(","))
            except ValueError as err:
                raise ModelError(f"--inertia {args.inertia!r}: expected four numbers IXX,IYY,IZZ,IXZ [kg m^2]") from err
            controls = dict(c.split("=", 1) for c in args.control) if args.control else None
            extra = {"g": args.g} if args.g is not None else {}
            if args.cd_alpha is not None:
                extra["CD_alpha"] = args.cd_alpha
            model = importers.from_avl_st(args.file, mass=args.mass, inertia={"Ixx": ixx, "Iyy": iyy, "Izz": izz, "Ixz": ixz},
                                          speed=args.speed, mach=args.mach, altitude=args.altitude, density=args.density,
                                          length_unit=args.length_unit, controls=controls, theta0=args.theta0,
                                          condition={"category": args.category} if args.category else None, **extra)
    for w in caught:
        if issubclass(w.category, importers.TrimWarning):
            sys.stderr.write(f"fbwhq import: warning: {w.message}\n")
    if args.output:
        save_model(model, args.output)
    if args.json:
        emit_json(model_to_dict(model))
    elif args.output:
        print(f"wrote {args.output} ({len(model.states)} states, inputs {list(model.inputs)})")
    else:
        import tomli_w

        sys.stdout.write(tomli_w.dumps(_clean(model_to_dict(model))))
    return 0


def _cmd_reproduce(args) -> int:
    from .seed.reproduce import reproduce, write

    rep = reproduce()
    written = write(rep, args.out) if args.out else []
    if args.json:
        emit_json(rep.to_dict())
        return 0
    s = rep.summary
    print(f"Campos & Marques 2021 recomputed: {s['cells']} cells, {s['agree']} agree, {s['disagree']} disagree")
    for t, v in s["by_table"].items():
        print(f"  Table {t:<3} {v['cells']:>4} cells  {v['agree']:>4} agree  {v['disagree']:>4} disagree")
    print("disagreements by reason: " + ", ".join(f"{k} {v}" for k, v in s["by_reason"].items()))
    print()
    print(f"{'table':<6}{'case':<8}{'column':<22}{'paper':>12}{'recomputed':>14}  reason: note")
    for c in rep.cells:
        if not c.agree:
            f = lambda x: "-" if x is None else (f"{x:.5g}" if isinstance(x, float) else str(x))  # noqa: E731
            print(f"{c.table:<6}{c.case:<8}{c.column:<22}{f(c.paper):>12}{f(c.recomputed):>14}  {c.reason}: {c.note}")
    print("\n".join(rep.sections_markdown()))  # Table 12 methods, Table 11 both ways, family level ranges
    for w in written:
        print(f"wrote {w}")
    return 0


def _cmd_report(args) -> int:
    from .model import list_cases
    from .report import build_report

    targets = list(args.targets)
    if args.all or args.seed:  # --all: every bundled model, as in 'fbwhq cases --all'; --seed: the seed's cases
        targets += [c["id"] for c in list_cases(None if args.all else "cases") if c["id"] not in targets]
    if not targets:
        raise _UsageError("fbwhq report: give TARGETS, --seed or --all (see 'fbwhq report --help')")
    from .report.campaign import use_cache

    with use_cache(args.cache):  # designs cached by their inputs (fbwhq.report.campaign)
        out = build_report(targets, args.out, spec=args.spec, design=args.design, quiet=args.quiet,
                           variant=args.variant, force=args.force, page_cache=True, workers=os.cpu_count() or 1,
                           robust=args.robust)
    print(f"wrote {out / 'index.html'}")
    return 0


def _cmd_cases(args) -> int:
    from .core.text import num, table
    from .model import list_cases

    rows = list_cases(None if args.all else "cases")
    if args.json:
        emit_json(rows)
        return 0
    body = []
    for r in rows:
        var = ", ".join(v + ("*" if v == r["default_variant"] else "") for v in r["variants"])
        body.append([r["id"], r["provenance"], num(r["speed"], "{:.1f}"), num(r["altitude"], "{:.0f}"),
                     num(r["mass"] and r["mass"] / 1000, "{:.0f}"), num(r["cg"], "{:.2f}"), r["category"] or "-",
                     var or "-", r["name"]])
    for line in table(["id", "provenance", "V [m/s]", "h [m]", "m [t]", "c.g.", "cat", "variants (default*)", "name"],
                      body, "<<>>>>><<"):
        print(line)
    if not args.all:
        print("(the seed study's cases; --all: every bundled model, the textbook aircraft too)")
    return 0


# ---------------------------------------------------------------- schedule / validate (fbwhq.schedule)

def _progress_bar(label: str, quiet: bool):
    """A progress bar on stderr (nothing when quiet): :func:`fbwhq._io.progress_bar`."""
    from ._io import progress_bar

    return progress_bar(label, quiet)


def _schedule_target(summaries: dict, min_level1: float) -> list[str]:
    """Reasons the schedule target (stable everywhere, Level 1 on >= min_level1) is not met."""
    out = []
    for fl, s in summaries.items():
        if s["fraction_stable"] < 1.0:
            w = s["worst"]
            out.append(f"flaps {fl}: stable at {s['fraction_stable']:.1%} of {s['n_points']} points (worst max Re "
                       f"{w['max_real']:.4g} 1/s)")
        if s["fraction_level"]["1"] < min_level1:
            out.append(f"flaps {fl}: Level 1 at {s['fraction_level']['1']:.1%} < {min_level1:.0%}")
    return out


def _cmd_schedule(args) -> int:
    from .schedule import design_cases, design_envelope_schedule
    from .schedule.envelope import parse_grid
    from .schedule.surface import EnvelopeSchedule

    if not design_cases(args.design):
        raise _UsageError(f"fbwhq schedule: DESIGN {args.design!r}: expected a design with bundled cases "
                          "(bwb1, bwb2; see 'fbwhq cases')")
    grid = parse_grid(args.grid)  # bad SPEC -> exit 2 before any work
    try:
        q_text, m_text = args.nodes.lower().split("x")
        n_qbar, n_mach = int(q_text), (None if m_text == "cases" else int(m_text))
        if n_qbar < 1 or (n_mach is not None and n_mach < 1):
            raise ValueError
    except ValueError as err:
        raise _UsageError(f"fbwhq schedule: --nodes {args.nodes!r}: expected QxM, Q a positive integer and M a "
                          "positive integer or 'cases' (e.g. 5xcases, 4x3)") from err
    if args.rounds < 0:
        raise _UsageError(f"fbwhq schedule: --rounds {args.rounds}: expected 0 or more")
    flaps = args.flaps or sorted({c["point"].flaps for c in design_cases(args.design)})
    tables, vals, hist = {}, {}, []
    for fl in flaps:
        if not design_cases(args.design, fl):
            raise _UsageError(f"fbwhq schedule: --flaps {fl!r}: expected one of "
                              f"{sorted({c['point'].flaps for c in design_cases(args.design)})}")
        sch, v = design_envelope_schedule(args.design, fl, grid, rounds=args.rounds, n_qbar=n_qbar, n_mach=n_mach,
                                          good_enough=args.min_level1,
                                          progress=_progress_bar(f"{args.design} flaps {fl}", args.quiet))
        tables.update(sch.tables)
        vals.update(v)
        hist += list(sch.history)
    summaries = {fl: v.summary() for fl, v in vals.items()}
    out = EnvelopeSchedule(args.design, tables, history=tuple(hist), validation=summaries).save(args.out)
    if args.json:
        emit_json({"schedule": str(out), "design": args.design, "by_flaps": summaries, "history": hist})
    else:
        for fl, s in summaries.items():
            fr = s["fraction_level"]
            print(f"{args.design} flaps {fl}: {s['n_points']} points, stable {s['fraction_stable']:.1%}, Level 1 "
                  f"{fr['1']:.1%}, 2 {fr['2']:.1%}, 3 {fr['3']:.1%}, 4 {fr['4']:.1%}")
        print(f"wrote {out}")
    reasons = _schedule_target(summaries, args.min_level1)
    if reasons:
        sys.stderr.write("fbwhq schedule: target not met: " + "; ".join(reasons) + "\n")
        return 1
    return 0


def _cmd_validate(args) -> int:
    from .schedule import load, merge_validations
    from .schedule.envelope import grid_points, parse_grid

    sch = load(args.schedule)
    grid = parse_grid(args.grid)
    flaps = args.flaps or list(sch.tables)
    for fl in flaps:
        sch.table(fl)  # unknown flap setting -> FbwhqError naming the ones covered
    vals = {}
    for fl in flaps:
        pts = grid_points(sch.design, fl, grid)
        vals[fl] = sch.validate(pts, progress=_progress_bar(f"validate flaps {fl}", args.quiet))
    allv = merge_validations(list(vals.values()))
    doc = {"schedule": str(args.schedule), "design": sch.design, **allv.to_dict(),
           "by_flaps": {fl: v.summary() for fl, v in vals.items()},
           "level_encoding": "1..3; 4 = worse than Level 3; null = not graded (reason given)"}
    if args.json:
        emit_json(doc)
    else:
        fr = doc["fraction_level"]
        print(f"{sch.design}: {doc['n_points']} points, stable {doc['fraction_stable']:.1%}, Level 1 {fr['1']:.1%}, "
              f"2 {fr['2']:.1%}, 3 {fr['3']:.1%}, 4 {fr['4']:.1%}")
        w = doc["worst"]
        c = w["condition"]
        print(f"worst: flaps {c['flaps']} V {c['speed']:.1f} m/s h {c['altitude']:.0f} m m {c['mass'] / 1e3:.0f} t "
              f"cg {c['cg']:.3f}: level {w['worst_level']}, max Re {w['max_real']:.4g} 1/s")
    reasons = _schedule_target(doc["by_flaps"], args.min_level1)
    if reasons:
        sys.stderr.write("fbwhq validate: target not met: " + "; ".join(reasons) + "\n")
        return 1
    return 0


def _add_schedule_commands(sub) -> None:
    grid_help = ("validation grid: NAME=LO:HI:N | NAME=V1/V2/... | NAME=V, comma-separated, NAME in altitude, mass, "
                 "cg and one of speed, cas, mach, qbar, cl; limits mach_max=M, mach_min=M (docs/schedule.md); "
                 "default: the flap setting's envelope")
    s = sub.add_parser("schedule", help="design a gain schedule over the envelope and validate it",
                       description="design a gain schedule per flap setting over the envelope of a design "
                                   "(nodes in qbar x Mach, refined where the validation grid fails); exit 0 when "
                                   "stable everywhere and Level 1 on at least --min-level1, else 1")
    s.add_argument("design", metavar="DESIGN", help="design id (bwb1, bwb2)")
    s.add_argument("--flaps", action="append", metavar="F", help="flap setting (repeatable; default: every one of "
                                                                  "the bundled cases)")
    s.add_argument("--grid", metavar="SPEC", help=grid_help)
    s.add_argument("--rounds", type=int, default=6, help="refinement rounds (default 6)")
    s.add_argument("--nodes", default="5xcases", metavar="QxM",
                   help="initial node grid: Q dynamic pressures x M Mach numbers over the grid's range, M 'cases': "
                        "the cases' Mach numbers and the grid's ends (default 5xcases)")
    s.add_argument("--min-level1", dest="min_level1", type=float, default=0.95,
                   help="fraction of the grid at Level 1 for exit 0 (default 0.95)")
    s.add_argument("--out", required=True, metavar="FILE", help="schedule file to write (TOML, atomically)")
    s.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_schedule)
    s = sub.add_parser("validate", help="check a schedule file on a validation grid",
                       description="closed-loop levels and largest real part at every grid point of a schedule "
                                   "file; exit 0 when stable everywhere and Level 1 on at least --min-level1")
    s.add_argument("schedule", metavar="SCHEDULE", help="schedule file (fbwhq schedule --out)")
    s.add_argument("--flaps", action="append", metavar="F", help="flap setting (repeatable; default: all in the file)")
    s.add_argument("--grid", metavar="SPEC", help=grid_help)
    s.add_argument("--min-level1", dest="min_level1", type=float, default=0.95,
                   help="fraction of the grid at Level 1 for exit 0 (default 0.95)")
    s.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_validate)
# ---------------------------------------------------------------- end of schedule / validate block


# ------------------------------------------------------------------ loes (helper "loes": one block)
_LOES_DEFAULT_FORM = {"q": "pitch", "theta": "pitch", "nz": "nz", "p": "roll", "phi": "roll",
                      "beta": "dutch_roll", "v": "dutch_roll", "r": "dutch_roll"}


def _cmd_loes(args) -> int:
    from . import loes
    from .model import load_model

    m = load_model(args.target, variant=args.variant)
    speed = m.condition.speed
    cp = m.extra.get("command_path")  # a design file with a command path: pilot inputs (issue 12, cmdpath)
    if cp and args.input in cp.get("inputs", ()):
        m = m.replace(A=cp["A"], B=cp["B"], states=tuple(cp["states"]), inputs=tuple(cp["inputs"]))
    chan = loes.model_channel(m.A, m.B, m.states, m.inputs, speed, args.input, args.output)
    form = args.form or _LOES_DEFAULT_FORM.get(args.output)
    if form is None:
        raise loes.LoesError(f"no default form for output {args.output!r}; give --form pitch|nz|roll|dutch_roll")
    fixed = {"tau": 0.0} if args.no_delay else None
    w_min, w_max = args.range if args.range else (loes.W_MIN, loes.W_MAX)
    fit = loes.fit_loes(chan, form, spiral=args.spiral, zero=(args.output == "r") if form == "dutch_roll" else None,
                        phugoid=args.phugoid, delay=args.delay, fixed=fixed, n_points=args.points,
                        w_min=w_min, w_max=w_max)
    doc = {"target": args.target, "model": m.id, "input": args.input, "output": args.output,
           "delay_added": args.delay, "fit": fit.to_dict()}
    if form == "pitch":
        if "theta" in m.states:
            bw = loes.pitch_bandwidth(loes.model_channel(m.A, m.B, m.states, m.inputs, speed, args.input, "theta"),
                                      delay=args.delay)
        else:
            bw = loes.pitch_bandwidth(chan, rate=True, delay=args.delay)
        doc["bandwidth_theta"] = bw.to_dict()
        try:
            doc["dropback_loes"] = loes.dropback_from_loes(fit).to_dict()
        except loes.LoesError as err:
            doc["dropback_loes"] = None
            doc["dropback_reason"] = str(err)
        if speed:
            doc["cap_e"] = loes.LOES_QUANTITIES[[q["name"] for q in loes.LOES_QUANTITIES].index("cap_e")][
                "function"](fit, speed)
    if args.plot:
        _loes_plot(fit, args.plot, f"{m.id}: {args.output}/{args.input} ({form})")
        doc["plot"] = args.plot
    if args.json:
        emit_json(doc)
    else:
        print(f"{m.id}: {args.output}/{args.input}, form {fit.form}: {fit.formula}")
        for k, v in fit.params.items():
            print(f"  {k:<14} {v: .6g}")
        print(f"  mismatch       {fit.mismatch:.4g}  ({fit.omega[0]:g}..{fit.omega[-1]:g} rad/s, "
              f"{fit.omega.size} points, phase weight {fit.phase_weight})")
        print(f"  {fit.verdict}")
        if "bandwidth_theta" in doc:
            bw = doc["bandwidth_theta"]
            print(f"  theta bandwidth {bw['omega_bw']} rad/s (gain {bw['omega_bw_gain']}, phase "
                  f"{bw['omega_bw_phase']}), omega_180 {bw['omega_180']}, tau_p {bw['tau_p']} s")
            for r in bw["reasons"]:
                print(f"    note: {r}")
        if doc.get("dropback_loes"):
            d = doc["dropback_loes"]
            print(f"  dropback (LOES) DB/q_ss {d['dropback_ratio']:.4g} s, q_peak/q_ss {d['q_peak_ratio']:.4g}")
        if args.plot:
            print(f"  plot: {args.plot}")
    return 0


def _loes_plot(fit, path, title):
    import os
    import tempfile

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chans = list(fit.hos)
    fig, axes = plt.subplots(2, len(chans), figsize=(6.5 * len(chans), 6), squeeze=False, sharex=True)
    for j, ch in enumerate(chans):
        w, gh, ph, gl, pl = fit.bode(ch)
        axes[0, j].semilogx(w, gh, "k-", label="high order")
        axes[0, j].semilogx(w, gl, "r--", label="LOES")
        axes[1, j].semilogx(w, ph, "k-")
        axes[1, j].semilogx(w, pl, "r--")
        axes[0, j].set_ylabel("gain [dB]")
        axes[1, j].set_ylabel("phase [deg]")
        axes[1, j].set_xlabel("omega [rad/s]")
        axes[0, j].set_title(f"{title} [{ch}], mismatch {fit.mismatch_channels[ch]:.3g}")
        axes[0, j].legend()
        for a in axes[:, j]:
            a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    d = os.path.dirname(os.path.abspath(path))
    ext = os.path.splitext(path)[1] or ".png"
    fd, tmp = tempfile.mkstemp(dir=d, suffix=ext)
    os.close(fd)
    try:
        fig.savefig(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)


def _umask():
    import os
    u = os.umask(0)
    os.umask(u)
    return u


def _add_loes_parser(sub):
    s = sub.add_parser("loes", help="equivalent low-order system fit of one input -> output response",
                       description="fit a MIL-STD-1797A equivalent low-order system (pitch, nz, roll, Dutch roll) "
                                   "to one input -> output frequency response of a model or design file")
    s.add_argument("target", metavar="TARGET", help="bundled case id or model/design file")
    s.add_argument("--input", required=True, help="input name (e.g. elevon_sym)")
    s.add_argument("--output", required=True, help="a state (q, theta, p, r, ...) or alpha, beta, nz")
    s.add_argument("--form", choices=["pitch", "nz", "roll", "dutch_roll"], default=None,
                   help="low-order form (default from the output: q->pitch, nz->nz, p->roll, beta/r->dutch_roll)")
    s.add_argument("--spiral", action="store_true", help="roll: include the spiral pole")
    s.add_argument("--phugoid", action="store_true", help="pitch: include the phugoid pair and 1/T_theta1")
    s.add_argument("--no-delay", dest="no_delay", action="store_true", help="hold the equivalent delay at 0")
    s.add_argument("--delay", type=float, default=0.0, metavar="S", help="extra pure delay added to the response [s]")
    s.add_argument("--points", type=int, default=60, help="log-spaced fit points over 0.1..10 rad/s (default 60)")
    s.add_argument("--range", nargs=2, type=float, metavar=("WMIN", "WMAX"),
                   help="fit range [rad/s] instead of the standard 0.1..10 (diagnostics only)")
    s.add_argument("--variant", default=None, help="model variant (published | corrected)")
    s.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    s.add_argument("--plot", metavar="FILE", help="write the Bode fit plot (PNG/SVG/PDF by extension)")
    s.set_defaults(func=_cmd_loes)
    return s
# ------------------------------------------------------------------ end of loes block


def build_parser() -> argparse.ArgumentParser:
    from ._version import __version__

    p = _Parser(prog="fbwhq", description="Fly-by-wire stability augmentation against handling-qualities criteria.")
    p.add_argument("--version", action="version", version=f"fbwhq {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")

    def target_cmd(name, help_, func):
        s = sub.add_parser(name, help=help_, description=help_)
        s.add_argument("target", metavar="TARGET", help="bundled case id (see 'fbwhq cases') or model-file path")
        s.add_argument("--variant", default=None,
                       help="model variant: published (as printed) or corrected (physics); default: corrected where it exists")
        s.add_argument("--json", action="store_true", help="print one JSON document on stdout")
        s.set_defaults(func=func)
        return s

    target_cmd("analyse", "open-loop modal analysis: named modes, coupling, consistency, sensitivity", _cmd_analyse)
    s = target_cmd("grade", "handling-qualities levels of every mode (MIL-F-8785C by default)", _cmd_grade)
    s.add_argument("--spec", default="mil-f-8785c", help="criteria spec: bundled name or path (default mil-f-8785c)")
    s.add_argument("--class", dest="aircraft_class", default=None, choices=["I", "II-L", "II-C", "III", "IV"],
                   help="aircraft class (default: the model's, else III)")
    s.add_argument("--category", default=None, choices=["A", "B", "C"],
                   help="flight-phase category (default: from the model's flight phase)")
    s = sub.add_parser("manoeuvre", help="manoeuvre points of a pair of models at two c.g. positions",
                       description="manoeuvre points of a pair of models at two c.g. positions")
    s.add_argument("case_a", metavar="CASE_A")
    s.add_argument("case_b", metavar="CASE_B")
    s.add_argument("--method", choices=["paper", "exact"], default="exact",
                   help="paper: the seed's linear interpolation (Eqs. 45-47); exact: root-finding on A(x)")
    s.add_argument("--variant", default=None, help="model variant (published | corrected)")
    s.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    s.add_argument("--any-pair", dest="any_pair", action="store_true",
                   help="compute even when the two models differ in more than the c.g. (warned about)")
    s.set_defaults(func=_cmd_manoeuvre)
    s = target_cmd("design", "stability augmentation meeting a level, re-graded with the same criteria", _cmd_design)
    s.add_argument("--target", dest="target_level", default="level1", choices=["level1", "level2"],
                   help="level every mode and the CAP must reach (default level1)")
    from .synthesis.registry import single_point_methods  # the registry only: no back end is imported

    s.add_argument("--method", default="auto", choices=["auto", *single_point_methods()],
                   help="synthesis method (auto: structured first, then place, lqr, lmi)")
    s.add_argument("--spec", default="mil-f-8785c", help="criteria spec: bundled name or path (default mil-f-8785c)")
    s.add_argument("--class", dest="aircraft_class", default=None, choices=["I", "II-L", "II-C", "III", "IV"],
                   help="aircraft class (default: the model's, else III)")
    s.add_argument("--category", default=None, choices=["A", "B", "C"],
                   help="flight-phase category (default: from the model's flight phase)")
    s.add_argument("--margin", type=_finite, default=0.2, metavar="FRACTION",
                   help="how far inside each level boundary synthesis aims, as a fraction of each bound (default 0.2)")
    s.add_argument("--out", metavar="FILE", help="write the design file (TOML; fbwhq analyse/grade accept it)")
    s.add_argument("--no-gate", dest="no_gate", action="store_true",
                   help="research only: do not require the acceptance gate (it is still reported); target_met is "
                        "then false with the reason 'gate not applied'")
    s.add_argument("--robust", dest="robust", action="store_true", default=True,
                   help="(default) after the nominal design, try LQR, structured SAS with other washouts and one "
                        "structured gain set for the nominal + perturbed vertex models (multi-point); keep the one "
                        "passing the gate that keeps the target on most design samples of the +/-20 %% uncertainty "
                        "model; robustness reported on fresh samples")
    s.add_argument("--family", action="store_true",
                   help="reconstructed seed cases: also close the designed loop on every member of the case's matrix "
                        "family (matrices consistent with the paper's Table 7) and count where the target is kept")
    s.add_argument("--no-robust", dest="robust", action="store_false",
                   help="nominal design only (faster; the robustness is still reported)")
    s.add_argument("--samples", type=_sample_count, default=None, metavar="N",
                   help="Monte Carlo samples of the robustness check (default 200)")
    s = sub.add_parser("import", help="build a model file from dimensionless derivatives or an AVL .st file",
                       description="build a model file from dimensionless derivatives (TOML, docs/importers.md) or "
                                   "an AVL stability-derivative file (.st)")
    s.add_argument("kind", choices=["derivatives", "avl"])
    s.add_argument("file", metavar="FILE")
    s.add_argument("-o", "--output", metavar="OUT.toml", help="write the model file here (atomically)")
    s.add_argument("--json", action="store_true", help="print the model as one JSON document")
    s.add_argument("--mass", type=_positive_in(1e7, "a mass [kg]"), help="avl: mass [kg]")
    s.add_argument("--inertia", help="avl: IXX,IYY,IZZ,IXZ about the c.g., body axes [kg m^2]")
    s.add_argument("--speed", type=_in_range(1.0, 1e4, "a true airspeed [m/s]"), help="avl: true airspeed [m/s]")
    s.add_argument("--mach", type=_positive_in(30.0, "a Mach number"), help="avl: Mach number (with --altitude)")
    s.add_argument("--altitude", type=_in_range(-1000.0, 1e5, "an altitude [m]"), help="avl: altitude [m] (ISA)")
    s.add_argument("--density", type=_positive_in(10.0, "an air density [kg/m^3]"), help="avl: air density [kg/m^3] (overrides ISA)")
    s.add_argument("--length-unit", dest="length_unit", type=_positive_in(1e3, "metres per length unit"), default=1.0, help="avl: metres per AVL length unit")
    s.add_argument("--control", action="append", metavar="NAME=AVLNAME", help="avl: input name for an AVL control")
    s.add_argument("--theta0", type=_in_range(-math.pi / 2, math.pi / 2, "a pitch attitude [rad]"), help="avl: trim pitch attitude [rad]")
    s.add_argument("--category", choices=["A", "B", "C"], default=None,
                   help="flight-phase category written into the condition (MIL-F-8785C)")
    s.add_argument("--g", type=_positive_in(100.0, "a gravitational acceleration [m/s^2]"), default=None, help="avl: gravitational acceleration [m/s^2] (default 9.80665)")
    s.add_argument("--cd-alpha", dest="cd_alpha", type=_finite, default=None,
                   help="avl: dCD/dalpha [1/rad] when the file has no CDa (default: 2 CL CLa/(pi AR e))")
    s.set_defaults(func=_cmd_import)
    s = sub.add_parser("reproduce", help="recompute the seed paper's tables cell by cell, with the errata",
                       description="recompute the seed paper's tables cell by cell, with the errata")
    s.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    s.add_argument("--out", metavar="DIR", help="also write reproduce.json and reproduce.md into DIR")
    s.set_defaults(func=_cmd_reproduce)
    s = sub.add_parser("report", help="HTML + Markdown report of cases (analysis, levels, plots, designs)",
                       description="self-contained HTML report (index + one page per case) with Markdown beside it")
    s.add_argument("targets", metavar="TARGETS", nargs="*", help="case ids or model files")
    s.add_argument("--all", action="store_true",
                   help="every bundled model: the seed's cases and the textbook aircraft (as 'fbwhq cases --all')")
    s.add_argument("--seed", action="store_true", help="the seed study's cases only (as 'fbwhq cases')")
    s.add_argument("--design", action="store_true", help="also design the augmentation of each case")
    s.add_argument("--no-robust", dest="robust", action="store_false", default=True,
                   help="with --design: the nominal designs (as 'fbwhq design CASE --no-robust'); default: the "
                        "robust designs 'fbwhq design CASE' gives")
    s.add_argument("--spec", default="mil-f-8785c", help="criteria spec: bundled name or path")
    s.add_argument("--variant", default=None, help="model variant (published | corrected)")
    s.add_argument("--out", required=True, metavar="DIR", help="output folder (replaced only when complete, and only if it is empty or holds nothing but an "
                        "earlier report: see its .fbwhq-report.json)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument("--force", action="store_true",
                   help="write into a folder holding files fbwhq did not write (they are kept; without "
                        "--force such a folder is refused)")
    s.add_argument("--cache", metavar="DIR", default=None,
                   help="design cache folder (default $FBWHQ_CACHE_DIR, else $XDG_CACHE_HOME/fbwhq/designs)")
    s.set_defaults(func=_cmd_report)
    s = sub.add_parser("cases", help="list the bundled cases", description="list the bundled cases")
    s.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    s.add_argument("--all", action="store_true",
                   help="every bundled model: also the textbook aircraft (as 'fbwhq report --all')")
    s.set_defaults(func=_cmd_cases)
    _add_schedule_commands(sub)
    _add_loes_parser(sub)
    return p


def _validate(args) -> None:
    """Options checked before any work starts (the library checks the files' contents)."""
    cmd = args.command
    v = getattr(args, "variant", None)
    if v is not None and (not v.strip() or len(v) > 100):
        raise _UsageError(f"fbwhq {cmd}: --variant {short(v, 40)}: expected a variant name such as published "
                          "or corrected")
    if cmd == "import":
        if args.speed is not None and args.mach is not None:
            raise _UsageError("fbwhq import: give --speed or --mach (with --altitude), not both")
        for c in args.control or []:
            name, eq, avl = c.partition("=")
            if not eq or not name.strip() or not avl.strip():
                raise _UsageError(f"fbwhq import: --control {short(c, 40)}: expected NAME=AVLNAME "
                                  "(e.g. --control elevator=elevator)")
        if args.inertia is not None:
            parts = args.inertia.split(",")
            try:
                vals = [float(x) for x in parts]
            except ValueError:
                vals = []
            if len(vals) != 4 or not all(math.isfinite(x) for x in vals) or not all(x > 0 for x in vals[:3]):
                raise _UsageError(f"fbwhq import: --inertia {short(args.inertia, 60)}: expected four finite numbers "
                                  "IXX,IYY,IZZ,IXZ [kg m^2] with IXX, IYY, IZZ > 0")
        if args.output is not None:
            check_write_path(args.output, what="model file (-o)")
    elif cmd == "design" and args.out is not None:
        check_write_path(args.out, what="design file (--out)")
    elif cmd == "reproduce" and args.out is not None:
        check_out_dir(args.out, what="output folder of reproduce.json and reproduce.md (--out)")
    elif cmd == "report":
        check_out_dir(args.out, what="report folder (--out)")


#: fd 2 saved while it is muted after a signal (see :func:`_mute_c_stderr`).
_SAVED_STDERR_FD = None


def _mute_c_stderr() -> None:
    """After Ctrl-C or SIGTERM, point fd 2 at /dev/null until the one line is written: an exception
    raised inside a compiled call-back (scipy's ordered Schur, f2py) otherwise makes f2py print
    "capi_return is NULL / Call-back ... failed" on stderr before the exception reaches :func:`main`."""
    global _SAVED_STDERR_FD
    if _SAVED_STDERR_FD is not None:
        return
    try:
        sys.stderr.flush()
        saved = os.dup(2)
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 2)
        os.close(null)
        _SAVED_STDERR_FD = saved
    except (OSError, ValueError, AttributeError):
        _SAVED_STDERR_FD = None


def _unmute_c_stderr() -> None:
    global _SAVED_STDERR_FD
    if _SAVED_STDERR_FD is None:
        return
    try:
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):
        pass
    try:
        os.dup2(_SAVED_STDERR_FD, 2)
        os.close(_SAVED_STDERR_FD)
    except OSError:
        pass
    _SAVED_STDERR_FD = None


def _on_sigint(signum, frame):
    _mute_c_stderr()
    raise KeyboardInterrupt


def _on_sigterm(signum, frame):
    _mute_c_stderr()
    raise _Terminated()


def _emit_warnings(caught) -> None:
    """Each distinct warning once, with its count; at most :data:`MAX_WARNING_LINES` lines."""
    counts: dict[str, int] = {}
    for w in caught:
        text = str(w.message)
        text = text if len(text) <= 300 else text[:280] + f"...({len(text)} chars)"
        key = f"{w.category.__name__}: {' '.join(text.split())}"
        counts[key] = counts.get(key, 0) + 1
    lines = [f"fbwhq: warning: {k}" + (f" ({n} times)" if n > 1 else "") for k, n in counts.items()]
    if len(lines) > MAX_WARNING_LINES:
        rest = sum(list(counts.values())[MAX_WARNING_LINES - 1:])
        lines = lines[:MAX_WARNING_LINES - 1] + [f"fbwhq: warning: ... and {rest} more warning(s) "
                                                 "(python -W always for all of them)"]
    for line in lines:
        sys.stderr.write(_printable(line) + "\n")


def _quiet_stdout() -> None:
    """After a failed write to stdout (full disk, closed pipe): point it at /dev/null so that the
    interpreter's final flush does not print a second error."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError, AttributeError):
        pass


def main(argv=None) -> int:
    """Run one command; returns the exit status (see the module docstring)."""
    try:
        from ._startup import restore_interrupt

        restore_interrupt()  # from here on Ctrl-C is a KeyboardInterrupt, handled below (exit 130)
        for stream in (sys.stdout, sys.stderr):  # a non-ASCII name under PYTHONIOENCODING=ascii: no crash
            try:
                stream.reconfigure(errors="backslashreplace")
            except (AttributeError, ValueError):
                pass
        old_term = old_int = None
        try:
            old_term = signal.signal(signal.SIGTERM, _on_sigterm)
            old_int = signal.signal(signal.SIGINT, _on_sigint)
        except (ValueError, OSError):  # not the main thread
            old_term = old_int = None
        try:
            return _main(argv)
        finally:
            for sig, old in ((signal.SIGTERM, old_term), (signal.SIGINT, old_int)):
                if old is not None:
                    try:
                        signal.signal(sig, old)
                    except (ValueError, OSError, TypeError):
                        pass
    except KeyboardInterrupt:
        return _signal_exit("fbwhq: interrupted", 130)
    except _Terminated:
        return _signal_exit("fbwhq: terminated", 143)
    finally:
        _unmute_c_stderr()


def _signal_exit(line: str, code: int) -> int:
    """The end of an interrupted run: no further signal replaces ``code``, stderr back, one line."""
    _ignore_further_signals()
    _unmute_c_stderr()
    _error_line(line)
    return code


def _ignore_further_signals() -> None:
    """After the one line for an interrupt, a second Ctrl-C or SIGTERM while the interpreter shuts
    down must not turn exit 130/143 into death by signal."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            signal.signal(sig, signal.SIG_IGN)
        except (ValueError, OSError):  # not the main thread
            pass


def _printable(msg: str) -> str:
    """One line, no control characters: newlines become spaces, other control and line-separator
    characters (ESC, NEL, U+2028, ...) their escapes, so a name in a file cannot break or colour
    the line."""
    msg = " ".join(str(msg).split("\n"))
    if msg.isprintable():
        return msg
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in msg)


def _error_line(msg: str) -> None:
    msg = _printable(msg)
    if len(msg) > 2000:
        msg = msg[:1980] + f"...({len(msg)} chars)"
    try:
        sys.stderr.write((msg if msg.startswith("fbwhq") else f"fbwhq: error: {msg}") + "\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass


def _main(argv) -> int:
    args = None
    caught: list = []
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help(sys.stderr)
            return 2
        _validate(args)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")   # every warning recorded, then printed collapsed
            try:
                rc = int(args.func(args))
            except FbwhqError as err:
                raise _with_flags(err, args) from err
        sys.stdout.flush()
        _emit_warnings(caught)
        return rc
    except (_UsageError, FbwhqError) as err:
        _error_line(str(err))
        return 2
    except BrokenPipeError:
        _quiet_stdout()
        return 0
    except KeyboardInterrupt:
        return _signal_exit("fbwhq: interrupted", 130)
    except _Terminated:
        return _signal_exit("fbwhq: terminated", 143)
    except OSError as err:  # ENOSPC on stdout or a file, permission denied, ...
        if err.errno == 28 or getattr(err, "filename", None) is None:
            _quiet_stdout()
        _error_line(f"fbwhq: error: {os_error_message(err)}")
        return 2
    except (RecursionError, OverflowError, MemoryError) as err:
        _error_line(f"fbwhq: error: input too large or too deeply nested ({type(err).__name__}: "
                    f"{short(str(err), 200)})")
        return 2
    except Exception as err:  # noqa: BLE001  (a bug: one line, never a traceback for the user)
        if os.environ.get("FBWHQ_DEBUG"):
            raise
        _error_line(f"fbwhq: internal error: {type(err).__name__}: {short(str(err), 300)} "
                    "(a bug; FBWHQ_DEBUG=1 shows the traceback)")
        return 3


if __name__ == "__main__":
    sys.exit(main())
