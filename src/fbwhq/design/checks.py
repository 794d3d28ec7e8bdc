"""The loop checks of a design, each behind one function so it can be replaced on its own.

* :func:`closed_loop_assessment` - name and grade the closed-loop modes with the open loop's spec;
* :func:`loop_margins` - loop-at-a-time gain, phase and disk margins at each actuator input;
* :func:`step_responses` - open- vs closed-loop steps of a few channels;
* :func:`robustness` - seeded Monte Carlo over the uncertainty model of :mod:`fbwhq.loops.robustness`;
* :func:`aircraft_loop`, :func:`gate_of` - the loop with the aircraft's actuators and the acceptance gate;
* :func:`manoeuvre` - closed-loop manoeuvre points of a c.g. pair and the c.g. range of the target;
* :func:`deflection_check`, :func:`limit_checks` - deflections and actuator bandwidth.

All of them take the loop as matrices (or a ``close(A_plant) -> A_cl`` function built from
:func:`fbwhq.synthesis.close_loop`), never a synthesis method's own result.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..analysis import MODE_ORDER
from ..core.constants import LN2
from ..grading import grade_modes
from ..model import CANONICAL_STATES, LinearModel

__all__ = ["ClosedLoop", "closed_loop_assessment", "loop_margins", "margin_summary", "step_responses", "robustness",
           "robust_verdict", "robust_verdicts", "manoeuvre", "deflection_check", "min_disk_margin", "limit_checks", "aircraft_loop", "gate_of",
           "levels_met", "expected_levels", "expected_modes", "level_reasons", "EXPECTED_MODES", "N_ROBUST"]

#: Monte Carlo samples of the design's robustness check (the seed: fbwhq.loops.robustness.DEFAULT_SEED)
N_ROBUST = 200
STEP_CHANNELS = (("q", "elevon_sym", "pitch rate q [rad/s] to pitch elevon"),
                 ("p", "elevon_diff", "roll rate p [rad/s] to roll elevon"),
                 ("phi", "elevon_diff", "bank phi [rad] to roll elevon"),
                 ("beta", "rudder", "sideslip beta [rad] to rudder"))



@dataclass(frozen=True, eq=False)
class ClosedLoop:
    modes: dict
    assessment: object
    notes: list


def closed_loop_assessment(A_cl, names, model: LinearModel, spec, aircraft_class, category, *,
                           eig=None) -> ClosedLoop:
    """Name and grade the closed-loop modes with the spec that graded the open loop.

    The eigenvalues are those of ``numpy.linalg.eigvals(A_cl)``; augmented states (actuators,
    washout filters) are named and their modes reported, never dropped. ``eig``: ``(w, vl, vr)`` of
    ``A_cl`` for the participation from eigenvectors (:func:`fbwhq.core.naming.closed_loop_groups`; the
    robustness samples), the eigenvalues are then ``w``.
    """
    from ..synthesis.targets import closed_loop_modes

    modes, notes = closed_loop_modes(np.asarray(A_cl, float), list(names), return_notes=True, eig=eig)
    air = {k: v for k, v in modes.items() if k in MODE_ORDER}
    a = grade_modes(air, spec, aircraft_class=aircraft_class, category=category, A=np.asarray(A_cl, float),
                    states=list(names), speed=model.condition.speed, case=model.id, n_alpha_=_airframe_n_alpha(model))
    return ClosedLoop(modes=modes, assessment=a, notes=list(notes))


def _airframe_n_alpha(model: LinearModel):
    """The n/alpha the closed-loop CAP is graded with [g/rad]: the airframe's (open-loop Z_w; feedback of w to the
    elevon changes the closed-loop w'/w entry, not the lift the airframe develops per unit angle of attack); the
    condition's own where given; None for a model without w (a lateral 4-state model: no CAP)."""
    from ..core.cap import n_alpha

    na = model.condition.n_alpha
    if na is None and model.condition.speed is not None and "w" in model.states:
        na = n_alpha(float(model.A[model.index("w"), model.index("w")]), model.condition.speed)
    return na


def _fin(x):
    return None if x is None or not math.isfinite(float(x)) else float(x)


def loop_margins(loop) -> dict:
    """:func:`margin_summary` of :func:`fbwhq.loops.margins_at_inputs` on ``loop`` (a LoopAtInputs)."""
    from ..loops.margins import margins_at_inputs

    return margin_summary(margins_at_inputs(loop))


def margin_summary(rep) -> dict:
    """Margins of a :class:`fbwhq.loops.MarginReport` for the design JSON:
    per input a flat summary (what tables print) plus the full record (``detail``), and the
    simultaneous (multi-loop) disk margin. Conventions: docs/loops.md.

    Per input ``k`` (loop ``k`` broken, the others closed):

    * ``gain_margin_up_dB`` / ``_frequency``: the smallest gain *increase* that destabilises (+dB), null and
      ``gain_margin_up_infinite`` true when none does;
    * ``gain_margin_down_dB`` / ``_frequency``: the largest gain *reduction* that destabilises (-dB; exists
      for loops with unstable open-loop poles or conditionally stable loops), null and infinite otherwise;
    * ``gain_margin_dB``: the smaller of the two in |dB| (what the 6 dB floor is checked against), null = infinite;
    * ``phase_margin_deg`` at ``gain_crossover_frequency`` (|L| = 1): ``angle L + 180 deg`` wrapped to
      (-180, 180], positive = room for extra phase lag; the crossover of smallest |PM|; null = no crossover;
    * ``delay_margin_s``: the smallest pure delay that destabilises the loop, null = infinite;
    * ``disk_margin``: the balanced (skew 0) loop-at-a-time disk margin alpha, at ``disk_margin_frequency``.
    """
    loops = {}
    for k, m in rep.loops.items():
        loops[k] = {
            "gain_margin_dB": _fin(m.gain_margin_dB),
            "gain_margin_up_dB": _fin(m.gain_up_dB), "gain_margin_up_factor": _fin(m.gain_up),
            "gain_margin_up_frequency": _fin(m.gain_up_frequency), "gain_margin_up_infinite": math.isinf(m.gain_up),
            "gain_margin_down_dB": _fin(m.gain_down_dB), "gain_margin_down_factor": float(m.gain_down),
            "gain_margin_down_frequency": _fin(m.gain_down_frequency),
            "gain_margin_down_infinite": not m.gain_down > 0,
            "phase_margin_deg": _fin(m.phase_margin_deg), "gain_crossover_frequency": _fin(m.phase_crossover_frequency),
            "phase_margin_infinite": math.isinf(m.phase_margin_deg),
            "phase_crossover_frequencies": [float(w) for w, _ in m.phase_crossovers],
            "delay_margin_s": _fin(m.delay_margin), "delay_margin_infinite": math.isinf(m.delay_margin),
            "disk_margin": float(m.disk_margin), "disk_margin_frequency": _fin(m.disk_margin_frequency),
            "closed_loop_stable": bool(m.closed_loop_stable),
            "detail": m.to_dict()}
    mm = rep.to_dict()["multiloop_disk_margin"]
    return {"loops": loops, "simultaneous_disk_margin": mm.get("alpha"),
            "simultaneous_disk_margin_frequency": mm.get("frequency"), "multiloop": mm,
            "min_loop_disk_margin": float(rep.min_loop_disk_margin()),
            "frequency_range": list(rep.frequency_range),
            "method": "fbwhq.loops.margins_at_inputs on loop_at_inputs: loop at a time at each actuator input "
                      "(the other loops closed), and all inputs at once (mu upper bound of S - I/2)",
            "conventions": "gain margins both ways (up = +dB increase, down = -dB reduction); PM = angle L(jw_gc) "
                           "+ 180 deg, positive = room for lag; null with *_infinite true = infinite (no crossing "
                           "up to the searched frequency, frequency_range [rad/s]); see docs/loops.md"}


