"""The result of :func:`fbwhq.design.design` and the design file (write and read: the one reader)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..analysis import MODE_ORDER
from ..core.text import gain_unit, input_unit, num, ratio_unit, roots, state_unit, table
from ..grading import level_text
from ..model import LinearModel

__all__ = ["DesignResult", "TARGETS", "DEFAULT_MARGIN", "design_file_dict", "save_design", "read_design"]

#: Default fraction by which synthesis aims inside each level boundary (see :func:`design`).
DEFAULT_MARGIN = 0.2
TARGETS = {"level1": 1, "level2": 2}


@dataclass(frozen=True, eq=False)
class DesignResult:
    """One design: gains, open and closed-loop grades, loop checks. ``to_dict()`` is the JSON."""

    case: str
    method: str
    target: str
    target_met: bool
    model: LinearModel
    gain: np.ndarray | None
    A_cl: np.ndarray
    A_cl_states: list
    B_cl: np.ndarray
    open_loop: object
    closed_loop: object
    reasons: list
    margins: dict
    robustness: dict
    responses: dict
    manoeuvre: dict
    limits: dict
    attempts: list
    architecture: dict | None = None
    gains_by_name: dict | None = None
    notes: list = field(default_factory=list)
    margin: float = DEFAULT_MARGIN
    synthesis: object = None  # the chosen method's fbwhq.synthesis.SynthesisResult
    levels_met: bool | None = None  # every expected mode and the CAP at the target (closed loop of `loop`)
    gate: object = None  # fbwhq.loops.gate.Gate: the acceptance gate (target_met needs it passed)
    gate_applied: bool = True  # False: --no-gate (research): target_met is False, "gate not applied"
    loop: object = None  # fbwhq.loops.LoopAtInputs of the real aircraft (A_cl = loop.closed_loop())
    assessment: object = None  # fbwhq.loops.gate.Assessment (margins, responses, limit records)
    command_path: dict | None = None  # fbwhq.synthesis.command.command_path_step (issue 12, helper cmdpath)
    timings: dict | None = None  # wall seconds per stage of design() (fbwhq.design.orchestrate.STAGES); None: not timed

    def to_dict(self) -> dict:
        m = self.model
        cl_modes = {k: v.to_dict() for k, v in self.closed_loop.modes.items()} if hasattr(self.closed_loop, "modes") else {}
        d = {
            "case": self.case, "method": self.method, "target": self.target, "target_met": self.target_met,
            "states": list(m.states), "inputs": list(m.inputs), "A": m.A.tolist(), "B": m.B.tolist(),
            "gain": None if self.gain is None else self.gain.tolist(),
            "A_cl": self.A_cl.tolist(), "A_cl_states": list(self.A_cl_states),
            "open_loop": {"levels": dict(self.open_loop.levels), "worst_level": self.open_loop.worst,
                          "below_level1": self.open_loop.below(1),
                          "modes": {k: v.to_dict() for k, v in self.open_loop.analysis.modes.items()}},
            "closed_loop": {"levels": dict(self.closed_loop.assessment.levels),
                            "worst_level": self.closed_loop.assessment.worst,
                            "below_target": self.closed_loop.assessment.below(TARGETS[self.target]),
                            "modes": cl_modes,
                            "details": self.closed_loop.assessment.to_dict()["details"]},
            "reasons": list(self.reasons), "margins": self.margins, "robustness": self.robustness,
            "responses": self.responses, "manoeuvre_points": self.manoeuvre, "limits": self.limits,
            "attempts": self.attempts, "spec": self.open_loop.spec, "class": self.open_loop.aircraft_class,
            "category": self.open_loop.category, "variant": m.variant, "notes": list(self.notes),
            "margin": self.margin,
        }
        if self.timings is not None:  # issue 16: wall seconds per stage (like attempts' seconds: not reproducible)
            d["timings"] = dict(self.timings)
        d.update(self.applicable_modes())  # issue 17: which modes were graded, which do not apply (4-state)
        d["cautions"] = self.cautions()
        d["gain_units"] = self.gain_units()
        d["levels_met"] = bool(self.levels_met) if self.levels_met is not None else None
        d["gate_applied"] = bool(self.gate_applied)
        if self.gate is not None:
            d["gate"] = self.gate.to_list()
            d["gate_passed"] = bool(self.gate.passed)
            d["gate_failed"] = self.gate.failed()
        if not self.gate_applied:
            d["target_met_reason"] = "gate not applied"
        if self.loop is not None:
            d["loop_at_inputs"] = self.loop.to_dict()
        if self.assessment is not None:
            a = self.assessment.to_dict()
            d["time_responses"] = a["responses"]
            d["limit_checks"] = a["limit_checks"]
            d["gate_floors"] = a["floors"]
        if self.synthesis is not None:
            d["synthesis"] = {k: v for k, v in self.synthesis.summary().items() if k != "notes"}
        if self.architecture is not None:
            d["architecture"] = self.architecture
            d["gains_by_name"] = self.gains_by_name
        if self.command_path is not None:  # issue 12 (cmdpath): command path, equivalent system, pilot steps
            d["command_path"] = {k: v for k, v in self.command_path.items() if k not in ("equivalent", "model_table")}
            d["equivalent"] = self.command_path.get("equivalent")
        return d

    # ---------------------------------------------------------------- notebook API (helper "ux", issue 17)
    def controller_ss(self):
        """The controller as a python-control ``StateSpace`` (``Controller.to_ss()``): from the plant
        states and one command ``cmd:<input>`` per closed input to the plant inputs, the structured
        SAS's actuator and washout elements as its states."""
        from ..errors import FbwhqError

        ctl = None if self.synthesis is None else self.synthesis.controller
        if ctl is None:
            raise FbwhqError(f"design of {self.case} by {self.method!r} has no controller object (no synthesis "
                             "result); closed_loop_ss() still gives the closed loop")
        return ctl.for_plant(self.model).to_ss() if hasattr(ctl, "for_plant") else ctl.to_ss()

    def closed_loop_ss(self):
        """The closed loop as a python-control ``StateSpace``: ``x_cl' = A_cl x_cl + B_cl r`` over
        ``A_cl_states`` (airframe, actuator and washout states), ``r`` one command per plant input at
        its actuator input, outputs the states."""
        import control

        n, m = len(self.A_cl_states), np.asarray(self.B_cl).shape[1]
        return control.ss(self.A_cl, self.B_cl, np.eye(n), np.zeros((n, m)), states=list(self.A_cl_states),
                          inputs=list(self.model.inputs), outputs=list(self.A_cl_states))

    def __repr__(self) -> str:
        lv = ", ".join(f"{k}={level_text(v)}" for k, v in self.closed_loop.assessment.levels.items())
        return (f"<DesignResult {self.case}: {self.target} by {self.method}, target "
                f"{'met' if self.target_met else 'NOT met'}; closed loop {lv}>")

    def _repr_html_(self) -> str:
        from html import escape

        ol, cl = self.open_loop.levels, self.closed_loop.assessment.levels
        rows = "".join(f"<tr><td>{escape(k)}</td><td style='text-align:right'>{escape(level_text(ol.get(k)))}</td>"
                       f"<td style='text-align:right'>{escape(level_text(cl.get(k)))}</td></tr>" for k in cl)
        gains = ""
        if self.gains_by_name:
            u = self.gain_units()["gains_by_name"] or {}
            gains = ("<p>gains: " + ", ".join(f"{escape(k)} = {v:.4g} {escape(u.get(k, ''))}".rstrip()
                                              for k, v in self.gains_by_name.items()) + "</p>")
        return (f"<div><b>{escape(self.case)}</b>: design for {escape(self.target)} by {escape(self.method)}, target "
                f"<b>{'met' if self.target_met else 'not met'}</b><table><thead><tr><th>mode</th><th>open loop</th>"
                f"<th>closed loop</th></tr></thead><tbody>{rows}</tbody></table>{gains}</div>")

    # ---------------------------------------------------------------- what the text and JSON say (issue 17)
    def applicable_modes(self) -> dict:
        """Which modes this design was graded on: ``{"airframe": "8-state" | "longitudinal" | "lateral",
        "modes_graded": [...], "modes_not_graded": [...], "modes_not_applicable": {mode: why}}``. A 4-state
        model's other axis is *not applicable* (never graded, never claimed), not "not graded"."""
        from ..core.constants import CANONICAL_STATES, LATERAL_MODES, LONGITUDINAL_MODES, LONGITUDINAL_STATES
        from .checks import expected_levels, expected_modes

        states = tuple(self.model.states)
        airframe = ("8-state" if states == CANONICAL_STATES else
                    "longitudinal" if states == LONGITUDINAL_STATES else "lateral")
        exp = expected_modes(states)
        lv = expected_levels(dict(self.closed_loop.assessment.levels), exp)
        absent = {"longitudinal": LATERAL_MODES, "lateral": LONGITUDINAL_MODES + ("cap",)}.get(airframe, ())
        other = "lateral (v, p, r, phi)" if airframe == "longitudinal" else "longitudinal (u, w, q, theta)"
        return {"airframe": airframe, "modes_graded": [k for k, v in lv.items() if v is not None],
                "modes_not_graded": [k for k, v in lv.items() if v is None],
                "modes_not_applicable": {k: f"a 4-state {airframe} model has no {other} states" for k in absent}}

    def cautions(self) -> list:
        """Sentences that belong next to "target met": low or unmeasured robustness (the threshold is the
        robust design's aim :data:`fbwhq.design.orchestrate.ROBUST_AIM`, the robustness record's ``aim``,
        docs/design.md item 8; the uncertainty model docs/robustness.md), a 4-state model's modes that do not apply."""
        out = []
        r = self.robustness or {}
        frac = r.get("fraction_meeting_target", r.get("fraction"))
        aim = r.get("aim")  # ROBUST_AIM, put there by design() (no import: orchestrate imports this module)
        if frac is None:
            out.append("robustness not checked (design(..., checks=False)): the target is shown on the nominal "
                       "model only")
        else:
            lo, hi = (r.get("interval95") or [None, None])[:2]
            iv = f" (95 % interval {lo:.1%}-{hi:.1%})" if lo is not None and hi is not None else ""
            src = (f"the {aim or 0:.0%} aim of the robust design (docs/design.md, item 8; uncertainty model "
                   f"docs/robustness.md)")
            if aim is not None and frac < aim:
                out.append(f"robustness LOW: the target holds on {frac:.1%} of {r.get('samples')} perturbed models{iv}, "
                           f"below {src}" + (": met on the nominal model, not robustly" if self.target_met else "")
                           + f" (most failing: {r.get('most_failed_criterion')})")
            elif aim is not None and lo is not None and lo < aim:
                out.append(f"robustness {frac:.1%} of {r.get('samples')} perturbed models, but the lower 95 % bound "
                           f"{lo:.1%} is below {src} (more samples: --samples N)")
        am = self.applicable_modes()
        if am["modes_not_applicable"]:
            out.append(f"4-state {am['airframe']} model: graded on {', '.join(am['modes_graded']) or 'nothing'}; "
                       f"{', '.join(am['modes_not_applicable'])} do not apply (no claim about them)")
        return out

    def gain_units(self) -> dict:
        """Units of the gains, derived from the signal's and the input's units (fbwhq.core.text.gain_unit):
        ``{"gain": [[unit per state] per input] or None, "gains_by_name": {name: unit} or None}``."""
        rows = None if self.gain is None else [[gain_unit(x, i) for x in self.model.states] for i in self.model.inputs]
        named = None
        if self.gains_by_name is not None and self.architecture:
            sig = {str(g[0]): (str(g[1]), str(g[2])) for g in self.architecture.get("gains", [])}
            named = {k: gain_unit(*sig[k]) if k in sig else "?" for k in self.gains_by_name}
        return {"gain": rows, "gains_by_name": named}

    def __str__(self) -> str:
        ol, cl = self.open_loop, self.closed_loop.assessment
        am = self.applicable_modes()
        lines = [f"case {self.case} ({self.model.variant}): design for {self.target} by {self.method}, "
                 f"{ol.spec}, class {ol.aircraft_class}, category {ol.category}"
                 + ("" if am["airframe"] == "8-state" else f"; 4-state {am['airframe']} model"), ""]
        rows = []
        names = [k for k in list(ol.levels) + list(cl.levels) if k]
        for k in dict.fromkeys(names):
            eig = roots(self.closed_loop.modes[k].eigenvalues) if k in self.closed_loop.modes else ""
            rows.append([k, level_text(ol.levels.get(k)) if k in ol.levels else "-",
                         level_text(cl.levels.get(k)) if k in cl.levels else "-", eig])
        for k in am["modes_not_applicable"]:
            rows.append([k, "n/a", "n/a", "(not applicable: no such mode in a 4-state model)"])
        for k in (k for k in self.closed_loop.modes if k not in MODE_ORDER):
            rows.append([k, "", "(augmented)", roots(self.closed_loop.modes[k].eigenvalues)])
        lines += table(["mode", "open loop", "closed loop", "closed-loop eigenvalues [1/s]"], rows, "<>><", rule=False)
        units = self.gain_units()
        if self.gains_by_name is not None:
            sig = {str(g[0]): (str(g[1]), str(g[2])) for g in (self.architecture or {}).get("gains", [])}
            lines += ["", "gains (delta_c = -sum K_i y_i; unit = input unit per signal unit, inputs in rad):"]
            lines += table(["  gain", "value", "unit", "signal -> input"],
                           [[f"  {k}", f"{v:+.4g}", units["gains_by_name"].get(k, "?"),
                             " -> ".join(sig[k]) if k in sig else ""] for k, v in self.gains_by_name.items()],
                           "<><<", rule=False)[1:]
        elif self.gain is not None:
            lines += ["", "gains (u = -K x; unit = input unit per state unit, inputs in rad):"]
            st = list(self.model.states)
            body = [["  unit"] + [gain_unit(x, self.model.inputs[0]) if len(set(map(input_unit, self.model.inputs))) == 1
                                  else "" for x in st]]
            body += [[f"  {i}"] + [f"{x:.3g}" for x in row] for i, row in zip(self.model.inputs, self.gain)]
            lines += table([""] + st, body, "<" + ">" * len(st), rule=False)
        lines += self._margin_lines()
        lines += self._response_lines()
        lines += self._manoeuvre_lines()
        r = self.robustness
        if r:
            lo, hi = r.get("interval95", [None, None])
            lines += ["", f"robustness: {r['fraction_meeting_target']:.1%} (95 % Wilson interval {lo:.1%}-{hi:.1%}) of "
                          f"{r['samples']} models with the aerodynamic stability and control derivatives perturbed by "
                          f"±{r['perturbation']:.0%} (kinematic and trim terms held; seed {r.get('seed')}) keep the "
                          f"target; most failing: {r.get('most_failed_criterion') or 'none'}"]
        if self.gate is not None:
            lines += ["", str(self.gate) + ("" if self.gate_applied else
                                            "\n  (gate NOT APPLIED: --no-gate, research only; target_met is false)")]
        from ..synthesis.command import command_path_lines  # issue 12 (cmda): command path, tau_e, held, pilot steps

        lines += command_path_lines(self.command_path)
        lines += ["", "levels met: " + ("yes" if self.levels_met else "NO")
                  + "; gate: " + ("not applied" if not self.gate_applied else
                                  "passed" if self.gate is not None and self.gate.passed else
                                  "FAILED (" + ", ".join(self.gate.failed() if self.gate is not None else []) + ")"),
                  "target met: " + ("yes" if self.target_met else "NO" + ("" if self.gate_applied else " (gate not applied)"))]
        lines += [f"  caution: {c}" for c in self.cautions()]
        lines += [f"  - {x}" for x in self.reasons]
        return "\n".join(lines)

    def _margin_lines(self) -> list:
        if not self.margins.get("loops"):
            return []
        out = ["", "margins at the actuator inputs (loop at a time, the other loops closed):"]

        def f(v, fmt):
            return "inf" if v is None else format(v, fmt)

        rows = []
        for k, v in self.margins["loops"].items():
            up = ("inf" if v["gain_margin_up_infinite"] else
                  f"+{v['gain_margin_up_dB']:.1f} dB (x{v['gain_margin_up_factor']:.3g}) @ "
                  f"{f(v['gain_margin_up_frequency'], '.3g')} rad/s")
            if v["gain_margin_down_infinite"]:
                dn = "inf"
            else:
                dn = (f"{v['gain_margin_down_dB']:.1f} dB (x{v['gain_margin_down_factor']:.3g}) @ "
                      f"{f(v['gain_margin_down_frequency'], '.3g')} rad/s")
            pm = ("no crossover" if v["phase_margin_deg"] is None else
                  f"{v['phase_margin_deg']:.1f} deg @ {f(v['gain_crossover_frequency'], '.3g')} rad/s")
            dm = "inf" if v["delay_margin_s"] is None else f"{v['delay_margin_s'] * 1e3:.0f} ms"
            rows.append([f"  {k}", up, dn, pm, dm, f"{v['disk_margin']:.3g}"])
        out += table(["  input", "GM up", "GM down", "PM", "delay margin", "disk"], rows, "<<<<>>", rule=False)
        sm = self.margins.get("simultaneous_disk_margin")
        out.append(f"  simultaneous disk margin (all inputs at once): {f(sm, '.3g')}"
                   + (f" at {self.margins['simultaneous_disk_margin_frequency']:.3g} rad/s"
                      if self.margins.get("simultaneous_disk_margin_frequency") is not None else ""))
        out.append("  GM up +x dB: the loop stays stable up to a gain increase of x dB (factor shown); inf: no gain "
                   "increase destabilises. PM > 0: room for that much extra phase lag.")
        out.append("  GM down -x dB (factor k < 1): a DOWNWARD margin: the loop tolerates a gain reduction down to k times "
                   "its nominal gain; a larger reduction destabilises (the loop holds an unstable or conditionally stable "
                   "airframe mode; @ 0 rad/s: a real root crosses the origin). inf: no gain reduction destabilises.")
        return out

    def _response_lines(self) -> list:
        if not self.responses:
            return []
        rows = []
        for k, e in self.responses.items():
            c = e.get("closed") or {}
            m = c.get("metrics")
            unit = ratio_unit(state_unit(e.get("output", "")), input_unit(e.get("input", "")))
            if m:
                rows.append([f"  {e.get('label', k)}", num(m.get("rise_time_s"), "{:.3g}"),
                             num(m.get("settling_time_s"), "{:.3g}"), num(m.get("overshoot_percent"), "{:.3g}"),
                             f"{num(m.get('steady_state'), '{:.3g}')} {unit}", ""])
            else:
                rows.append([f"  {e.get('label', k)}", "-", "-", "-", num(c.get("steady_state"), "{:.3g}") + f" {unit}",
                             c.get("reason") or ""])
        return (["", "closed-loop unit steps at the actuator inputs (rise 10-90 %, settling 2 %; metrics only where "
                     "a steady state exists):"]
                + table(["  response", "rise [s]", "settling [s]", "overshoot [%]", "steady state", "why no metrics"],
                        rows, "<>>>><", rule=False))

    def _manoeuvre_lines(self) -> list:
        from ..manoeuvre import describe_cg_range  # noqa: PLC0415  (scipy.optimize: only when printed)

        mp = self.manoeuvre or {}
        if not mp:
            return []
        if "pair" not in mp:
            return ["", f"manoeuvre points and c.g. range: not computed ({mp.get('note', 'no c.g. partner')})"]
        (a, b), (x1, x2) = mp["pair"], mp["cg"]
        out = ["", f"manoeuvre points of the c.g. pair {a} (c.g. {x1:g}) / {b} (c.g. {x2:g}), open loop:"]
        pts = mp.get("open_loop") or []
        if pts:
            out += table(["  mode", "kind", "c.g. [mac]", "where", "unstable"],
                         [[f"  {p['mode']}", p["kind"], num(p["cg"], "{:.3f}"),
                           "within the pair" if p["within"] else "extrapolated", p.get("direction", "")]
                          for p in pts], "<>><<", rule=False)
        else:
            out.append("  none in the c.g. range searched")
        if mp.get("closed_loop") is not None:
            out.append("closed loop (gains fixed): " + (", ".join(f"{p['mode']} at {p['cg']:.3f}" for p in mp["closed_loop"])
                                                         or "no manoeuvre point"))
        elif mp.get("closed_loop_note"):
            out.append(f"closed loop: {mp['closed_loop_note']}")
        g = mp.get("cg_grid") or {}
        grid = (g["from"], g["to"]) if "from" in g and "to" in g else None
        out.append("c.g. range where the target holds (gains fixed): "
                   + describe_cg_range(mp.get("target_cg_range"), mp.get("target_cg_range_contiguous"), mp["cg"], grid)
                   + (f", {g['points']} grid points" if g.get("points") else ""))
        return out


