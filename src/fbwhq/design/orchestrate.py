"""Stability-augmentation design of one flight case, re-graded with the criteria that graded it.

``design(model, target="level1", method="auto")``:

1. grade the open loop (:func:`fbwhq.grading.grade`);
2. turn the target level of the same spec into mode regions
   (:func:`fbwhq.synthesis.from_spec.targets_from_spec`);
3. synthesise with one method of :data:`fbwhq.synthesis.registry.METHODS` (``structured``, ``place``,
   ``lqr``, ``lmi``) or, with ``auto``, the structured SAS first and then the others; with ``robust``
   one structured gain set for the nominal model and perturbed (vertex) models of the uncertainty
   model of :mod:`fbwhq.loops.robustness` (registry ``structured_multi``);
4. build the loop of the **real aircraft** broken at the actuator inputs (:func:`.checks.aircraft_loop`:
   the case's actuators where the synthesis had none, delays/sensors when given), close it and re-grade
   every closed-loop eigenvalue with the same spec, class and category;
5. apply the **one acceptance gate** (:func:`fbwhq.loops.gate.acceptance_gate`, docs/loops.md) after
   every method: every mode and the CAP graded at the target, gain (6 dB both ways) and phase (45 deg)
   margins loop at a time at each actuator input, the simultaneous disk margin (0.66), deflections and
   rates within limits for the stated pilot and gust inputs, closed-loop frequencies within the actuator
   bandwidth, every closed-loop root stable. ``target_met`` = levels met **and** gate passed;
   ``auto`` keeps the first design that meets both;
6. report margins (:mod:`fbwhq.loops.margins`), step responses (metrics only where a steady state
   exists), honest robustness (:mod:`fbwhq.loops.robustness`, Wilson interval) on fresh samples and,
   given the c.g. partner case, the closed-loop manoeuvre points of the pair with the gains fixed.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..errors import FbwhqError
from ..grading import level_text, resolve_class_category
from ..model import CANONICAL_STATES, LATERAL_STATES, LONGITUDINAL_STATES, LinearModel, as_model
from ..synthesis.command import command_path_step
from ..synthesis.contract import input_limits
from ..synthesis.registry import get_method, single_point_methods
from ..loops.gate import DISK_FLOOR as _DISK_FLOOR
from . import checks as _checks
from .result import DEFAULT_MARGIN, TARGETS, DesignResult

__all__ = ["design", "METHODS", "AUTO_ORDER", "DISK_MARGIN_MIN", "FALLBACK_MARGINS", "ROBUST_MODELS", "ROBUST_DESIGN_SEED"]

#: ``design(method=...)``: the design-level strategy "auto" and every single-model registry method.
METHODS = ("auto",) + tuple(single_point_methods())
#: The order in which ``auto`` tries the methods.
AUTO_ORDER = ("structured", "place", "lqr", "lmi")
#: The gate's simultaneous disk-margin floor (fbwhq.loops.gate.DISK_FLOOR; docs/loops.md).
DISK_MARGIN_MIN = _DISK_FLOOR
#: Smaller margins tried in turn when no method reaches the requested one.
FALLBACK_MARGINS = (0.1, 0.05)
#: Robust design: perturbed models (random vertices of the +/-20 % box) designed for beside the nominal one,
#: drawn with this seed; the robustness reported is on fresh uniform samples (another seed).
ROBUST_MODELS = 4
ROBUST_DESIGN_SEED = 20261217



#: The stages of one design, in order, as keys of ``DesignResult.timings`` (wall seconds, time.perf_counter):
#: ``setup`` (spec, open-loop grade, limits), ``attempts`` (the nominal methods and margins, each one also in
#: ``attempts[i]["seconds"]``), ``robust_choice`` (its candidates and design samples), ``assembly`` (final loop,
#: reasons, limit checks, margin summary), ``step_responses``, ``robustness``, ``manoeuvre``, ``command_path``;
#: a stage not run is absent.
STAGES = ("setup", "attempts", "robust_choice", "assembly", "step_responses", "robustness", "manoeuvre",
          "command_path")


class _Stages:
    """Wall time of the stages of one design: ``mark(name)`` ends the running stage and starts ``name``
    (``None``: ends it); seconds summed per name (a stage entered twice adds up)."""

    def __init__(self):
        self.seconds: dict = {}
        self._name, self._t0 = None, 0.0

    def mark(self, name) -> None:
        t = time.perf_counter()
        if self._name is not None:
            self.seconds[self._name] = self.seconds.get(self._name, 0.0) + (t - self._t0)
        self._name, self._t0 = name, t

    def rounded(self) -> dict:
        """The seconds so far, rounded to the millisecond, in :data:`STAGES` order."""
        return {k: round(self.seconds[k], 3) for k in STAGES if k in self.seconds}


def _applicable_targets(targets_notes, expected, spec_obj):
    """``targets_from_spec``'s ``(targets, notes)`` kept to the modes a model has (:func:`.checks.expected_modes`):
    a 4-state longitudinal model gets no lateral targets and the other way round; the notes on criteria of
    absent modes (``"<criterion id>: ..."``, e.g. a lateral model's CAP "n/alpha unknown") dropped."""
    from ..synthesis.targets import DesignTargets

    targets, notes = targets_notes
    keep = {a for g in expected for a in ((g,) if isinstance(g, str) else g)}
    if all(k in keep for k in targets.modes) and "cap" in keep:
        return targets, notes
    mode_of = {c.id: c.mode for c in spec_obj.criteria}
    notes = [n for n in notes if mode_of.get(str(n).split(":", 1)[0], next(iter(keep))) in keep]
    return (DesignTargets({k: v for k, v in targets.modes.items() if k in keep}, margin=targets.margin,
                          augmented_decay_min=targets.augmented_decay_min), notes)


def _state_gain(res):
    c = res.controller
    return None if c is None or not c.is_state_feedback else c.K


def _robust_plants(model, n, seed, rel):
    """The nominal model and ``n`` random vertices of its +/-``rel`` uncertainty box (fbwhq.loops.robustness)."""
    from ..loops.robustness import uncertainty_from_model

    um = uncertainty_from_model(model, rel=rel)
    A, B, _ = um.sample(n, seed=seed, kind="vertices")
    return [model] + [model.replace(A=A[i], B=B[i]) for i in range(n)]


#: Robust design: fraction of the design samples (seed ``robust_seed``, uniform) at which the candidates stop.
ROBUST_AIM = 0.9
#: Samples each robust candidate is judged on (design samples, not the reported ones).
ROBUST_DESIGN_SAMPLES = 60
#: Candidates tried after the nominal design, in order, until one reaches ROBUST_AIM on the design samples.
ROBUST_CANDIDATES = (("lqr", {}), ("structured", {"washout_tau": 0.5}), ("structured", {"washout_tau": 2.0}),
                     ("structured_multi", None))


def _robust_choice(chosen, attempt, accepted, model, limits, spec_obj, cls, cat, level, loop_options, attempts, *,
                   plants, seed, rel, method="auto"):
    """Robust design: among the nominal design and :data:`ROBUST_CANDIDATES` (LQR, the structured SAS with
    other washout time constants, one structured gain set for ``plants`` = nominal + vertices by the registry's
    ``structured_multi``), keep the one meeting the levels and the gate with the largest pass fraction on
    :data:`ROBUST_DESIGN_SAMPLES` design samples (seed ``seed``); stop at :data:`ROBUST_AIM`. The reported
    robustness is then computed on fresh samples (another seed). With one ``method`` asked for, only that
    method's candidates are tried (``structured``: its washouts and ``structured_multi``). The candidates aim at
    the nominal design's targets (``chosen["targets"]``, its margin), not recomputed."""

    def frac(c):
        r = _checks.robustness(model, c["res"].controller, limits, spec_obj, cls, cat, level, n=ROBUST_DESIGN_SAMPLES,
                               seed=seed, rel=rel, loop_options=loop_options)
        c["record"]["design_sample_fraction"] = r["fraction"]
        return r["fraction"]

    best, best_f = chosen, frac(chosen)
    targets, tnotes = chosen["targets"], chosen["tnotes"]
    for mth, opts in ROBUST_CANDIDATES:
        if best_f >= ROBUST_AIM:
            break
        if method != "auto" and not (mth == method or (method == "structured" and mth == "structured_multi")):
            continue
        if mth == chosen["method"] and not opts:
            continue  # the nominal design itself
        if mth == "structured_multi":
            if not plants:
                continue
            c = attempt(mth, chosen["margin"], targets, tnotes, plants=plants, label=f"structured_multi ({len(plants)} models)")
        else:
            label = mth + "".join(f" {k}={v}" for k, v in opts.items())
            c = attempt(mth, chosen["margin"], targets, tnotes, label=label, **opts)
        if c is None or not accepted(c):
            continue
        f = frac(c)
        if f > best_f:
            best, best_f = c, f
    best["robust_note"] = (f"robust design: kept {best['record']['method']} with {best_f:.1%} of "
                           f"{ROBUST_DESIGN_SAMPLES} design samples (seed {seed}) at the target; the robustness "
                           "reported is on fresh samples")
    return best


def _evaluate(model, res, spec_obj, cls, cat, level, limits, loop_options):
    """The aircraft's loop of ``res.controller``, its closed-loop grades and the gate."""
    loop, lnotes = _checks.aircraft_loop(model, res.controller, limits, **loop_options)
    A_cl = loop.closed_loop()
    cl = _checks.closed_loop_assessment(A_cl, list(loop.states), model, spec_obj, cls, cat)
    assess = _checks.gate_of(model, loop, cl, level, limits)
    return loop, lnotes, cl, assess


def design(model: LinearModel, target: str = "level1", method: str = "auto", *, spec="mil-f-8785c",
           aircraft_class: str | None = None, category: str | None = None, margin: float = DEFAULT_MARGIN,
           checks: bool = True, cg_partner: LinearModel | None = None, gate: bool = True, robust: bool = False,
           robust_models: int = ROBUST_MODELS, robust_seed: int = ROBUST_DESIGN_SEED, robust_rel: float = 0.2,
           robustness_samples: int | None = None, robustness_seed: int | None = None, delays=None, sensors=None,
           sample_rate: float | None = None) -> DesignResult:
    """Design the augmentation of one case, gate it and re-grade the closed loop.

    Parameters
    ----------
    model : LinearModel
        The open-loop case with inputs (``B``) [SI].
    target : {"level1", "level2"}
        Level every mode and the CAP must reach.
    method : "auto" or a single-model method of :data:`fbwhq.synthesis.registry.METHODS`
        (``structured``, ``place``, ``lqr``, ``lmi``); :data:`METHODS` lists them.
    spec, aircraft_class, category :
        As for :func:`fbwhq.grading.grade` (the same defaults).
    margin : float
        Fraction by which synthesis tightens every target bound [-].
    checks : bool
        Also compute step responses, robustness and closed-loop manoeuvre points (the gate and the
        margins are always computed).
    cg_partner : LinearModel, optional
        The same flight condition at another c.g. (for the seed cases:
        ``fbwhq.seed.cases.cg_partner(model)``): the closed-loop manoeuvre points of the pair and
        the c.g. range of the target are computed with the gains held fixed. None: not computed.
    gate : bool
        Apply the acceptance gate (default). ``False`` (research only): the gate is still computed and
        reported, but ``target_met`` is False with the reason "gate not applied", and ``auto`` keeps the
        first design meeting the levels.
    robust : bool
        After the nominal design, try :data:`ROBUST_CANDIDATES` (LQR, structured with other washouts, one
        structured gain set for the nominal model plus ``robust_models`` random vertices, seed ``robust_seed``,
        of the +/-``robust_rel`` uncertainty model: registry ``structured_multi``) and keep the one meeting the
        levels and the gate that keeps the target on the most design samples (:func:`_robust_choice`); the
        robustness reported is on fresh samples (``robustness_seed``).
    robustness_samples, robustness_seed :
        Monte Carlo samples of the reported robustness (default :data:`.checks.N_ROBUST`, seed
        :data:`fbwhq.loops.robustness.DEFAULT_SEED`: fresh, not the design's vertices).
    delays, sensors, sample_rate :
        Loop elements of the real aircraft (pure delay per input [s], first-order sensor lag per state
        [s], controller sample rate [Hz]) added to the loop the gate judges
        (:meth:`fbwhq.loops.LoopAtInputs.from_state_feedback`).
    """
    from ..criteria import load_spec
    from ..synthesis.from_spec import open_loop_inputs, targets_from_spec

    stages = _Stages()
    stages.mark("setup")
    if target not in TARGETS:
        raise FbwhqError(f"target = {target!r}: expected one of {list(TARGETS)}")
    if method not in METHODS:
        raise FbwhqError(f"method = {method!r}: expected one of {list(METHODS)}")
    if robust and not (isinstance(robust_models, int) and robust_models >= 1):
        raise FbwhqError(f"robust_models = {robust_models!r}: expected an integer >= 1 perturbed models")
    model = as_model(model)  # a python-control StateSpace is accepted (fbwhq.model.as_model)
    if not model.inputs:
        raise FbwhqError(f"{model.id}: the model has no inputs (no B matrix): nothing to design with")
    if tuple(model.states) not in (CANONICAL_STATES, LONGITUDINAL_STATES, LATERAL_STATES):
        raise FbwhqError(f"{model.id}: design needs the 8-state model {list(CANONICAL_STATES)} or a 4-state "
                         f"longitudinal {list(LONGITUDINAL_STATES)} or lateral {list(LATERAL_STATES)} one, got "
                         f"{list(model.states)}")
    expected = _checks.expected_modes(model.states)  # a 4-state model: only its own modes (issue 17)
    level = TARGETS[target]
    spec_obj = load_spec(spec) if isinstance(spec, str) else spec
    cls, cat = resolve_class_category(model, aircraft_class, category)
    ol, ol_inputs = open_loop_inputs(model, spec_obj, cls, cat)
    limits = input_limits(model)
    loop_options = {k: v for k, v in (("delays", delays), ("sensors", sensors), ("sample_rate", sample_rate))
                    if v is not None}
    order = list(AUTO_ORDER) if method == "auto" else [method]
    # aim `margin` inside every boundary; where no method gets there, aim closer (down to 5 %)
    margins = [margin] + [m for m in FALLBACK_MARGINS if m < margin]
    attempts, chosen = [], None

    def accepted(c):
        return c is not None and c["levels_met"] and (c["gate"].passed or not gate)

    def attempt(mth, mg, targets, tnotes, plants=None, label=None, **options):
        """Run one method, build the aircraft's loop, grade it and gate it; None when no controller."""
        rec = {"method": label or mth, "margin": mg}
        t0 = time.perf_counter()
        try:
            if plants is not None:
                res = get_method(mth)(plants, [targets] * len(plants), limits, **options)
                rec["models"] = len(plants)
            else:
                res = get_method(mth)(model, targets, limits, **options)
        except FbwhqError:
            raise
        except Exception as err:  # noqa: BLE001 -- a failed back end is reported, the next one tried
            attempts.append({**rec, "ok": False, "error": f"{type(err).__name__}: {err}"})
            return None
        if res.controller is None:
            attempts.append({**rec, "ok": False, "status": res.status, "violations": list(res.violations)})
            return None
        loop, lnotes, cl, assess = _evaluate(model, res, spec_obj, cls, cat, level, limits, loop_options)
        met = _checks.levels_met(cl.assessment.levels, level, expected)
        g = assess.gate
        n_ok = len(g.checks) - len(g.failed())
        rec.update({"synthesis_ok": bool(res.ok), "status": res.status, "levels_met": met,
                    "gate_passed": g.passed, "gate_failed": g.failed(), "target_met": bool(met and g.passed and gate),
                    "closed_loop_levels": dict(cl.assessment.levels),
                    "simultaneous_disk_margin": float(assess.margins.multiloop["alpha"]),
                    "violations": list(res.violations), "notes": res.notes[:10],
                    "seconds": round(time.perf_counter() - t0, 2)})
        attempts.append(rec)
        return {"method": mth, "res": res, "levels_met": met, "cl": cl, "gate": g, "assess": assess,
                "loop": loop, "loop_notes": lnotes, "margin": mg, "targets": targets, "tnotes": tnotes, "record": rec,
                "score": (bool(met and (g.passed or not gate)), met, n_ok, float(assess.margins.multiloop["alpha"]))}

    stages.mark("attempts")
    for mg in margins:
        targets, tnotes = _applicable_targets(targets_from_spec(spec_obj, cls, cat, level, margin=mg, **ol_inputs),
                                              expected, spec_obj)
        for mth in order:
            cand = attempt(mth, mg, targets, tnotes)
            if cand is None:
                continue
            if chosen is None or cand["score"] > chosen["score"]:
                chosen = cand
            if accepted(cand):
                break
        if accepted(chosen):
            break
    if robust and accepted(chosen):
        stages.mark("robust_choice")
        chosen = _robust_choice(chosen, attempt, accepted, model, limits, spec_obj, cls, cat, level, loop_options,
                                attempts, method=method, plants=_robust_plants(model, robust_models, robust_seed, robust_rel)
                                if robust_models else None, seed=robust_seed, rel=robust_rel)
    stages.mark("assembly")
    if chosen is None:
        raise FbwhqError(f"{model.id}: no synthesis method produced a controller: "
                         + "; ".join(a.get("error", "") or a.get("status", "") for a in attempts))
    mth, res, met, cl, g, assess, loop = (chosen[k] for k in ("method", "res", "levels_met", "cl", "gate", "assess",
                                                                "loop"))
    used_margin, tnotes = chosen["margin"], chosen["tnotes"]
    ctl = res.controller
    A_cl = loop.closed_loop()
    names = list(loop.states)
    _, B_r = loop.closed_loop_with_commands()
    B_cl = np.zeros((A_cl.shape[0], len(model.inputs)))
    for j, i in enumerate(loop.inputs):
        B_cl[:, list(model.inputs).index(i)] = B_r[:, j]
    gain = _state_gain(res)
    architecture = None if ctl.architecture is None else ctl.architecture.to_dict()
    by_name = None if ctl.gains is None else dict(ctl.gains)
    target_met = bool(met and g.passed and gate)

    close = _checks.closed_loop_fn(model, ctl, limits, loop_options)   # aircraft_loop(...).closed_loop() of A

    reasons = []
    every = ("every mode and the CAP" if tuple(model.states) == CANONICAL_STATES else
             f"every mode of the 4-state {_axis(model)} model ({', '.join(_checks.expected_levels({}, expected))})")
    if target_met:
        reasons.append(f"{every} at Level {level} or better after {mth}, and the acceptance gate "
                       f"passed ({len(g.checks)} checks)")
    else:
        if not gate:
            reasons.append("gate not applied (--no-gate, research only): target_met is false; the gate's checks "
                           "are reported below and in 'gate'")
        if met:
            reasons.append(f"{every} at Level {level} or better after {mth}")
        else:
            for k_, v in _checks.expected_levels(cl.assessment.levels, expected).items():
                if v is None or v > level:
                    gr = cl.assessment.grades.get(k_)
                    if gr is None:
                        reasons.append(f"{k_}: not graded (absent from the closed-loop grades)")
                        continue
                    c = gr.criterion or {}
                    reasons.append(f"{k_}: closed-loop level {level_text(v)}; criterion {c.get('quantity')} "
                                   f"(min {c.get('min')}, max {c.get('max')}) value {gr.value}, shortfall {gr.margin} "
                                   f"({c.get('source', '')})")
        for c in g.checks:
            if not c.passed and not c.name.startswith(("level:", "graded:")):
                reasons.append(f"gate {c.name}: {c.sentence}")
        if not met:
            for a in attempts:
                for vio in a.get("violations", [])[:3]:
                    reasons.append(f"{a['method']}: {vio}")
            reasons += [f"limitation: {n}" for n in tnotes]
            ctl_rec = getattr(res.details, "records", None)
            if isinstance(ctl_rec, dict):
                for mode, rec in ctl_rec.items():
                    if isinstance(rec, dict) and str(rec.get("controllability", "")).startswith("uncontrollable"):
                        reasons.append(f"limitation: {mode} is uncontrollable from the inputs {list(model.inputs)}")

    limit_checks = _checks.limit_checks(limits, cl, gain, model)
    margins = _checks.margin_summary(assess.margins)
    notes = list(tnotes) + list(cl.notes) + list(chosen["loop_notes"]) + _gain_sign_notes(ctl, model)
    if chosen.get("robust_note"):
        notes.append(chosen["robust_note"])
    if method == "auto" and not accepted(chosen):
        notes.append("auto: no method met the levels and passed the gate; kept the best (levels met, then most "
                     f"gate checks passed, then simultaneous disk margin): {mth}")
    if used_margin != margin:
        notes.append(f"no method reached margin {margin} with the gate passed; designed with margin {used_margin}")
    out = DesignResult(case=model.id, method=mth, target=target, target_met=target_met, model=model, gain=gain,
                       A_cl=A_cl, A_cl_states=names, B_cl=B_cl, open_loop=ol, closed_loop=cl, reasons=reasons,
                       margins=margins, robustness={}, responses={}, manoeuvre={},
                       limits=limit_checks, attempts=attempts, architecture=architecture, gains_by_name=by_name,
                       notes=notes, margin=used_margin, synthesis=res, levels_met=bool(met), gate=g,
                       gate_applied=bool(gate), loop=loop, assessment=assess)
    if not checks:
        stages.mark(None)
        return dataclasses.replace(out, timings=stages.rounded())
    eight = tuple(model.states) == CANONICAL_STATES  # issue 12: command path + equivalent-system grading
    stages.mark("step_responses")
    responses = _checks.step_responses(model, A_cl, B_cl, names)
    stages.mark("robustness")
    robustness = _checks.robustness(model, ctl, limits, spec_obj, cls, cat, level,
                                    n=robustness_samples or _checks.N_ROBUST, seed=robustness_seed,
                                    rel=robust_rel, loop_options=loop_options)
    robustness["aim"] = ROBUST_AIM  # the fraction below which the text cautions (docs/design.md, item 8)
    if robust:
        robustness["robust_design"] = {
            "design_samples": ROBUST_DESIGN_SAMPLES, "design_seed": robust_seed, "aim": ROBUST_AIM,
            "multi_point_models": robust_models + 1, "kept": chosen["record"]["method"],
            "note": "candidates judged on design samples (seed design_seed) and multi-point vertices of the "
                    "same box; the fraction above is on fresh samples (another seed)"}
    stages.mark("manoeuvre")
    manoeuvre = _checks.manoeuvre(model, cg_partner, close, names, spec_obj, cls, cat, level)
    if eight:  # issue 12: it reads the controller, grades, target, reasons and notes, none of the checks above
        stages.mark("command_path")
        out = command_path_step(out, model)
    stages.mark(None)
    out = dataclasses.replace(out, robustness=robustness, responses=responses, manoeuvre=manoeuvre,
                              timings=stages.rounded())
    if not eight:  # issue 17: a 4-state pitch or yaw damper
        why = ("command path and equivalent-system (LOES) grading not applied: they are built for the 8-state "
               f"model (pitch and roll stick), this is a 4-state {_axis(model)} model; target_met is the modal "
               "target and the gate")
        return dataclasses.replace(out, reasons=list(out.reasons) + [why], notes=list(out.notes) + [f"command path: {why}"])
    return out


def _axis(model) -> str:
    """``"longitudinal"``, ``"lateral"`` or ``"8-state"``: which airframe a model is."""
    return ("8-state" if tuple(model.states) == CANONICAL_STATES else
            "longitudinal" if tuple(model.states) == LONGITUDINAL_STATES else "lateral")


def _gain_sign_notes(ctl, model) -> list:
    """The structured gains' signs against the physical expectation (fbwhq.synthesis.structured.gain_sign_check)."""
    if ctl.gains is None or ctl.architecture is None:
        return []
    from ..synthesis.structured import gain_sign_check

    chk = gain_sign_check(ctl.architecture, ctl.gains, model.B, model.states, model.inputs)
    return [f"gain sign: {x}" for x in chk["sentences"]] + (
        [] if chk["consistent"] else [f"gain signs: {', '.join(chk['inconsistent'])} of the physically unexpected sign"])