def _output_row(name, names, speed):
    c = np.zeros(len(names))
    if name == "beta":
        c[names.index("v")] = 1.0 / speed
    else:
        c[names.index(name)] = 1.0
    return c


def step_responses(model, A_cl, B_cl, names, t_end=20.0, *, batched: bool = True) -> dict:
    """Unit steps at the actuator inputs, open vs closed loop, for plotting; step metrics only where a
    steady state exists (:func:`fbwhq.loops.responses.step_metrics`), else ``metrics: null`` and the reason.
    The steps of each system by the discretisation of :func:`control.step_response` (exact first-order hold)
    for all its inputs at once (:func:`fbwhq.loops.responses._lti_foh`); ``batched`` False: one
    :func:`control.step_response` per channel (the reference, tests/test_checks_perf.py)."""
    import control  # noqa: PLC0415

    from ..loops.responses import _lti_foh, step_metrics

    out = {}
    t = np.linspace(0.0, t_end, 801)
    states = {}
    if batched:  # every input column of the open and the closed loop stepped at once
        for tag, A, B in (("open", model.A, model.B), ("closed", A_cl, B_cl)):
            B = np.asarray(B, float)
            states[tag] = _lti_foh(np.asarray(A, float), B, np.ones((B.shape[1], len(t))), t[1] - t[0])
    for out_name, inp, label in STEP_CHANNELS:
        if inp not in model.inputs or (out_name == "beta" and not model.condition.speed):
            continue
        j = model.inputs.index(inp)
        entry = {"label": label, "input": inp, "output": out_name, "t": t.tolist()}
        for tag, A, B, nm in (("open", model.A, model.B, list(model.states)), ("closed", A_cl, B_cl, names)):
            row = _output_row(out_name, nm, model.condition.speed)
            if batched:
                y = states[tag][:, :, j] @ row
            else:
                sys = control.ss(A, B[:, [j]], row[None, :], 0.0)
                y = control.step_response(sys, T=t).outputs.reshape(-1)
            stable = bool(np.all(np.linalg.eigvals(A).real < 0))
            # metrics only where a steady state exists (fbwhq.loops.responses.step_metrics): else null + reason
            y_ss = None
            if stable:
                c = _output_row(out_name, nm, model.condition.speed)
                y_ss = float(c @ np.linalg.solve(-np.asarray(A, float), np.asarray(B, float)[:, j]))
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore", RuntimeWarning)
                info = step_metrics(t, y, y_ss)
            entry[tag] = {"y": y.tolist(), "stable": stable, **info}
        out[f"{out_name}/{inp}"] = entry
    return out


def manoeuvre(model, partner, closed_fn, names, spec, cls, cat, level) -> dict:
    """Closed-loop manoeuvre points of the c.g. pair (``model``, ``partner``: the same flight
    condition at another c.g.) with the gains held fixed, and the c.g. range over which the target
    level holds (grid over the interpolated matrices). ``partner`` None: no pair, nothing computed."""
    from ..manoeuvre import exact_points

    if partner is None:
        return {"note": "no c.g. partner case"}
    a, b = sorted([model, partner], key=lambda m: m.condition.cg)
    x1, x2 = a.condition.cg, b.condition.cg
    dA = (b.A - a.A) / (x2 - x1)
    res = {"pair": [a.id, b.id], "cg": [x1, x2]}
    ol = exact_points(a, b)
    res["open_loop"] = [p.to_dict() for p in ol]
    if names == list(CANONICAL_STATES):
        Acl_a, Acl_b = closed_fn(a.A), closed_fn(b.A)
        cl = exact_points(a.replace(A=Acl_a), b.replace(A=Acl_b))
        res["closed_loop"] = [p.to_dict() for p in cl]
    else:
        res["closed_loop_note"] = "exact points need canonical states; the range below covers the augmented loop"
    xs = np.unique(np.concatenate([np.round(np.linspace(x1 - 0.25, x2 + 0.25, 41), 6), [x1, x2]]))
    ok = np.array(_target_on_grid(a, x1, dA, xs, closed_fn, names, spec, cls, cat, level))
    if ok.any():
        idx = np.nonzero(ok)[0]
        res["target_cg_range"] = [float(xs[idx[0]]), float(xs[idx[-1]])]
        res["target_cg_range_contiguous"] = bool(np.all(ok[idx[0]:idx[-1] + 1]))
    else:
        res["target_cg_range"] = None
    res["cg_grid"] = {"from": float(x1 - 0.25), "to": float(x2 + 0.25), "points": int(len(xs)),
                      "note": "A(x) interpolated/extrapolated linearly between the pair, gains held fixed"}
    return res


#: Condition number of the eigenvector matrix up to which the c.g. grid of :func:`manoeuvre` names modes from
#: eigenvectors (``v w^H`` = the spectral projector of a simple eigenvalue); above it, the Schur namer.
GRID_EIG_COND = 1e6