def design_file_dict(res: DesignResult) -> dict:
    """The design as a model file (the closed loop; ``provenance = "design"``) with a ``[design]`` table.

    ``fbwhq analyse`` and ``fbwhq grade`` accept it as a target: its ``A`` is ``A_cl`` over
    ``A_cl_states`` (augmented states named), its ``B`` the commands at the actuator inputs.
    """
    from .._version import __version__
    from ..model import model_to_dict

    m = res.model
    doc = model_to_dict(m)
    doc.update({
        "fbwhq_version": __version__, "id": f"{m.id}-{res.method}-{res.target}", "provenance": "design",
        "name": f"{m.name} with {res.method} augmentation for {res.target}",
        "source": f"fbwhq {__version__} design of case {m.id} (variant {m.variant}); open loop: {m.source}",
        "states": list(res.A_cl_states), "A": np.asarray(res.A_cl).tolist(), "inputs": list(m.inputs),
        "B": np.asarray(res.B_cl).tolist(),
    })
    doc.pop("significant_digits", None)
    na = res.open_loop.values.get("cap", {}).get("n_alpha")
    if na is not None:  # the airframe's n/alpha, for grading the closed loop's CAP (docs/model-format.md)
        doc.setdefault("condition", {})["n_alpha"] = float(na)
    d = {"case": m.id, "variant": m.variant, "method": res.method, "target": res.target,
         "target_met": res.target_met, "levels_met": bool(res.levels_met), "gate_applied": bool(res.gate_applied),
         "gate_passed": bool(res.gate is not None and res.gate.passed),
         "gate_failed": list(res.gate.failed()) if res.gate is not None else [], "spec": res.open_loop.spec, "class": res.open_loop.aircraft_class,
         "category": res.open_loop.category,
         "open_loop_levels": {k: v for k, v in res.open_loop.levels.items() if v is not None},
         "closed_loop_levels": {k: v for k, v in res.closed_loop.assessment.levels.items() if v is not None},
         "levels_note": "4 = worse than Level 3; modes not graded are absent",
         "open_loop_states": list(m.states), "open_loop_A": m.A.tolist(), "open_loop_B": m.B.tolist()}
    if res.gain is not None:
        d["gain"] = np.asarray(res.gain).tolist()
        d["gain_note"] = "u = -K x over open_loop_states, one row per input"
    if res.gains_by_name is not None:
        d["gains"] = dict(res.gains_by_name)
        arch = dict(res.architecture)
        arch["gains"] = [list(map(str, g)) for g in arch["gains"]]
        d["architecture"] = arch
    doc["design"] = d
    if res.command_path and res.command_path.get("model_table"):  # issue 12 (cmdpath): read by fbwhq.equivalent
        doc["command_path"] = res.command_path["model_table"]
    return doc


def save_design(res: DesignResult, path):
    """Write the design file atomically (TOML)."""
    import tomli_w  # noqa: PLC0415

    from ..model import write_text_atomic

    return write_text_atomic(path, "# fbwhq design file: the closed loop as a model file; see docs/model-format.md\n"
                             + tomli_w.dumps(design_file_dict(res)))


def read_design(path) -> tuple:
    """A design file (written by :func:`save_design`) as ``(closed_loop_model, design_table)``: the
    closed loop as a :class:`~fbwhq.model.LinearModel` (``A_cl`` over its named states, ``B`` the
    commands at the actuator inputs) and the file's ``[design]`` table (a dict)."""
    from ..errors import ModelError
    from ..model import load_model

    from .._io import MAX_INPUT_BYTES, parse_toml, read_text_bounded

    doc = parse_toml(read_text_bounded(path, MAX_INPUT_BYTES, error=ModelError, what="design file (TOML)"),
                     str(path), error=ModelError)
    if doc.get("provenance") != "design" or not isinstance(doc.get("design"), dict):
        raise ModelError(f"{path}: not a design file (expected provenance = \"design\" and a [design] table)")
    return load_model(path), dict(doc["design"])
