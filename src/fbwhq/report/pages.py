"""Page content of a report: blocks (:mod:`fbwhq.report.render`) from the result objects of one
case (model, analysis, assessment, manoeuvre points, design). Nothing is computed or drawn here."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .render import Block, Cell

from ..core.constants import GRADED as _GRADED  # noqa: E402  (modes graded, in report order)
_MODE_LABEL = {
    "phugoid": "phugoid", "short_period": "short period", "cap": "CAP", "dutch_roll": "Dutch roll",
    "roll": "roll", "spiral": "spiral", "roll_spiral": "roll-spiral",
}
_COND_UNITS = {
    "speed": ("true airspeed V", "m/s"), "altitude": ("altitude h", "m"), "mass": ("mass m", "kg"),
    "cg": ("c.g. position", "fraction of m.a.c."), "theta0": ("trim pitch attitude θ0", "rad"),
    "mach": ("Mach number", "-"), "density": ("air density ρ", "kg/m³"),
    "dynamic_pressure": ("dynamic pressure q̄", "Pa"), "category": ("flight-phase category", ""),
    "aircraft_class": ("aircraft class", ""), "flight_phase": ("flight phase", ""), "name": ("condition", ""),
    "source": ("source", ""),
}


# --------------------------------------------------------------------------- formatting

def _num(x, fmt: str = "{:.4g}") -> str:
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    x = float(x)
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "∞" if x > 0 else "-∞"
    s = fmt.format(x)
    return "0" if s in ("-0", "-0.0") else s


def _ncell(x, fmt: str = "{:.4g}", cls: str = "num") -> Cell:
    return Cell(_num(x, fmt), cls)


def _eig_text(eigs) -> str:
    eigs = np.asarray(eigs, dtype=complex)
    if eigs.size == 2 and abs(eigs[0].imag) > 0:
        z = eigs[0]
        return f"{_num(z.real, '{:.5g}')} ± {_num(abs(z.imag), '{:.5g}')}i"
    return " / ".join(_num(z.real, "{:.5g}") for z in eigs)


def _level_cell(level, graded: bool = True) -> Cell:
    if not graded or level is None:  # None: not graded (fbwhq.core.constants)
        return Cell("-")
    if level == 4:  # worse than Level 3
        return Cell("worse than 3", "L4")
    return Cell(str(level), f"L{level}")


def _bound_text(c: dict | None) -> str:
    if not c:
        return "-"
    parts = []
    q = c.get("quantity", "")
    unit = c.get("unit", "")
    unit = "" if unit in ("1", "", None) else f" {unit}"
    if c.get("min") is not None:
        parts.append(f"{q} {'>' if c.get('strict') else '≥'} {_num(c['min'])}{unit}")
    if c.get("max") is not None:
        parts.append(f"{q} {'<' if c.get('strict') else '≤'} {_num(c['max'])}{unit}")
    return f"Level {c.get('level')}: " + " and ".join(parts)


def _matrix_table(M, rows: Sequence[str], cols: Sequence[str], caption: str, fmt: str = "{:.5g}") -> Block:
    M = np.atleast_2d(np.asarray(M, dtype=float))
    rows = list(rows) if len(rows) == M.shape[0] else [str(i) for i in range(M.shape[0])]
    cols = list(cols) if len(cols) == M.shape[1] else [str(j) for j in range(M.shape[1])]
    return Block("table", caption, head=[""] + cols,
                 rows=[[Cell(r)] + [_ncell(v, fmt) for v in M[i]] for i, r in enumerate(rows)])


# --------------------------------------------------------------------------- per case

@dataclass
class _Case:
    target: str
    slug: str
    model: Any
    analysis: Any
    assessment: Any = None
    grade_error: str = ""
    partner: Any = None                # partner LinearModel
    points: list = field(default_factory=list)
    cg_image: str = ""
    partner_href: str = ""             # the partner's page, when it is in the same report
    design: dict | None = None
    design_note: str = ""
    design_lines: list = field(default_factory=list)
    equivalent_images: dict = field(default_factory=dict)   # issue 12: LOES / bandwidth figures (build.py)


def _design_blocks(c: _Case) -> list[Block]:
    out = [Block("h2", "Stability augmentation (design)")]
    if c.design is None:
        out.append(Block("p", c.design_note or "design not available in this version"))
        return out
    d = c.design
    met = "met" if d.get("target_met") else "NOT met"
    rd = (d.get("robustness") or {}).get("robust_design")
    how = "" if rd else " --no-robust"
    kind = (f"robust design: candidates judged on {rd.get('design_samples')} design samples, kept {rd.get('kept')}"
            if rd else "nominal design: no robust candidates tried")
    out.append(Block("p", f"fbwhq design {c.model.id} --target {d.get('target', 'level1')}{how}: method {d.get('method')}, "
                          f"target {met} ({d.get('spec')}, class {d.get('class')}, category {d.get('category')}; {kind})."))
    gain = d.get("gain")
    if gain is not None:
        K = np.atleast_2d(np.asarray(gain, dtype=float))
        out.append(_matrix_table(K, list(c.model.inputs), list(c.model.states), "Gain K (u = -K x) [SI]"))
    if d.get("gains_by_name"):
        arch = d.get("architecture") or {}
        out.append(Block("p", "Architecture: " + str(arch.get("description", ""))))
        sig = {g[0]: (g[1], g[2]) for g in arch.get("gains", [])}
        out.append(Block("table", "Structured gains (delta_c = -sum K_i y_i)", head=["gain", "signal", "input", "value"],
                         rows=[[k, sig.get(k, ("", ""))[0], sig.get(k, ("", ""))[1], _ncell(v)]
                               for k, v in d["gains_by_name"].items()]))
    ol = (d.get("open_loop") or {}).get("levels") or {}
    cl = (d.get("closed_loop") or {}).get("levels") or {}
    if ol or cl:
        modes = [m for m in _GRADED if m in ol or m in cl] + sorted((set(ol) | set(cl)) - set(_GRADED))
        out.append(Block("table", "Levels, open and closed loop", head=["mode", "open loop", "closed loop"],
                         rows=[[_MODE_LABEL.get(m, m), _level_cell(ol.get(m), m in ol), _level_cell(cl.get(m), m in cl)]
                               for m in modes]))
    loops = (d.get("margins") or {}).get("loops") or {}
    if loops:
        rows = [[k, Cell("inf", "num") if v.get("gain_margin_dB") is None else _ncell(v.get("gain_margin_dB")),
                 Cell("inf", "num") if v.get("phase_margin_deg") is None else _ncell(v.get("phase_margin_deg")),
                 _ncell(v.get("disk_margin"))] for k, v in loops.items()]
        out.append(Block("table", "Loop-at-a-time margins at the actuator inputs (other loops closed)",
                         head=["input", "gain margin [dB]", "phase margin [deg]", "disk margin [-]"], rows=rows))
    rob = d.get("robustness") or {}
    if rob:
        out.append(Block("p", f"Robustness: {rob.get('fraction_meeting_target', 0):.0%} of {rob.get('samples')} models "
                              f"with the aerodynamic derivatives perturbed by ±{rob.get('perturbation', 0):.0%} "
                              f"(seed {rob.get('seed')}) keep the target."))
    mp = d.get("manoeuvre_points") or {}
    if mp.get("pair"):
        from ..manoeuvre import describe_cg_range

        grid = mp.get("cg_grid") or {}
        rng_text = describe_cg_range(mp.get("target_cg_range"), mp.get("target_cg_range_contiguous"), mp["cg"],
                                     (grid["from"], grid["to"]) if "from" in grid and "to" in grid else None)
        out.append(Block("p", f"c.g. pair {mp['pair'][0]}/{mp['pair'][1]}, gains held fixed: the target holds for c.g. "
                              + rng_text))
    if d.get("A_cl") is not None:
        st = list(d.get("A_cl_states") or c.model.states)
        out.append(Block("details", "Closed-loop matrix A_cl",
                         children=[_matrix_table(d["A_cl"], st, st, "A_cl [SI]")]))
    out += equivalent_section(d, getattr(c, "equivalent_images", None))  # issue 12: LOES, bandwidth, tau_e, steps
    for kind, val in c.design_lines:
        if kind == "splane":
            out.append(Block("img", f"Case {c.model.id}: open-loop (×) and closed-loop (○) poles.", src=val))
        elif kind == "steps":
            out.append(Block("img", f"Case {c.model.id}: step responses, open loop dashed, closed loop solid.",
                             src=val))
        elif kind == "loops":
            out.append(Block("img", f"Case {c.model.id}: each loop broken at an actuator input (the others closed): "
                                    "Bode magnitude and phase and Nichols chart, gain and phase margins marked.",
                             src=val))
        else:
            out.append(Block("p", val))
    return out


# --------------------------------------------------------------------------- equivalent system (issue 12, cmdpath)

def equivalent_section(d: dict, images: dict | None = None) -> list[Block]:
    """The design's equivalent-system section: per axis the LOES fit (parameters, mismatch against
    the guidance and the MUAD envelopes, verdict in words), the pitch-bandwidth point (omega_BW,
    tau_p) against the spec's boundaries for the design's category, tau_e against its limit, and
    the pilot-step finals.

    ``d`` is the design JSON (``DesignResult.to_dict()``: keys ``equivalent`` and ``command_path``).
    ``images`` (drawn by :mod:`fbwhq.report.build`): ``{"loes": file, "bandwidth": file,
    "bandwidth_text": str, "notes": [str]}``; figures named there are shown in this section.
    """
    from .. import loes  # noqa: PLC0415

    images = images or {}
    eq, cp = d.get("equivalent"), d.get("command_path") or {}
    out = [Block("h3", "Equivalent system (LOES of the pilot-input responses, loop elements in the loop)")]
    if not eq:
        out.append(Block("p", cp.get("reason") or "equivalent-system grading not run for this design"))
        return out
    arch = (cp.get("command_path") or {}).get("architecture") or {}
    el = (cp.get("command_path") or {}).get("loop_elements") or {}
    out.append(Block("p", "Command path: " + ", ".join(f"{k} {v}" for k, v in arch.items())
                     + f"; loop elements: delay {_num(el.get('delay_s'))} s, ZOH {_num(el.get('sample_rate_hz'))} Hz, "
                       f"sensor lag {_num(el.get('sensor_lag_s'))} s, budget {_num(el.get('budget_s'))} s."))
    keys = ("omega_sp", "zeta_sp", "inv_T_theta2", "tau_R", "omega_d", "zeta_d", "tau")
    rows = []
    for ax, f in (eq.get("fits") or {}).items():
        if not isinstance(f, dict):
            rows.append([ax, "-", Cell(str(f))] + ["-"] * (len(keys) + 2))
            continue
        p = f.get("params", {})
        muad = "-"
        b = f.get("bode")
        if b:
            try:
                chk = loes.muad_check(b["omega"], b["gain_hos_dB"], b["phase_hos_deg"], b["gain_loes_dB"],
                                      b["phase_loes_deg"])
                muad = Cell("inside" if chk["inside"] else
                            f"outside at {chk['n_outside']}/{chk['n_points']} (worst {chk['gain_excess_dB']:.2g} dB, "
                            f"{chk['phase_excess_deg']:.2g} deg)", "" if chk["inside"] else "L4")
            except (KeyError, TypeError, ValueError) as err:
                muad = f"not checked: {err}"
        rows.append([ax, f.get("form", ""), Cell(f.get("verdict", ""), "" if f.get("within_guidance") else "L4")]
                    + [_ncell(p.get(k)) for k in keys] + [_ncell(f.get("mismatch")), muad])
    out.append(Block("table", "LOES fits (MIL-F-8785C equivalent systems). Mismatch (20/n)Σ[ΔG² + 0.01745 ΔΦ²] "
                              f"against the guidance {loes.MISMATCH_GUIDANCE['value']:g}, which is NOT a published bound "
                              "(none found); MUAD: the added dynamics HOS/LOES against the Wood & Hodgkinson envelopes "
                              "(coefficients from secondary sources, fbwhq.loes.MUAD)",
                     head=["axis", "form", "verdict"] + list(keys) + ["mismatch", "MUAD envelopes"], rows=rows))
    lv = eq.get("levels") or {}
    det = eq.get("details") or {}
    out.append(Block("table", f"Levels from the equivalent parameters ({eq.get('spec')} + {eq.get('delay_spec')})",
                     head=["item", "level", "deciding bound", "value"],
                     rows=[[k, _level_cell(v), _bound_text((det.get(k) or {}).get("criterion")),
                            _ncell((det.get(k) or {}).get("value"))] for k, v in lv.items()]))
    for k in ("time_delay_pitch", "time_delay_roll"):
        g = det.get(k) or {}
        l1 = [b for b in (g.get("bounds") or {}).get("1", [])]
        if g:
            out.append(Block("p", f"{k}: tau_e = {_num(g.get('value'))} s against the Level 1 limit "
                                  f"{_num(l1[0].get('max')) if l1 else '-'} s ({(g.get('criterion') or {}).get('source', '')})."))
    bw = eq.get("bandwidth") or {}
    if bw:
        out.append(Block("p", f"Pitch-attitude bandwidth {_num(bw.get('omega_bw'))} rad/s ({bw.get('limited_by')}-limited), "
                              f"phase delay tau_p {_num(bw.get('tau_p'))} s. "
                              + (images.get("bandwidth_text") or "")))
    for w in eq.get("words") or []:
        out.append(Block("p", "NOTE: " + w))
    steps = cp.get("pilot_steps") or {}
    if steps:
        out.append(Block("table", "Pilot steps (10 s, actuator position and rate limits applied): values at the end",
                         head=["pilot input", "command", "q", "n_z", "p", "phi", "beta", "limits reached"],
                         rows=[[a, f"{_num(v['command'])} {v['command_unit']}"]
                               + [_ncell(v["final"].get(o)) for o in ("q", "nz", "p", "phi", "beta")]
                               + [", ".join(f"{k} {x}" for k, h in v["limits_reached"].items() for x, y in h.items() if y)
                                  or "none"] for a, v in steps.items()]))
    held = cp.get("held_commands") or {}
    if held:  # issue 12 (cmda): what a held pilot command gives (fbwhq.synthesis.command.held_command_check)
        hp, hr, hd = held["pitch_stick"], held["roll_stick"], held["pedals"]
        out.append(Block("p", f"Held commands (fraction of a held unit command): pitch {hp['output']} {_num(hp['speed_held'])} "
                              f"with the speed held, {_num(hp['full_model_short'])} at {_num(hp['t_short_s'])} s on the full "
                              f"model (short-term hold only: the speed is not commanded); roll bank-angle rate "
                              f"{_num(hr['value'])}, beta {_num(hr['beta'])}; pedals beta {_num(hd['value'])}."))
    if images.get("loes"):
        out.append(Block("img", "LOES fits per axis: high-order response (solid), equivalent system (dashed), the LOES "
                                "times the MUAD envelopes (shaded), fitted parameters and mismatch.", src=images["loes"]))
    if images.get("bandwidth"):
        out.append(Block("img", "Pitch-attitude bandwidth point (omega_BW, tau_p) on the criterion chart, Level "
                                "boundaries from the spec data.", src=images["bandwidth"]))
    for n in images.get("notes") or []:
        out.append(Block("p", n))
    return out


# --------------------------------------------------------------------------- pages

def _condition_rows(model) -> list[list]:
    import dataclasses  # noqa: PLC0415

    rows = []
    for f in dataclasses.fields(model.condition):
        v = getattr(model.condition, f.name)
        if v is None:
            continue
        label, unit = _COND_UNITS.get(f.name, (f.name, ""))
        if isinstance(v, float):
            txt = _num(v, "{:.6g}")
            if f.name == "theta0":
                txt += f" ({_num(math.degrees(v), '{:.4g}')} deg)"
        else:
            txt = str(v)
        rows.append([label, Cell(txt, "num" if isinstance(v, float) else ""), unit])
    eff = model.condition.effective_category
    if eff and not model.condition.category:
        rows.append(["flight-phase category (from the flight phase, MIL-F-8785C 1.4)", eff, ""])
    return rows


def _mode_rows(analysis) -> list[list]:
    rows = []
    for k, md in analysis.modes.items():
        st = md.stability or {}
        rows.append([_MODE_LABEL.get(k, k), Cell(_eig_text(md.eigenvalues), "num"), _ncell(md.omega_n),
                     _ncell(md.zeta), _ncell(md.Omega), _ncell(md.period), _ncell(md.time_constant),
                     _ncell(md.time_to_half), _ncell(md.time_to_double), _ncell(md.condition_number, "{:.3g}"),
                     "-" if not st else ("yes" if st.get("settled") else "no")])
    return rows


_MODE_HEAD = ["mode", "eigenvalues λ [1/s]", "ωn [rad/s]", "ζ [-]", "Ω [rad/s]", "P [s]", "τ [s]", "T½ [s]",
              "T2 [s]", "κ [-]", "stability settled by the printed digits"]


def _level_blocks(c: _Case) -> list[Block]:
    g = c.assessment
    out = [Block("h2", "Handling-qualities levels")]
    if g is None:
        out.append(Block("p", f"Not graded: {c.grade_error}"))
        return out
    out.append(Block("p", f"Specification {g.spec}, class {g.aircraft_class}, category {g.category}. "
                          "A mode's level is the best level whose criteria, and those of every worse level, are all "
                          "met (MIL-F-8785C 1.5). The deciding criterion is the bound that failed for the next better "
                          "level, or for Level 1 the criterion closest to being lost (least margin relative to "
                          "its bound); margin: from the value to the nearer bound of that criterion, in its unit "
                          "(+ inside)."))
    from ..grading import nearer_bound

    rows = []
    for k, mg in g.grades.items():
        crit = mg.criterion or {}
        unit = crit.get("unit", "")
        near = nearer_bound(mg)
        rows.append([_MODE_LABEL.get(k, k), _level_cell(mg.level), _bound_text(crit),
                     _ncell(mg.value), _ncell(None if near is None else near[1], "{:+.3g}"),
                     "" if unit in ("1", None) else unit, crit.get("source", ""),
                     mg.status if mg.status != "graded" else ""])
    out.append(Block("table", "", head=["mode", "level", "deciding criterion", "value", "margin", "unit", "source",
                                        "status"], rows=rows))
    det = []
    for k, mg in g.grades.items():
        brow = []
        for L in sorted(mg.bounds):
            for b in mg.bounds[L]:
                brow.append([f"Level {L}", _bound_text(b).split(": ", 1)[-1], b.get("id", ""), b.get("source", "")])
        det.append(Block("h3", _MODE_LABEL.get(k, k)))
        det.append(Block("table", "", head=["level", "bound", "criterion id", "source"], rows=brow))
        notes = list(mg.not_evaluated) + list(mg.notes)
        if notes:
            det.append(Block("ul", rows=notes))
    out.append(Block("details", "Every criterion applied, with its source", children=det))
    below = g.below(1)
    out.append(Block("p", "Worst level: " + ("not graded" if g.worst is None else "worse than 3" if g.worst == 4 else str(g.worst))
                     + ". Below Level 1 (to be fixed by augmentation): " + (", ".join(
                         _MODE_LABEL.get(b, b) for b in below) if below else "none") + "."))
    return out


def _family_blocks(c: _Case) -> list[Block]:
    """Reconstruction uncertainty (issue 14): the level range of each mode over the case's matrix family
    (fbwhq.seed.levels), or for 1a the printed-digits statement; nothing for other models."""
    from ..seed.levels import level_range_doc, range_lines

    m, g = c.model, c.assessment
    if m.provenance not in ("published", "reconstructed") or g is None:
        return []
    ranges, note = level_range_doc(m, spec=g.spec, aircraft_class=g.aircraft_class, category=g.category)
    out = [Block("h2", "Reconstruction uncertainty")]
    if ranges is None:
        out.append(Block("p", f"No level range: {note}."))
        return out
    out.append(Block("p", f"Level of each mode {note}. A level is settled by the published data when every member "
                          "grades it and all give the same level."))
    rows = [[_MODE_LABEL.get(k, k), _level_cell(r["min"], r["n"] > 0), _level_cell(r["max"], r["n"] > 0),
             Cell(str(r["n"]), "num"), Cell(str(r["n_not_graded"]), "num"), "yes" if r["settled"] else "no"]
            for k, r in ranges.items()]
    out.append(Block("table", "", head=["mode", "best level", "worst level", "members graded", "not graded",
                                        "settled"], rows=rows))
    lines = range_lines(ranges)
    if lines:
        out.append(Block("ul", rows=lines, cls="warn"))
    return out


def _coupling_block(analysis) -> list[Block]:
    if not analysis.coupling:
        return []
    rows = []
    for k, row in analysis.coupling["modes"].items():
        cells = [_MODE_LABEL.get(k, k)]
        for col in ("decoupled", "weak_coupling", "exact"):
            p = row.get(col)
            if p is None:
                cells.append("-")
            elif p["Omega"] is not None:
                cells.append(Cell(f"{_num(p['omega_n'], '{:.5g}')} / {_num(p['zeta'], '{:.5g}')}", "num"))
            else:
                cells.append(Cell(" / ".join(_num(e[0], "{:.5g}") for e in p["eigenvalues"]), "num"))
        rows.append(cells)
    return [Block("details", "Longitudinal-lateral coupling: decoupled 4×4, weak coupling, exact 8×8", children=[
        Block("p", "ωn [rad/s] / ζ [-] for oscillatory modes; real roots [1/s] otherwise. "
                   + analysis.coupling.get("method", "")),
        Block("table", "", head=["mode", "decoupled 4×4", "weak coupling", "exact 8×8"], rows=rows)])]


def _case_page(c: _Case, spec, design: bool) -> list[Block]:
    m, a = c.model, c.analysis
    b: list[Block] = [Block("nav", rows=[Cell("← index", href="index.html")]),
                      Block("h1", f"Case {m.id}" + (f": {m.name}" if m.name else ""))]
    meta = [f"variant {m.variant} (of {', '.join(m.variants)})", f"provenance {m.provenance}"]
    if m.significant_digits:
        meta.append(f"printed to {m.significant_digits} significant digits")
    if m.source:
        meta.append(f"source: {m.source}")
    b.append(Block("p", "; ".join(meta) + "."))
    b.append(Block("h2", "Flight condition"))
    b.append(Block("table", "", head=["quantity", "value", "unit"], rows=_condition_rows(m)))
    b.append(Block("h2", "State matrix"))
    b.append(Block("p", "x' = A x + B u, states in the canonical order, SI units and radians (see Conventions at the end of this page)."))
    b.append(_matrix_table(m.A, m.states, m.states, "A [1/s, with the units of the states]"))
    if m.inputs:
        b.append(_matrix_table(m.B, m.states, m.inputs, "B [state unit / s / input unit]"))
    if m.notes:
        b.append(Block("ul", rows=[f"note: {n}" for n in m.notes]))
    b.append(Block("h2", "Modes"))
    b.append(Block("table", "", head=_MODE_HEAD, rows=_mode_rows(a)))
    b.append(Block("p", "τ = −1/σ of the governing root (> 0 convergent); T½ = ln 2/(−σ) when every root decays; "
                        "T2 = ln 2/σ when a root grows; κ = eigenvalue condition number (see Conventions at the end of this page)."))
    b.extend(_coupling_block(a))
    b.append(Block("img", f"Case {m.id}: open-loop poles in the s-plane, constant-ζ rays and the Dutch-roll level "
                          "regions of the case's class and category.", src=f"{c.slug}-splane.png"))
    b.extend(_level_blocks(c))
    b.extend(_family_blocks(c))
    b.append(Block("h2", "Consistency and sensitivity warnings"))
    if a.warnings:
        b.append(Block("ul", rows=list(a.warnings), cls="warn"))
    else:
        b.append(Block("p", "None."))
    if c.partner is not None:
        p = c.partner
        b.append(Block("h2", "Manoeuvre points"))
        b.append(Block("p", f"The same flight condition at c.g. {_num(m.condition.cg)} ({m.id}) and "
                            f"{_num(p.condition.cg)} ({p.id}). Exact: roots of A(x), linearly interpolated in the "
                            "c.g., on the imaginary axis (fbwhq.manoeuvre.exact_points); paper: the seed's "
                            "interpolation of one mode quantity, Campos & Marques 2021 Eqs. (45)-(47). Kind 1: an "
                            "oscillatory mode's real part crosses zero; kind 2: a real root crosses zero."))
        rows = [[_MODE_LABEL.get(pt.mode, pt.mode), str(pt.kind), _ncell(pt.cg, "{:.4f}"),
                 "within" if pt.within else "extrapolated", pt.direction, pt.method, pt.quantity] for pt in c.points]
        b.append(Block("table", "", head=["mode", "kind", "c.g. [fraction of m.a.c.]", "between the two c.g.",
                                          "unstable", "method", "quantity"], rows=rows)
                 if rows else Block("p", "None in the c.g. range searched."))
        b.append(Block("nav", rows=[Cell(f"c.g. partner: case {p.id}", href=c.partner_href) if c.partner_href
                                    else Cell(f"c.g. partner: case {p.id} (not in this report)")]))
        b.append(Block("img", f"Eigenvalues of the c.g.-interpolated matrix of {m.id}/{p.id}, coloured by c.g., "
                              "with the manoeuvre points.", src=c.cg_image))
    if design:
        b.extend(_design_blocks(c))
    b.extend(conventions_blocks())
    return b


def _index_page(cases: list[_Case], spec, design: bool, design_reason: str,
                figures: Sequence[tuple[str, str]] = ()) -> list[Block]:
    """The index: levels by case, the case list and the across-case figures ((caption, file) drawn by
    :mod:`fbwhq.report.build`)."""
    b: list[Block] = [Block("h1", "Handling-qualities report")]
    b.append(Block("p", f"Specification: {spec.title} ({spec.id}, {spec.version}). {spec.document}."))
    with_design = design and any(c.design for c in cases)
    head = (["case", "name", "variant", "class", "category"] + [_MODE_LABEL[m] for m in _GRADED] + ["worst"]
            + (["closed loop (worst)", "method"] if with_design else []))
    rows = []
    for c in cases:
        g = c.assessment
        row = [Cell(c.model.id, href=f"{c.slug}.html"), c.model.name, c.model.variant]
        if g is None:
            row += ["-", "-"] + [Cell("-") for _ in _GRADED] + [Cell("not graded")]
        else:
            row += [g.aircraft_class, g.category] + [_level_cell(g.levels.get(m), m in g.levels) for m in _GRADED]
            row.append(_level_cell(g.worst))
        if with_design:
            cl = (c.design or {}).get("closed_loop") or {}
            row += ([_level_cell(cl.get("worst_level")), str(c.design.get("method"))] if c.design
                    else [Cell("-"), c.design_note or "-"])
        rows.append(row)
    b.append(Block("h2", "Levels by case" + (" (open loop; last columns: with the design)" if with_design else "")))
    b.append(Block("table", "", head=head, rows=rows))
    b.append(Block("p", "Each case's page gives the deciding criterion of every level with its source. "
                        "'-': the mode does not exist in the model (roll-spiral: no coupled roll-spiral oscillation)."))
    if design and design_reason:
        b.append(Block("p", f"Stability augmentation: {design_reason}."))
    b.append(Block("h2", "Cases"))
    b.append(Block("ul", rows=[Cell(f"{c.model.id}: {c.model.name}" if c.model.name else c.model.id,
                                    href=f"{c.slug}.html") for c in cases]))

    if figures:
        b.append(Block("h2", "Modes across cases"))
        b.extend(Block("img", caption, src=name) for caption, name in figures)
    b.extend(conventions_blocks())
    return b


# --------------------------------------------------------------------------- conventions (in the report itself)

def conventions_blocks() -> list[Block]:
    """The conventions a reader of the report needs, in the report (no link to the repository's docs)."""
    return [
        Block("h2", "Conventions"),
        Block("p", "Body axes: x forward in the plane of symmetry, z down, y to starboard. Small perturbations about "
                   "steady, straight, wings-level flight. States in the order u, w, q, theta, v, p, r, phi: u, w, v "
                   "velocity perturbations [m/s]; q, p, r pitch, roll and yaw rates [rad/s]; theta pitch attitude and "
                   "phi bank angle [rad]. SI units and radians throughout."),
        Block("table", "Mode parameters", head=["quantity", "symbol", "definition"], rows=[
            ["eigenvalue (oscillatory)", "λ = σ ± iΩ", ""],
            ["natural frequency", "ωn", "|λ| [rad/s]"],
            ["damping ratio", "ζ", "−σ/ωn"],
            ["damped frequency", "Ω", "|Im λ| = ωn √(1−ζ²) [rad/s]"],
            ["time constant", "τ", "−1/σ of the governing root (the one with the largest real part); > 0 convergent, "
                                   "< 0 divergent [s]"],
            ["time to half amplitude", "T½", "ln 2/(−σ), when every root of the mode decays [s]"],
            ["time to double amplitude", "T2", "ln 2/σ, when a root grows [s]; a stable mode never doubles (∞)"],
            ["split mode (real roots λ1 ≤ λ2)", "ωn, ζ", "√(λ1λ2), −(λ1+λ2)/(2ωn) where λ1λ2 > 0, else undefined"],
            ["eigenvalue condition number", "κ", "‖l‖‖r‖/|lᴴr| (left and right eigenvectors): to first order a change "
                                                 "dA moves the root by at most κ‖dA‖₂"],
            ["control anticipation parameter", "CAP", "ωsp²/(n/α) [(rad/s)²/(g/rad)], n/α = −V Z_w/g"],
        ]),
        Block("p", "Levels: 1, 2, 3, and 'worse than 3'; 'not graded' always with its reason. Colours: Level 1 "
                   "green, Level 2 yellow, Level 3 orange, worse than Level 3 red. Mode names: phugoid, short period, "
                   "Dutch roll, roll, spiral, and roll-spiral for a coupled roll–spiral oscillation, identified from "
                   "the participation of the states. Margins: gain margins in dB at the phase crossovers (a negative "
                   "value: the loop tolerates a gain reduction of that size only), phase margins in degrees, "
                   "'inf' where there is no crossover."),
    ]