def _target_on_grid(a, x1, dA, xs, closed_fn, names, spec, cls, cat, level, *, batched: bool = True,
                    fast: bool = True) -> list:
    """Per c.g. ``x`` of ``xs``: every graded mode of the closed loop ``closed_fn(A(x))``, ``A(x) = a.A + (x - x1)
    dA``, at ``level`` or better. The modes are named point by point (:func:`closed_loop_modes`; participation
    from the eigenvectors of one batched ``eig`` where they are well conditioned, :data:`GRID_EIG_COND`, else the
    Schur projectors of :func:`closed_loop_assessment`), the grading batched over the grid
    (:func:`_batched_levels`); ``batched``
    False, or a point whose batched path raises: :func:`closed_loop_assessment` per point (the reference).

    ``fast`` (with ``batched``): the points with well-conditioned eigenvectors named and graded together by
    :func:`_fast_levels` (the levels :func:`_mode_rows` + :func:`_batched_levels` give, as for the robustness
    samples; the model of each point is ``a`` with the plant ``A(x)``, what ``_airframe_n_alpha(a.replace(A=A(x)))``
    reads); the points it leaves, and the Schur-named ones, by :func:`_mode_rows` as before. ``fast=False``: every
    point by :func:`_mode_rows` (the path of session 5; tests/test_checks_speed.py compares them)."""
    from ..grading import _load_spec

    spec_obj = _load_spec(spec)

    def exact(k):
        A_x = a.A + (xs[k] - x1) * dA
        cl = closed_loop_assessment(closed_fn(A_x), names, a.replace(A=A_x), spec_obj, cls, cat)
        return all(v is not None and v <= level for v in cl.assessment.levels.values())

    if not batched:
        return [exact(k) for k in range(len(xs))]
    rows, ok = [], {}
    A_xs = [a.A + (x - x1) * dA for x in xs]
    try:
        A_cls = [np.asarray(closed_fn(A_x), float) for A_x in A_xs]
        eigs = _eig_stack(np.array(A_cls))
    except Exception:  # noqa: BLE001 -- every point on the exact path
        return [exact(k) for k in range(len(xs))]
    todo, items = [], []
    # cond(V) of every point's eigenvectors (one batched SVD: numpy.linalg.cond runs the same LAPACK call per matrix)
    vs = [k for k, e in enumerate(eigs) if e is not None and not isinstance(e, Exception)]
    conds = dict(zip(vs, np.linalg.cond(np.array([eigs[k][2] for k in vs])))) if vs else {}
    for k in range(len(xs)):
        # participation from the eigenvectors where they are well conditioned (mathematically the spectral
        # projectors of closed_loop_assessment's Schur namer), the Schur namer itself elsewhere
        e = eigs[k]
        if isinstance(e, Exception) or (e is not None and conds[k] > GRID_EIG_COND):
            e = None
        if fast and e is not None:
            items.append((k, A_cls[k], list(names), a, A_xs[k], e))
        else:
            todo.append((k, e))
    if items:  # named and graded together; the points _fast_levels leaves go to _mode_rows below
        lv_fast, _, left = _fast_levels(spec_obj, cls, cat, items)
        for k, lv in lv_fast.items():
            ok[k] = all(v is not None and v <= level for v in lv.values())
        eig_of = {it[0]: it[5] for it in items}
        todo = sorted(todo + [(k, eig_of[k]) for k in left], key=lambda t: t[0])
    for k, e in todo:
        try:
            _, vals, arr = _mode_rows(A_cls[k], list(names), a.replace(A=A_xs[k]), spec_obj, eig=e)
            rows.append((k, vals, arr))
        except Exception:  # noqa: BLE001 -- this point on the exact path (which raises or not)
            ok[k] = exact(k)
    levels, failed = _batched_levels(spec_obj, cls, cat, rows)
    for k, _, _ in rows:
        ok[k] = exact(k) if k in failed else all(v is not None and v <= level for v in levels[k].values())
    return [ok[k] for k in range(len(xs))]


def deflection_check(model, K, limits):
    """Worst-case deflection of each input for states at their largest acceptable values [rad]."""
    from ..synthesis.lqr import default_state_max

    smax = default_state_max(list(model.states), model.condition.speed)
    xs = np.array([smax[s] for s in model.states])
    dem = {i: float(np.sum(np.abs(K[j]) * xs)) for j, i in enumerate(model.inputs)}
    lim = limits.get("deflection_by_input") or {}
    return dem, {i: bool(dem[i] <= lim.get(i, np.inf)) for i in model.inputs}


def min_disk_margin(loops: dict) -> float:
    """Smallest loop-at-a-time disk margin of :func:`margin_summary`'s ``loops``."""
    vals = [v.get("disk_margin") for v in loops.values()]
    vals = [v for v in vals if v is not None and np.isfinite(v)]
    return min(vals) if vals else float("nan")


def limit_checks(limits: dict, closed_loop, gain, model) -> dict:
    """``limits`` plus the fastest closed-loop airframe root against the actuator bandwidth and, for
    a state gain, the deflection demand at Bryson's state maxima against the deflection limits."""
    out = dict(limits)
    air = [z for k_, m_ in closed_loop.modes.items() if k_ in MODE_ORDER for z in m_.eigenvalues]
    if limits.get("bandwidth") and air:
        fast = max(abs(z) for z in air)
        out["fastest_airframe_root"] = float(fast)
        out["bandwidth_ok"] = bool(fast < limits["bandwidth"])
    if gain is not None and limits.get("deflection_by_input"):
        dem, ok_ = deflection_check(model, gain, limits)
        out["deflection_demand_at_state_max"] = dem
        out["deflection_ok"] = ok_
        out["deflection_note"] = ("sum over states of |K_ij| x_max,j with Bryson's x_max "
                                  "(fbwhq.synthesis.lqr.default_state_max), against the deflection limit")
    return out


# ------------------------------------------------------------------ the real aircraft's loop and the gate
#: The modes every closed loop must grade (alternatives: a coupled roll-spiral mode graded by its own
#: criterion stands in for roll and spiral).
EXPECTED_MODES = ("phugoid", "short_period", "cap", "dutch_roll", ("roll", "roll_spiral"), ("spiral", "roll_spiral"))


def expected_modes(states) -> tuple:
    """The :data:`EXPECTED_MODES` groups that exist for an airframe with ``states``: all of them for the
    8-state model; the longitudinal ones (phugoid, short period, CAP) for a 4-state longitudinal model,
    the lateral ones (Dutch roll, roll, spiral) for a 4-state lateral one (helper "ux", issue 17)."""
    from ..core.constants import LATERAL_MODES, LATERAL_STATES, LONGITUDINAL_MODES, LONGITUDINAL_STATES

    have = ((LONGITUDINAL_MODES + ("cap",)) if all(s in states for s in LONGITUDINAL_STATES) else ()) + (
        LATERAL_MODES if all(s in states for s in LATERAL_STATES) else ())
    return tuple(g for g in EXPECTED_MODES if (g if isinstance(g, str) else g[0]) in have)


def aircraft_loop(model: LinearModel, controller, limits: dict, *, delays=None, sensors=None, sample_rate=None,
                  pade_order: int = 2):
    """The loop of ``controller`` on ``model`` broken at the actuator inputs, with the aircraft's real
    actuators: a :class:`fbwhq.loops.LoopAtInputs`.

    Where the controller models an actuator (``actuator:<input>``) it is kept at the case's bandwidth;
    where it has none (state feedback from ``place``, ``lqr``, ``lmi``) a first-order actuator of the
    case's bandwidth (``[input_limits]``; default :data:`fbwhq.synthesis.contract.DEFAULT_BANDWIDTH`) is
    inserted at that input; washouts are kept; ``delays`` [s] (per input or one for all), ``sensors`` [s]
    (first-order lag per plant state) and ``sample_rate`` [Hz] (zero-order hold as T/2 delay) are added
    as :meth:`fbwhq.loops.LoopAtInputs.from_state_feedback` models them. Returns ``(loop, notes)``.
    """
    from ..errors import FbwhqError
    from ..loops.broken import LoopAtInputs
    from ..synthesis.contract import DEFAULT_BANDWIDTH, loop_at_inputs

    ctl = controller.for_plant(model)
    base = loop_at_inputs(model, ctl)
    lim = model.extra.get("input_limits", {}) or {}
    notes = []
    act, wash = {}, {}
    for i, s in enumerate(ctl.states):
        if s.startswith("actuator:"):
            act[s.split(":", 1)[1]] = -float(ctl.A[i, i])
        elif s.startswith("washout:"):
            wash[s.split(":", 1)[1]] = -1.0 / float(ctl.A[i, i])
        else:
            raise FbwhqError(f"controller state {s!r}: expected 'actuator:<input>' or 'washout:<state>' to rebuild "
                             "the aircraft's loop")
    for u in ctl.inputs:
        bw = (lim.get(u) or {}).get("bandwidth") if isinstance(lim.get(u), dict) else None
        if u not in act:
            act[u] = float(bw) if bw else DEFAULT_BANDWIDTH
            notes.append(f"{u}: first-order actuator {act[u]:g} rad/s added at the input "
                         + ("(the case's [input_limits])" if bw else "(no bandwidth given: default)")
                         + " - the synthesis did not model it")
        elif bw and abs(act[u] - float(bw)) > 1e-9 * bw:
            notes.append(f"{u}: the controller's actuator {act[u]:g} rad/s replaced by the case's {float(bw):g} rad/s")
            act[u] = float(bw)
    loop = LoopAtInputs.from_state_feedback(model.A, model.B, model.states, model.inputs, base.C,
                                            gain_states=list(base.states), loop_inputs=list(ctl.inputs),
                                            actuators=act, washouts=wash or None, sensors=sensors, delays=delays,
                                            pade_order=pade_order, sample_rate=sample_rate)
    if not ctl.states or (not delays and not sensors and sample_rate is None and not notes):
        # with nothing added, the rebuilt loop must be the controller's own loop
        # (comparable only with as many states: a state feedback gets actuators added, nothing to compare)
        if len(base.states) == len(loop.states):
            e1 = np.sort_complex(np.linalg.eigvals(base.closed_loop()))
            e2 = np.sort_complex(np.linalg.eigvals(loop.closed_loop()))
            if not np.allclose(e1, e2, rtol=1e-7, atol=1e-9):
                raise AssertionError("aircraft_loop: the rebuilt loop does not reproduce the controller's loop")
    return loop, notes


def level_reasons(assessment) -> dict:
    """mode -> why it was not graded (for modes with level None)."""
    out = {}
    for k, v in assessment.levels.items():
        if v is None:
            g = assessment.grades.get(k)
            why = [str(getattr(g, "status", "") or "")] + [str(n) for n in (getattr(g, "notes", None) or [])]
            out[k] = "; ".join(x for x in why if x) or "not graded"
    return out


def gate_of(model: LinearModel, loop, cl: ClosedLoop, level: int, limits: dict, *, scenarios=None):
    """:func:`fbwhq.loops.gate.acceptance_gate` on the aircraft's loop ``loop`` with the closed-loop grades
    ``cl`` (of ``loop.closed_loop()``), the case's deflection and rate limits and actuator bandwidth."""
    from ..loops.gate import acceptance_gate

    exp = expected_modes(model.states)
    keep = {a for g in exp for a in ((g,) if isinstance(g, str) else g)}  # a 4-state model: its own modes only
    return acceptance_gate(loop, levels={k: v for k, v in cl.assessment.levels.items() if k in keep}, level_reasons=level_reasons(cl.assessment),
                           target=level, plant_A=model.A, speed=model.condition.speed,
                           deflection_limits=limits.get("deflection_by_input") or {},
                           rate_limits=limits.get("rate_by_input") or {}, bandwidth=limits.get("bandwidth"),
                           scenarios=scenarios, expected_modes=exp)


def expected_levels(levels: dict, expected=EXPECTED_MODES) -> dict:
    """``levels`` of the ``expected`` modes (default :data:`EXPECTED_MODES`; :func:`expected_modes` for a
    4-state model), each present (a missing one: None = not graded); other modes left out."""
    keep, groups = _expected_sets(expected)
    out = {k: v for k, v in levels.items() if k in keep}
    for alts in groups:
        if not any(a in out for a in alts):
            out[alts[0]] = None
    return out


_EXPECTED_SETS: dict = {}


def _expected_sets(expected) -> tuple:
    """``(set of every mode name in expected, each group as a tuple of alternatives)`` for :func:`expected_levels`
    (kept per ``expected`` tuple: the robustness check asks for the same groups for every sample)."""
    try:
        got = _EXPECTED_SETS.get(expected)
    except TypeError:   # not hashable (a list): computed each time
        got, expected_key = None, None
    else:
        expected_key = expected
    if got is None:
        groups = tuple((g,) if isinstance(g, str) else tuple(g) for g in expected)
        got = (frozenset(a for alts in groups for a in alts), groups)
        if expected_key is not None:
            _EXPECTED_SETS[expected_key] = got
    return got


def levels_met(levels: dict, level: int, expected=EXPECTED_MODES) -> bool:
    lv = expected_levels(levels, EXPECTED_MODES if expected is None else expected)
    return bool(lv) and all(v is not None and v <= level for v in lv.values())


def _eig_vectors(A):
    """``(w, vl, vr)`` of ``A`` (right vectors of ``numpy.linalg.eig``, left ones from their inverse) for the
    participation from eigenvectors in the robustness samples; None when the vector matrix is singular (the
    namer then uses its Schur projectors)."""
    w, vr = np.linalg.eig(np.asarray(A, float))
    try:
        vlh = np.linalg.inv(vr)
    except np.linalg.LinAlgError:
        return None
    return (w, vlh.conj().T, vr) if np.all(np.isfinite(vlh)) else None


def robust_verdict(model: LinearModel, controller, limits, spec, cls, cat, level, loop_options=None):
    """``verdict(A, B) -> Verdict`` for :func:`fbwhq.loops.pass_fraction`: the same controller closed on the
    perturbed airframe (rebuilt for it, with the aircraft's actuators), every root stable and every expected
    mode and the CAP graded at ``level`` (not graded = failure)."""
    opts = dict(loop_options or {})
    expected = expected_modes(model.states)

    def verdict(Ap, Bp):
        pm = model.replace(A=Ap, B=Bp)
        lp, _ = aircraft_loop(pm, controller, limits, **opts)
        A_cl = lp.closed_loop()
        eig = _eig_vectors(A_cl)
        w = np.linalg.eigvals(A_cl) if eig is None else eig[0]
        cl = closed_loop_assessment(A_cl, list(lp.states), pm, spec, cls, cat, eig=eig)
        return _verdict_of(w, cl.assessment.levels, level, expected)

    return verdict


def _verdict_of(w, levels: dict, level: int, expected=None):
    """The robustness Verdict of one sample from its closed-loop eigenvalues and levels (:func:`robust_verdict`)."""
    from ..loops.robustness import Verdict

    checks = {"stable": bool(np.all(np.asarray(w).real < 0))}
    lv = expected_levels(levels, EXPECTED_MODES if expected is None else expected)
    for k, v in lv.items():
        checks[k] = None if v is None else bool(v <= level)
    worst = max((4 if v is None else v) for v in lv.values())
    return Verdict(checks=checks, score=-(worst + 10 * (not checks["stable"]) + 0.01 * sum(
        c is not True for c in checks.values())))


def _mode_rows(A_cl, names, model: LinearModel, spec_obj, eig=None):
    """``(eigenvalues, values, arrays)`` of one closed loop for :func:`_batched_levels`: the closed-loop modes
    (:func:`closed_loop_modes`; participation from the eigenvectors ``eig`` when given), the criterion inputs
    (:func:`fbwhq.grading.mode_values`, with the n/alpha :func:`closed_loop_assessment` uses) and their arrays."""
    from ..analysis import MODE_ORDER as _ORDER
    from ..core.hq import _arrays
    from ..core.quantities import graded_modes
    from ..grading import mode_values
    from ..synthesis.targets import closed_loop_modes

    w = (np.linalg.eigvals(A_cl) if eig is None else eig[0])
    modes = closed_loop_modes(A_cl, names, eig=eig)
    air = {k: v for k, v in modes.items() if k in _ORDER}
    vals = mode_values(air, A=A_cl, states=names, speed=model.condition.speed,
                       cap_convention=spec_obj.cap_convention, n_alpha_=_airframe_n_alpha(model))
    return w, vals, {name: _arrays(name, vals[name]) for name in graded_modes() if name in vals}


def _batched_levels(spec_obj, cls, cat, rows) -> tuple[dict, set]:
    """Levels of many closed loops with every graded mode graded once for all of them by
    :func:`fbwhq.core.hq.grade_mode_arrays`, the rules :func:`fbwhq.grading.grade_modes` applies to one model:
    a mode without values is not graded, ``roll_spiral`` only where the coupled oscillation exists, a mode
    without criteria not graded. ``rows``: ``[(key, values, arrays)]`` (:func:`_mode_rows`). Returns
    ``(key -> {mode: level}, keys whose grading raised)``: the levels are those of ``grade_modes`` (the keys of
    its ``levels``, the same values; tests/test_robust_batch.py, tests/test_checks_perf.py)."""
    from ..core.hq import grade_mode_arrays
    from ..core.quantities import graded_modes

    levels = {r[0]: {} for r in rows}
    by_i = {r[0]: r[2] for r in rows}
    failed = set()
    for name in graded_modes():
        groups: dict = {}
        for i, vals, arr in rows:
            if name not in vals or (name == "roll_spiral" and not vals[name].get("present")):
                continue
            groups.setdefault(tuple(sorted(arr[name])), []).append(i)
        for keys, idx in groups.items():
            try:
                stacked = {k: np.concatenate([by_i[i][name][k] for i in idx]) for k in keys}
                g = grade_mode_arrays(spec_obj, name, stacked, cls, cat)
            except Exception:  # noqa: BLE001 -- these samples on the exact path
                failed.update(idx)
                continue
            if not g.evals:
                continue  # no criterion for this class and category: not graded
            for j, i in enumerate(idx):
                levels[i][name] = int(g.level[j])
    return levels, failed


def _eig_stack(A_stack):
    """:func:`_eig_vectors` of every matrix of the stack ``A_stack`` (K, N, N) with one batched ``eig`` and one
    batched ``inv`` (numpy runs the same LAPACK routines matrix by matrix); a matrix whose vectors are singular
    or give non-finite left vectors: None, as :func:`_eig_vectors`; a matrix ``eig`` raises on: the exception."""
    A_stack = np.asarray(A_stack, float)
    try:
        w, vr = np.linalg.eig(A_stack)
        vlh = np.linalg.inv(vr)
    except np.linalg.LinAlgError:
        out = []
        for A in A_stack:  # one by one; a matrix eig cannot decompose: the exception, raised by the caller
            try:
                out.append(_eig_vectors(A))
            except Exception as err:  # noqa: BLE001
                out.append(err)
        return out
    out = []
    for k in range(len(A_stack)):
        out.append((w[k], vlh[k].conj().T, vr[k]) if np.all(np.isfinite(vlh[k])) else None)
    return out


#: :func:`_fast_levels` orders each mode's one or two roots by :func:`_root_order_small` and computes the parameters
#: of every loop's mode at once by :func:`_mode_parameter_rows` (the numbers of :func:`fbwhq.core.modes._root_order` and
#: :func:`fbwhq.core.modes.mode_parameters`, operation by operation); False: those two per mode (the reference,
#: tests/test_robust_params.py).
BATCHED_PARAMETERS = True


def _root_order_small(w, idx) -> list:
    """:func:`fbwhq.core.modes._root_order` for one or two roots without ``numpy.lexsort``: real part ascending, then
    the larger imaginary part first, ties kept in order (lexsort is stable); more roots: ``_root_order``."""
    from ..core.modes import _root_order

    idx = list(idx)
    if len(idx) == 1:
        return idx
    if len(idx) != 2:
        return _root_order(w, idx)
    a, b = w[idx[0]], w[idx[1]]
    ra, rb = float(a.real), float(b.real)
    if rb < ra or (rb == ra and -float(b.imag) < -float(a.imag)):
        return [idx[1], idx[0]]
    return idx


def _mode_parameter_rows(lam: np.ndarray) -> dict:
    """``oscillatory``, ``omega_n``, ``zeta``, ``time_constant``, ``time_to_double`` of many modes of one size, rows
    of ``lam`` (n, k), k = 1 or 2 finite roots in ``Mode.eigenvalues`` order: the numbers
    :func:`fbwhq.core.modes.mode_parameters` gives row by row (NaN for its None), the same operations on the same
    numbers (elementwise ufuncs; ``math.hypot`` for an oscillatory pair's omega_n, as the scalar form)."""
    lam = np.asarray(lam, complex)
    n, k = lam.shape
    tol = 1e-7 * np.maximum(np.max(np.abs(lam), axis=1), 1e-12)   # _cluster_tol of each row
    osc = (np.abs(lam[:, 0].imag) > tol) if k == 2 else np.zeros(n, bool)
    wn = np.full(n, np.nan)
    zeta = np.full(n, np.nan)
    gov = np.empty(n)
    decaying = np.empty(n, bool)
    if osc.any():
        sigma = lam[osc, 0].real
        om = np.abs(lam[osc, 0].imag)
        w_o = np.array([math.hypot(float(s), float(o)) for s, o in zip(sigma, om)])
        wn[osc] = w_o
        zeta[osc] = -sigma / w_o
        gov[osc] = sigma
        decaying[osc] = sigma < 0
    no = ~osc
    if no.any():
        re = np.sort(lam[no].real, axis=1)
        if k == 2:
            prod = re[:, 0] * re[:, 1]
            pos = prod > 0
            w_r = np.sqrt(np.where(pos, prod, 1.0))
            z_r = -(re[:, 0] + re[:, 1]) / (2 * w_r)
            wn[np.flatnonzero(no)[pos]] = w_r[pos]
            zeta[np.flatnonzero(no)[pos]] = z_r[pos]
        gov[no] = re[:, -1]
        decaying[no] = np.all(re < 0, axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):   # (the scalar form's inf where it overflows)
        tc = np.where(gov != 0.0, -1.0 / gov, np.nan)
        t2 = np.where(gov > 0, LN2 / gov, np.nan)
    return {"oscillatory": osc, "omega_n": wn, "zeta": zeta, "time_constant": tc, "time_to_double": t2,
            "decaying": decaying}


def _fast_levels(spec_obj, cls, cat, items) -> tuple[dict, dict, list]:
    """The levels :func:`_mode_rows` + :func:`_batched_levels` give, for many closed loops at once without building
    :class:`Mode` objects or per-sample value dicts: each loop's mode groups named as :func:`closed_loop_modes` names
    them (:func:`fbwhq.core.naming._closed_loop_groups`, the eigenvectors ``eig`` of :func:`_eig_stack`), the
    airframe modes' roots in ``Mode.eigenvalues`` order and their parameters by the same scalar
    :func:`fbwhq.core.modes.mode_parameters`; then the criterion inputs of all loops by one
    :func:`fbwhq.core.hq.mode_values_arrays` call (elementwise: the values :func:`fbwhq.grading.mode_values` gives
    row by row), ``|phi/beta|`` from the right eigenvectors of the same batched ``eig`` that
    :func:`fbwhq.grading.phi_beta` repeats per loop (the same LAPACK call on the same matrix), and every graded mode
    graded once per key set as :func:`_batched_levels` does (a Dutch roll without ``phi_beta`` is a key set of its
    own, as ``mode_values`` drops the key).

    ``items``: ``[(key, A_cl, names, model, A_plant, eig)]``: the closed loop over ``names``, a model with the
    sample's flight condition (the nominal one), the sample's plant ``A`` (for the n/alpha), ``eig`` = ``(w, vl, vr)``
    of :func:`_eig_stack` (not None).
    Returns ``(key -> {mode: level}, key -> eigenvalues, keys left to the per-loop path)``: a loop whose naming
    raises, whose names are all canonical (another namer), a mode with another number of roots, or a
    ``time_to_double <= 0`` that ``_arrays`` rejects, is left to :func:`_mode_rows` (which raises or not, as before);
    a key set whose grading raises: its loops are left too. Tested against :func:`_mode_rows` +
    :func:`_batched_levels` (tests/test_robust_speed.py)."""
    from ..core.cap import n_alpha
    from ..core.constants import GRADED, MODE_SIZES
    from ..core.hq import grade_mode_arrays, mode_values_arrays
    from ..core.modes import _root_order, mode_parameters
    from ..core.naming import _closed_loop_groups_many, _is_canonical
    from ..core.quantities import graded_modes, inputs_of

    rows, left = [], []
    # every loop's groups as _closed_loop_groups(A_cl, names, eig=eig, schur=False) names it, the loops together
    named = _closed_loop_groups_many([(it[1], it[2], it[5]) for it in items])
    for (key, A_cl, names, model, A_plant, eig), g in zip(items, named):
        try:
            if all(_is_canonical(s) for s in names):
                raise ValueError("canonical states: the open-loop namer")
            if isinstance(g, Exception):
                raise g
            w = g["eigenvalues"]
            if BATCHED_PARAMETERS and not np.isfinite(w).all():
                raise ValueError("non-finite root")   # (eig gives finite roots; the per-loop path if not)
            roots = {}
            for name, idx in g["airframe"].items():
                if name in MODE_ORDER:
                    e = w[_root_order_small(w, idx) if BATCHED_PARAMETERS else _root_order(w, idx)]
                    if len(e) != MODE_SIZES[name]:
                        raise ValueError("mode size")
                    # the parameters of all loops' modes at once below (BATCHED_PARAMETERS), else one by one
                    roots[name] = (np.asarray(e, dtype=complex), None if BATCHED_PARAMETERS else mode_parameters(e))
            pb = np.nan
            speed = model.condition.speed
            if "dutch_roll" in roots and speed is not None and "phi" in names and "v" in names:
                # fbwhq.grading.phi_beta on the right vectors of the same eig of A_cl (eig[0], eig[2])
                i = int(np.argmin(np.abs(eig[0] - roots["dutch_roll"][0][0])))
                r = eig[2][:, i]
                beta = abs(r[names.index("v")]) / speed
                pb = float(abs(r[names.index("phi")]) / beta) if beta > 0 else np.nan
            na = model.condition.n_alpha  # _airframe_n_alpha of the sample's model (A_plant, the same condition)
            if na is None and speed is not None and "w" in model.states:
                na = n_alpha(float(A_plant[model.index("w"), model.index("w")]), speed)
            if na is None and speed is not None and "w" in names:  # mode_values: -V Z_w / g of the matrix itself
                na = n_alpha(float(A_cl[names.index("w"), names.index("w")]), speed)
            rows.append((key, eig[0], roots, np.nan if na is None else float(na), pb))
        except Exception:  # noqa: BLE001 -- this loop on the per-loop path
            left.append(key)
    levels = {r[0]: {} for r in rows}
    ws = {r[0]: r[1] for r in rows}
    if not rows:
        return levels, ws, left
    n = len(rows)
    arrays = {}
    for name in MODE_ORDER:
        k = MODE_SIZES[name]
        eigv = np.full((n, k), np.nan + 0j)
        present = np.zeros(n, bool)
        osc = np.zeros(n, bool)
        par = {p: np.full(n, np.nan) for p in ("zeta", "omega_n", "time_to_double", "time_constant")}
        for j, r in enumerate(rows):
            m = r[2].get(name)
            if m is None:
                continue
            present[j] = True
            eigv[j] = m[0]
            if BATCHED_PARAMETERS:
                continue
            osc[j] = bool(m[1]["oscillatory"])
            for p in par:
                v = m[1][p]
                if v is not None:
                    par[p][j] = float(v)
        if BATCHED_PARAMETERS and present.any():
            sel = np.flatnonzero(present)
            pr = _mode_parameter_rows(eigv[sel])
            osc[sel] = pr["oscillatory"]
            for p in par:
                par[p][sel] = pr[p]
        arrays[name] = {"present": present, "oscillatory": osc, "eigenvalues": eigv, **par}
    vals = mode_values_arrays(arrays, np.array([r[3] for r in rows]), np.array([r[4] for r in rows]),
                              spec_obj.cap_convention)
    bad = set()
    groups = []
    for name in graded_modes():
        if name not in GRADED:
            continue  # (mode_values gives the GRADED modes only)
        v, graded = vals[name]
        if name == "roll_spiral":
            graded = graded & (v["present"] > 0)  # graded only where the coupled oscillation exists
        sel = np.nonzero(graded)[0]
        if not sel.size:
            continue
        if set(v) - inputs_of(name):
            bad.update(rows[j][0] for j in sel)  # _arrays would raise: the per-loop path
            continue
        if "time_to_double" in v:
            t2 = v["time_to_double"][sel]
            bad.update(rows[j][0] for j in sel[t2 <= 0.0])
        keys = sorted(v)
        if name == "dutch_roll":
            nopb = np.isnan(v["phi_beta"][sel])
            parts = [(keys, sel[~nopb]), ([x for x in keys if x != "phi_beta"], sel[nopb])]
        else:
            parts = [(keys, sel)]
        groups += [(name, ks, idx, v) for ks, idx in parts if idx.size]
    for name, ks, idx, v in groups:
        idx = np.array([j for j in idx if rows[j][0] not in bad], int)
        if not idx.size:
            continue
        try:
            g = grade_mode_arrays(spec_obj, name, {x: np.asarray(v[x], float)[idx] for x in ks}, cls, cat)
        except Exception:  # noqa: BLE001 -- these loops on the per-loop path
            bad.update(rows[j][0] for j in idx)
            continue
        if not g.evals:
            continue  # no criterion for this class and category: not graded
        for jj, j in enumerate(idx):
            levels[rows[j][0]][name] = int(g.level[jj])
    for key in bad:
        levels.pop(key, None)
        ws.pop(key, None)
    return levels, ws, left + sorted(bad, key=lambda x: x)


class _LoopTemplate:
    """The aircraft's loop of a controller that does not depend on the plant (a state feedback; a structured SAS
    whose signals do not read the plant's matrices), as a template over the perturbed airframes: :meth:`fbwhq.loops.LoopAtInputs.from_state_feedback`
    puts the plant ``A`` in the top-left block and each driven input's column of ``B`` in its actuator's column
    (every input of :func:`aircraft_loop` has an actuator) by assignment, and nothing else depends on the plant;
    so a sample's closed loop is the nominal loop with those entries assigned and closed as
    :meth:`~fbwhq.loops.LoopAtInputs.closed_loop` closes it (the same operations on the same numbers). Used only
    after it reproduced the first sample's loop bit for bit."""

    def __init__(self, loop, n, a_cols, b_cols):
        self.loop, self.n, self.a_cols, self.b_cols = loop, n, a_cols, b_cols
        self.states = loop.states
        p = loop.n_inputs
        self.BMC = loop.B @ np.linalg.solve(np.eye(p) + loop.D, loop.C)

    def closed_loop_of(self, A, B):
        X = np.array(self.loop.A)
        X[:self.n, :self.n] = A
        X[:self.n, self.a_cols] = np.asarray(B, float)[:, self.b_cols]
        return X - self.BMC

    @classmethod
    def of(cls, model, controller, limits, opts, pm, lp):
        """The template, or None where it does not apply or does not reproduce ``lp`` (the loop of ``pm``)."""
        try:
            # a controller rebuilt for the plant (for_plant) may read it (the structured SAS's n_z signal reads
            # A): then the first sample's loop gain C differs from the nominal one and no template is used
            nominal, _ = aircraft_loop(model, controller, limits, **opts)
            n = len(model.states)
            if list(nominal.states[:n]) != list(model.states):
                return None
            a_cols = [nominal.states.index(f"actuator:{u}") for u in nominal.inputs]
            b_cols = [list(model.inputs).index(u) for u in nominal.inputs]
            t = cls(nominal, n, a_cols, b_cols)
            same = (nominal.states == lp.states and np.array_equal(nominal.B, lp.B) and np.array_equal(nominal.C, lp.C)
                    and np.array_equal(nominal.D, lp.D) and np.array_equal(t.closed_loop_of(pm.A, pm.B), lp.closed_loop()))
            return t if same else None
        except Exception:  # noqa: BLE001 -- no template: every sample on the general path
            return None


def closed_loop_fn(model: LinearModel, controller, limits, loop_options=None, *, template: bool = True):
    """``close(A) -> aircraft_loop(model.replace(A=A), controller, limits, **loop_options)[0].closed_loop()`` (the
    closed loop of the same controller on the airframe ``A``, for :func:`manoeuvre`'s c.g. grid and points). With
    ``template`` (default): the nominal loop as a :class:`_LoopTemplate` with ``A`` assigned (the same operations on
    the same numbers), tried on the first call with an ``A`` other than ``model.A`` (a controller rebuilt for the plant
    that reads it then has another loop gain, and no template is used) and used after it reproduced that call's loop
    bit for bit, only for a finite ``A`` of the plant's shape; otherwise, and with ``template=False``, the loop
    rebuilt each time (tests/test_checks_speed.py)."""
    opts = dict(loop_options or {})
    state = {"tried": not template, "template": None}
    A0 = np.asarray(model.A, float)

    def close(Ap):
        A = np.asarray(Ap, float)
        t = state["template"]
        if t is not None and A.shape == (t.n, t.n) and np.isfinite(A).all():
            return t.closed_loop_of(A, model.B)
        pm = model.replace(A=A)
        lp = aircraft_loop(pm, controller, limits, **opts)[0]
        if not state["tried"] and not (A.shape == A0.shape and np.array_equal(A, A0)):
            state["tried"] = True
            state["template"] = _LoopTemplate.of(model, controller, limits, opts, pm, lp)
        return lp.closed_loop()

    return close


def robust_verdicts(model: LinearModel, controller, limits, spec, cls, cat, level, A_stack, B_stack,
                    loop_options=None, *, fast: bool = True) -> list:
    """:func:`robust_verdict` on every sample, with the grading batched. Each sample's loop (the nominal loop as a
    template where it applies, :class:`_LoopTemplate`) and all closed loops' eigen-decompositions at once
    (:func:`_eig_stack`); then (``fast``, the default) every sample's modes named and all samples' criterion inputs
    and levels computed together (:func:`_fast_levels`); a sample that path leaves, and every sample with
    ``fast=False`` (the reference, the path of session 4), by its closed-loop modes and criterion inputs one by
    one (:func:`_mode_rows`) and every graded mode graded once for those samples (:func:`_batched_levels`). A
    sample whose batched path raises is judged by :func:`robust_verdict` alone (the same exception handling as
    :func:`fbwhq.loops.pass_fraction`). The per-sample verdicts are the exact path's (tests/test_robust_batch.py;
    fast against ``fast=False``: tests/test_robust_speed.py)."""
    from ..grading import _load_spec
    from ..loops.robustness import sample_verdict

    spec_obj = _load_spec(spec)
    opts = dict(loop_options or {})
    exact = robust_verdict(model, controller, limits, spec, cls, cat, level, loop_options)
    expected = expected_modes(model.states)
    n = len(A_stack)
    out: list = [None] * n
    loops = {}
    template = None
    # every sample finite (what LinearModel checks): a templated sample's model is built only where the per-loop
    # path needs it (its condition is the nominal one, its A the sample's)
    lazy = fast and B_stack is not None and bool(np.all(np.isfinite(A_stack)) and np.all(np.isfinite(B_stack)))
    for i in range(n):
        Bp = None if B_stack is None else np.asarray(B_stack[i], float)
        try:
            if template is not None and lazy:
                loops[i] = (None, template, template.closed_loop_of(np.asarray(A_stack[i], float), Bp))
                continue
            pm = model.replace(A=np.asarray(A_stack[i], float), B=Bp)
            if template is not None:
                loops[i] = (pm, template, template.closed_loop_of(pm.A, pm.B))
                continue
            lp, _ = aircraft_loop(pm, controller, limits, **opts)
            loops[i] = (pm, lp, lp.closed_loop())
            if i == 0:
                template = _LoopTemplate.of(model, controller, limits, opts, pm, lp)
        except Exception:  # noqa: BLE001 -- this sample on the exact path (which raises or counts the error)
            out[i] = sample_verdict(exact, A_stack[i], Bp)
    # the eigen-decompositions of all closed loops of one size at once
    eigs = {}
    by_size: dict = {}
    for i, (_, _, A_cl) in loops.items():
        by_size.setdefault(A_cl.shape, []).append(i)
    for idx in by_size.values():
        for i, e in zip(idx, _eig_stack(np.array([loops[i][2] for i in idx]))):
            eigs[i] = e
    rows, ws = [], {}
    todo = list(loops)
    if fast:  # every loop with its eigenvectors named and graded together (_fast_levels); the rest below
        items = [(i, loops[i][2], list(loops[i][1].states), model, np.asarray(A_stack[i], float), eigs[i])
                 for i in todo if eigs[i] is not None and not isinstance(eigs[i], Exception)]
        lv_fast, ws_fast, left = _fast_levels(spec_obj, cls, cat, items)
        for i in lv_fast:
            out[i] = _verdict_of(ws_fast[i], lv_fast[i], level, expected)
        todo = [i for i in todo if out[i] is None]
    for i in todo:
        pm, lp, A_cl = loops[i]
        try:
            if pm is None:
                pm = model.replace(A=np.asarray(A_stack[i], float), B=np.asarray(B_stack[i], float))
            if isinstance(eigs[i], Exception):
                raise eigs[i]
            w, vals, arr = _mode_rows(A_cl, list(lp.states), pm, spec_obj, eig=eigs[i])
            rows.append((i, vals, arr))
            ws[i] = w
        except Exception:  # noqa: BLE001 -- this sample on the exact path
            out[i] = sample_verdict(exact, A_stack[i], None if B_stack is None else B_stack[i])
    levels, failed = _batched_levels(spec_obj, cls, cat, rows)
    for i, _, _ in rows:
        if i in failed:
            out[i] = sample_verdict(exact, A_stack[i], None if B_stack is None else B_stack[i])
        else:
            out[i] = _verdict_of(ws[i], levels[i], level, expected)
    return out


#: Verdicts of the last robustness calls, by the fingerprint of everything a sample's verdict depends on and the
#: seed: a later call with the same inputs and seed (e.g. the reported robustness of a design judged on design
#: samples drawn with the same seed) reuses the samples both share. Samples are drawn row by row from one
#: generator, so the first ``n`` of ``n' > n`` samples are the ``n`` samples (``UncertaintyModel.sample``).
_VERDICTS: dict = {}
_VERDICTS_KEPT = 8


def _fingerprint(model, controller, limits, spec, cls, cat, level, loop_options, extra) -> str:
    import hashlib
    import json

    h = hashlib.sha256()
    for arr in (model.A, model.B):
        a = np.ascontiguousarray(np.asarray(arr, float))
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    spec_id = spec if isinstance(spec, str) else getattr(spec, "id", None)
    if spec_id is None:
        return ""  # not identifiable: no sharing
    meta = {"states": list(model.states), "inputs": list(model.inputs), "condition": repr(model.condition),
            "controller": controller.to_dict(), "limits": limits, "spec": [spec_id, repr(spec)], "cls": cls,
            "cat": cat, "level": level, "loop_options": loop_options or {}, "extra": list(extra)}
    h.update(json.dumps(meta, sort_keys=True, default=repr).encode())
    return h.hexdigest()


def _shared_verdicts(model, controller, limits, spec, cls, cat, level, A, B, loop_options, extra) -> list:
    """:func:`robust_verdicts` of the samples ``A``, ``B`` (drawn with ``extra = (seed, rel)``), reusing the verdicts
    of a previous call with the same inputs and seed for the samples both have (:data:`_VERDICTS`)."""
    try:
        key = _fingerprint(model, controller, limits, spec, cls, cat, level, loop_options, extra)
    except Exception:  # noqa: BLE001 -- something not serialisable: no sharing
        key = ""
    A = np.asarray(A, float)
    B = None if B is None else np.asarray(B, float)
    hA, hB, have = _VERDICTS.get(key, (None, None, [])) if key else (None, None, [])
    n = len(A)
    k = min(len(have), n)
    # the shared samples must be the same samples (they are, for one seed: checked, not assumed)
    if k and not (np.array_equal(hA[:k], A[:k]) and ((B is None and hB is None) or (
            B is not None and hB is not None and np.array_equal(hB[:k], B[:k])))):
        k, have = 0, []
    new = [] if k == n else robust_verdicts(model, controller, limits, spec, cls, cat, level, A[k:],
                                            None if B is None else B[k:], loop_options)
    out = list(have[:k]) + list(new)
    if key and len(out) > len(have):
        _VERDICTS.pop(key, None)
        _VERDICTS[key] = (A.copy(), None if B is None else B.copy(), out)
        while len(_VERDICTS) > _VERDICTS_KEPT:
            _VERDICTS.pop(next(iter(_VERDICTS)))
    return out


def robustness(model: LinearModel, controller, limits, spec, cls, cat, level, *, n: int = N_ROBUST,
                      seed: int | None = None, rel: float = 0.2, loop_options=None) -> dict:
    """Fraction of ``n`` perturbed airframes (:func:`fbwhq.loops.uncertainty_from_model`: the dimensional
    aerodynamic stability and control derivatives x (1 + U(-rel, rel)), kinematic, gravity and trim-velocity
    terms held) on which the same controller keeps every mode and the CAP at ``level`` with every root stable;
    95 % Wilson interval, worst sample, most-failing criterion (docs/robustness.md)."""
    from ..loops.robustness import DEFAULT_SEED, pass_fraction_of, uncertainty_from_model

    seed = DEFAULT_SEED if seed is None else int(seed)
    um = uncertainty_from_model(model, rel=rel)
    A, B, _ = um.sample(n, seed=seed)
    r = pass_fraction_of(_shared_verdicts(model, controller, limits, spec, cls, cat, level, A, B, loop_options,
                                          (seed, rel)))
    d = r.to_dict()
    d.update({"perturbation": rel, "seed": seed, "fraction_meeting_target": r.fraction,
              "n_parameters": um.n_parameters,
              "method": "Monte Carlo over fbwhq.loops.robustness.uncertainty_from_model: each dimensional "
                        f"aerodynamic stability derivative and control derivative x U({1 - rel:g}, {1 + rel:g}) "
                        "independently; kinematic, gravity and trim-velocity terms (U0, W0, g cos theta0) held; "
                        "the same controller rebuilt for each airframe with the aircraft's actuators; a sample passes "
                        "when every root is stable and every mode and the CAP is graded at the target (not graded = "
                        "failure)",
              "uncertainty_notes": list(um.notes)})
    return d
