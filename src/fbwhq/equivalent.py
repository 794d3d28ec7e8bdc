"""Equivalent-system grading: the LOES / bandwidth quantities in the quantity table, and the
MIL-F-8785C grade of an augmented aircraft's equivalent low-order parameters (issue 12, item 4).

Importing this module registers every quantity of :data:`fbwhq.loes.LOES_QUANTITIES` in the one
quantity table (:func:`fbwhq.core.quantities.register_quantity`, system ``frequency_response``),
under the graded modes the spec files use:

=======================  ===========================================================================
``equivalent_pitch``     zeta_sp_e, omega_sp_e, inv_T_theta2_e, omega_sp_e_T_theta2, tau_e_pitch,
                         tau_e_nz, mismatch_pitch  (q/F_es LOES)
``equivalent_cap``       cap_e
``equivalent_roll``      tau_R_e, tau_e_roll, mismatch_roll  (p/F_as LOES)
``equivalent_dutch_roll`` zeta_d_e, omega_d_e, tau_e_dutch_roll, mismatch_dutch_roll (beta/F_rp LOES)
``pitch_bandwidth``      omega_bw_theta, omega_bw_gain, omega_bw_phase, omega_180, tau_p (theta/F_es)
``pitch_dropback``       dropback_ratio, q_peak_ratio  (Gibson, from the pitch LOES)
=======================  ===========================================================================

The spec loader (layer 2) cannot import this module (layer 4): :func:`fbwhq.grading.grade` and the
CLI import it, and a caller loading ``mil-std-1797a`` / ``mil-f-8785c-time-delay`` by hand imports
``fbwhq.equivalent`` first (the loader's error says so).

Which response is fitted (:func:`pilot_channels`): a model that carries a command path (a design
file's ``[command_path]`` table, :mod:`fbwhq.synthesis.command`) is fitted from its pilot inputs
``pitch_stick -> q``, ``roll_stick -> p``, ``pedals -> beta``; any other model from the plant input
with the largest effect on ``q`` (pitch), ``p`` (roll) and ``r`` (yaw), in the model's own units.
The pitch fit is the short-term form; where it is a poor fit (mismatch above the guidance) the
form with the phugoid is tried and the better kept. The roll fit likewise tries the spiral pole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from . import loes
from .core.constants import G0, LEVEL_WORSE
from .core.quantities import Quantity, TABLE, register_quantity
from .errors import FbwhqError

__all__ = ["EQUIVALENT_MODES", "PILOT_INPUTS", "pilot_channels", "equivalent_fits", "equivalent_value",
           "EquivalentAssessment", "grade_equivalent", "grade_boundaries", "point_in_boundary",
           "DEFAULT_DELAY_SPEC", "is_augmented_model"]

#: Pilot inputs of a command path (fbwhq.synthesis.command), with the response each is fitted on.
PILOT_INPUTS = {"pitch_stick": "q", "roll_stick": "p", "pedals": "beta"}
#: The time-delay spec graded beside MIL-F-8785C for augmented aircraft.
DEFAULT_DELAY_SPEC = "mil-f-8785c-time-delay"

#: graded mode -> quantities of :data:`fbwhq.loes.LOES_QUANTITIES` it may bound
EQUIVALENT_MODES = {
    "equivalent_pitch": ("zeta_sp_e", "omega_sp_e", "inv_T_theta2_e", "omega_sp_e_T_theta2", "tau_e_pitch",
                         "tau_e_nz", "mismatch_pitch"),
    "equivalent_cap": ("cap_e",),
    "equivalent_roll": ("tau_R_e", "tau_e_roll", "mismatch_roll"),
    "equivalent_dutch_roll": ("zeta_d_e", "omega_d_e", "tau_e_dutch_roll", "mismatch_dutch_roll"),
    "pitch_bandwidth": ("omega_bw_theta", "omega_bw_gain", "omega_bw_phase", "omega_180", "tau_p"),
    "pitch_dropback": ("dropback_ratio", "q_peak_ratio"),
}


class EquivalentError(FbwhqError, ValueError):
    """A model whose pilot-input responses cannot be formed (no pitch/roll/yaw input, no speed)."""


# ----------------------------------------------------------------------------- channels

def _ss_of_command_path(model, cp: Mapping[str, Any]):
    A = np.asarray(cp["A"], float)
    B = np.asarray(cp["B"], float).reshape(A.shape[0], -1)
    return A, B, list(cp["states"]), list(cp["inputs"])


def is_augmented_model(model) -> bool:
    """A closed loop (augmented states, provenance ``design``) or a model carrying a command path."""
    from .core.constants import is_augmented

    return (bool(model.extra.get("command_path")) or model.provenance == "design"
            or any(is_augmented(s) for s in model.states))


def pilot_channels(model) -> dict:
    """axis -> ``(A, B, C, D)`` single-input single-output system, with ``input``/``output`` names.

    Returns
    -------
    dict
        ``{"pitch": {...}, "theta": {...}, "roll": {...}, "dutch_roll": {...}}``, each
        ``{"system": (A, b, c, d), "input": str, "output": str, "basis": str}``; an axis that
        cannot be formed is absent with its reason under ``"_missing"``.
    """
    speed = model.condition.speed
    out: dict = {"_missing": {}}
    cp = model.extra.get("command_path") if isinstance(model.extra, dict) else None
    if cp:
        A, B, states, inputs = _ss_of_command_path(model, cp)
        basis = "command path (pilot inputs of fbwhq.synthesis.command)"
        pick = {"pitch": ("pitch_stick", "q"), "theta": ("pitch_stick", "theta"), "roll": ("roll_stick", "p"),
                "dutch_roll": ("pedals", "beta")}
    else:
        A, B, states, inputs = np.asarray(model.A, float), np.asarray(model.B, float), list(model.states), \
            list(model.inputs)
        basis = "plant input (no command path: the actuator command is the input)"
        pick = {}
        if B.size:
            B = B.reshape(A.shape[0], -1)
            used = set()
            for axis, st in (("pitch", "q"), ("roll", "p"), ("dutch_roll", "r")):
                if st not in states:
                    continue
                row = np.abs(B[states.index(st)]).copy()
                for j in used:
                    row[j] = -1.0
                if row.max() <= 0:
                    continue
                j = int(np.argmax(row))
                used.add(j)
                pick[axis] = (inputs[j], {"pitch": "q", "roll": "p", "dutch_roll": "beta"}[axis])
            if "pitch" in pick:
                pick["theta"] = (pick["pitch"][0], "theta")
    for axis in ("pitch", "theta", "roll", "dutch_roll"):
        if axis not in pick:
            out["_missing"][axis] = f"no input acting on the {axis} axis among {inputs}"
            continue
        i, o = pick[axis]
        if i not in inputs:
            out["_missing"][axis] = f"input {i!r} not among {inputs}"
            continue
        try:
            sysm = loes.model_channel(A, B, states, inputs, speed, i, o)
        except loes.LoesError as err:
            out["_missing"][axis] = str(err)
            continue
        out[axis] = {"system": sysm, "input": i, "output": o, "basis": basis}
    return out


# ----------------------------------------------------------------------------- fits (cached)

_CACHE: dict = {}
_CACHE_MAX = 64


def _key(model):
    cp = model.extra.get("command_path") if isinstance(model.extra, dict) else None
    parts = [np.asarray(model.A, float).tobytes(), np.asarray(model.B, float).tobytes(), tuple(model.states),
             tuple(model.inputs), model.condition.speed]
    if cp:
        parts += [np.asarray(cp["A"], float).tobytes(), np.asarray(cp["B"], float).tobytes()]
    return hash(tuple(parts))


#: Starts optimised per fit (fbwhq.loes.fit_loes max_starts; its default is 24): measured on the 1a
#: pilot loop, 8 starts give the same optimum as 24 for every form but dutch_roll_full, which needs 12
#: (mismatch 0.115 vs 4.18 with 8); the grading runs up to 7 fits per model.
_STARTS = {"dutch_roll_full": 12}
_STARTS_DEFAULT = 8


#: Results of one channel, keyed by the channel's reachable and observable part (:func:`_channel_key`): a
#: prefilter trial's pilot model (fbwhq.synthesis.command) changes one pilot input's column, and its other
#: channels are the first model's (their extra states cannot be reached from their input), so their fits,
#: bandwidth and dropback are those of the first model, not computed again. False = every model from scratch.
_CHANNEL_MEMO = True
_MEMO: dict = {}
#: The switches of fbwhq.loes's fast paths (part of every memo key).
_LOES_PATHS = ("_ANALYTIC", "_JOIN", "JOIN_RTOL", "_JOIN_SCREEN", "_PLANNED", "_EIG", "_SCALAR_PULSE")


def clear_caches() -> None:
    """Forget every model's fits (:func:`equivalent_fits`) and every channel's results (:data:`_CHANNEL_MEMO`)."""
    _CACHE.clear()
    _MEMO.clear()


def _structural_part(A, b, c):
    """Indices of the states that can be reached from ``b`` and seen in ``c`` through the nonzero pattern of ``A``
    (structurally: a state outside them does not take part in ``c (sI - A)^-1 b``, whatever the values)."""
    nz = np.asarray(A) != 0

    def closure(start, adj):
        seen = start.copy()
        front = start.copy()
        while front.any():
            new = adj[:, front].any(axis=1) & ~seen
            seen |= new
            front = new
        return seen
    reach = closure(np.asarray(b).reshape(-1) != 0, nz)          # x_j reached from x_i where A[j, i] != 0
    seen = closure(np.asarray(c).reshape(-1) != 0, nz.T)         # x_j seen through x_i where A[i, j] != 0
    return np.nonzero(reach & seen)[0]


def _channel_key(sysm) -> tuple:
    """Identity of a channel ``(A, b, c, d)`` by the bytes of its structural part (:func:`_structural_part`)."""
    A, b, c, d = (np.asarray(x, dtype=float) for x in sysm)
    k = _structural_part(A, b, c)
    Ar = np.ascontiguousarray(A[np.ix_(k, k)])
    return (Ar.shape, Ar.tobytes(), np.ascontiguousarray(b.reshape(-1)[k]).tobytes(),
            np.ascontiguousarray(c.reshape(-1)[k]).tobytes(), d.tobytes())


def _memo(key, compute):
    """``compute()`` once per key (:data:`_CHANNEL_MEMO`); errors are not kept (raised again each time)."""
    if not _CHANNEL_MEMO:
        return compute()
    key = (key, tuple(getattr(loes, f) for f in _LOES_PATHS))   # a reference path switched on is not served
    if key in _MEMO:
        return _MEMO[key]
    out = compute()
    if len(_MEMO) >= _CACHE_MAX:
        _MEMO.clear()
    _MEMO[key] = out
    return out


def _fit(s, form, **kw):
    key = {"spiral": "roll_spiral", "phugoid": "pitch_phugoid"}
    name = next((key[k] for k, v in kw.items() if v and k in key), form)
    opts = tuple(sorted((k, tuple(sorted(v.items())) if isinstance(v, dict) else v) for k, v in kw.items()))
    return _memo(("fit", _channel_key(s), form, opts),
                 lambda: loes.fit_loes(s, form, max_starts=_STARTS.get(name, _STARTS_DEFAULT), **kw))


def _better(a, b):
    return b if (a is None or (b is not None and b.mismatch < a.mismatch)) else a


def equivalent_fits(model) -> dict:
    """Fits and frequency-domain results of one model (computed once per model, cached).

    Returns
    -------
    dict
        ``pitch``, ``roll``, ``dutch_roll``: :class:`fbwhq.loes.LoesFit` or a reason string;
        ``bandwidth``: :class:`fbwhq.loes.BandwidthResult` or a reason; ``dropback``:
        :class:`fbwhq.loes.DropbackResult` or a reason; ``channels``: what was fitted.
    """
    k = _key(model)
    if k in _CACHE:
        return _CACHE[k]
    ch = pilot_channels(model)
    res: dict = {"channels": {a: {"input": v["input"], "output": v["output"], "basis": v["basis"]}
                              for a, v in ch.items() if a != "_missing"}}
    for axis, reason in ch["_missing"].items():
        res[{"theta": "bandwidth"}.get(axis, axis)] = reason
    if "pitch" in ch:
        s = ch["pitch"]["system"]
        try:
            f = _fit(s, "pitch")
            if not f.within_guidance:
                f = _better(f, _fit(s, "pitch", phugoid=True))
            bound = dict(zip(loes.FORMS["pitch"].params, loes.FORMS["pitch"].bounds))["inv_T_theta2"][1]
            na, V = model.condition.n_alpha, model.condition.speed
            if f.params.get("inv_T_theta2", 0.0) >= 0.99 * bound and na and V:
                # the free zero ran to its bound (T_theta2 -> 0, its phase taken up by tau): hold 1/T_theta2 at
                # the airframe's value g (n/alpha) / V = -Z_w, as is done when q/F is fitted alone
                inv = G0 * na / V
                ff = _fit(s, "pitch", phugoid=(f.form == "pitch_phugoid"), fixed={"inv_T_theta2": inv})
                res["pitch_note"] = (f"pitch fit: free 1/T_theta2 ran to its bound {bound:g} 1/s (tau_e "
                                     f"{f.params.get('tau', float('nan')):.3g} s, mismatch {f.mismatch:.3g}); refitted with "
                                     f"1/T_theta2 held at the airframe's g (n/alpha)/V = {inv:.4g} 1/s (mismatch "
                                     f"{ff.mismatch:.3g})")
                if ff.within_guidance:
                    f = ff
            res["pitch"] = f
        except loes.LoesError as err:
            res["pitch"] = f"pitch fit failed: {err}"
        pf = res["pitch"]
        if isinstance(pf, loes.LoesFit):
            try:
                res["dropback"] = _memo(("dropback", pf.form, tuple(sorted(pf.params.items()))),
                                         lambda: loes.dropback_from_loes(pf)) if pf.form == "pitch" else \
                    "dropback from the LOES needs the short-term pitch form (the phugoid form was kept)"
            except loes.LoesError as err:
                res["dropback"] = str(err)
    if "theta" in ch:
        try:
            res["bandwidth"] = _memo(("bandwidth", _channel_key(ch["theta"]["system"])),
                                     lambda: loes.pitch_bandwidth(ch["theta"]["system"]))
        except loes.LoesError as err:
            res["bandwidth"] = f"bandwidth failed: {err}"
    if "roll" in ch:
        s = ch["roll"]["system"]
        try:
            f = _fit(s, "roll")
            if not f.within_guidance:
                f = _better(f, _fit(s, "roll", spiral=True))
            if not f.within_guidance:   # the Dutch roll shows in p/F_as: the full lateral form
                f = _better(f, _fit(s, "roll_dutch"))
            if f.form == "roll_dutch" and not (math.isfinite(f.params.get("zeta_d", math.nan))
                                               and 0.0 < f.params["zeta_d"] < 1.0):
                res["roll_note"] = (f"roll fit (roll_dutch): its quadratic is not an oscillatory Dutch roll "
                                    f"(zeta_d = {f.params.get('zeta_d')}): the roll-mode label is ambiguous")
            res["roll"] = f
        except loes.LoesError as err:
            res["roll"] = f"roll fit failed: {err}"
    if "dutch_roll" in ch:
        try:
            s = ch["dutch_roll"]["system"]
            f = _fit(s, "dutch_roll")
            if not f.within_guidance:   # the roll mode shows in beta/F_rp: the full lateral form
                f = _better(f, _fit(s, "dutch_roll_full"))
            res["dutch_roll"] = f
        except loes.LoesError as err:
            res["dutch_roll"] = f"Dutch-roll fit failed: {err}"
    if len(_CACHE) >= _CACHE_MAX:
        _CACHE.clear()
    _CACHE[k] = res
    return res


_BY_NAME = {q["name"]: q for q in loes.LOES_QUANTITIES}
_RESULT_OF = {"loes:pitch": "pitch", "loes:roll": "roll", "loes:dutch_roll": "dutch_roll",
              "bandwidth:theta": "bandwidth", "dropback:q": "dropback", "loes:pitch_nz": "pitch"}


def equivalent_value(model, name: str) -> float | None:
    """Value of one LOES / bandwidth quantity of ``model`` [SI], None where not obtainable."""
    q = _BY_NAME.get(name)
    if q is None:
        raise EquivalentError(f"quantity {name!r}: expected one of {', '.join(_BY_NAME)}")
    r = equivalent_fits(model).get(_RESULT_OF[q["system"]])
    if r is None or isinstance(r, str):
        return None
    try:
        if name == "cap_e":
            v = q["function"](r, model.condition.speed)
        elif name == "tau_e_nz":
            return None   # needs the joint q, nz fit (fbwhq loes --form nz); not part of the default grading
        else:
            v = q["function"](r)
    except (KeyError, TypeError, ZeroDivisionError):
        return None
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _register() -> None:
    for mode, names in EQUIVALENT_MODES.items():
        for n in names:
            q = _BY_NAME[n]
            if n in TABLE:
                continue
            register_quantity(Quantity(n, q["unit"], "frequency_response", f"{q['doc']} ({q['system']}, fbwhq.loes)",
                                       compute=(lambda model, _n=n: equivalent_value(model, _n))), modes=(mode,))


_register()


# ----------------------------------------------------------------------------- boundaries ([[boundary]])

def point_in_boundary(x: float, y: float, points) -> bool:
    """Whether ``(x, y)`` lies in the region of a ``[[boundary]]`` curve: below its highest point in
    ``y`` and to the right of (at or above, in ``x``) the curve's leftmost crossing of the height ``y``
    (the reading stated in mil-std-1797a.toml: "to the right of ... and below ... the line")."""
    pts = [tuple(map(float, p)) for p in points]
    ys = [p[1] for p in pts]
    if not (min(ys) <= y <= max(ys)):
        return False
    xs = []
    for (x1, y1), (x2, y2) in zip(pts[:-1], pts[1:]):
        if min(y1, y2) <= y <= max(y1, y2):
            xs.append(min(x1, x2) if y1 == y2 else x1 + (y - y1) * (x2 - x1) / (y2 - y1))
    return bool(xs) and x >= min(xs)


def grade_boundaries(spec, values: Mapping[str, float | None], aircraft_class: str, category: str) -> dict:
    """Levels from the spec's ``[[boundary]]`` curves: mode -> dict(level, point, boundaries, reason).

    A point inside the Level-``L`` region (and, Levels being cumulative, inside every worse one
    given) has Level ``L``; outside every region given: the worst Level given + 1 (4 when Level 3
    is given; when only Levels 1-2 are given, 3 is reported as "3 or worse" in ``reason``).
    """
    out: dict = {}
    bnds = [b for b in getattr(spec, "boundaries", ()) if b.applies_to(aircraft_class, category)]
    for mode in dict.fromkeys(b.mode for b in bnds):
        mine = sorted((b for b in bnds if b.mode == mode), key=lambda b: b.level)
        b0 = mine[0]
        x, y = values.get(b0.x), values.get(b0.y)
        if x is None or y is None:
            out[mode] = {"level": None, "point": {b0.x: x, b0.y: y},
                         "reason": f"{b0.x} or {b0.y} not obtainable", "boundaries": [b.id for b in mine]}
            continue
        level = None
        inside = {b.level: point_in_boundary(x, y, b.points) for b in mine}
        for lv in sorted(inside):
            if all(inside[k] for k in inside if k >= lv):
                level = lv
                break
        worst = max(inside)
        note = ""
        if level is None:
            level = min(worst + 1, LEVEL_WORSE)
            if worst < 3:
                note = f"outside the Level {worst} region: Level {worst + 1} or worse (no Level 3 boundary given)"
        out[mode] = {"level": level, "point": {b0.x: x, b0.y: y}, "inside": inside,
                     "boundaries": [b.id for b in mine], "source": b0.source, "reason": note or None}
    return out


# ----------------------------------------------------------------------------- MIL-F-8785C on LOES parameters

@dataclass(frozen=True, eq=False)
class EquivalentAssessment:
    """MIL-F-8785C levels of the equivalent low-order parameters, plus the equivalent time delay.

    Attributes
    ----------
    levels : dict
        mode -> 1..4 from the LOES parameters (short_period, cap, roll, dutch_roll), plus
        ``time_delay_pitch`` / ``time_delay_roll`` from the delay spec.
    grades : dict
        mode -> :class:`fbwhq.core.hq.ModeGrade`.
    fits : dict
        axis -> LoesFit dict (``to_dict``) or reason string.
    fit_ok : dict
        axis -> the mismatch is within the (unverified) guidance.
    words : list of str
        What a reader must know: poor fits, modes not covered by a LOES form.
    values : dict
        mode -> the values graded.
    """

    spec: str
    delay_spec: str
    levels: dict
    grades: dict
    fits: dict
    fit_ok: dict
    words: list
    values: dict
    bandwidth: dict | None = None
    dropback: dict | None = None
    not_graded: dict = field(default_factory=dict)

    @property
    def worst(self) -> int | None:
        return max(self.levels.values()) if self.levels else None

    @property
    def all_fits_ok(self) -> bool:
        return bool(self.fit_ok) and all(self.fit_ok.values())

    def to_dict(self) -> dict:
        return {"spec": self.spec, "delay_spec": self.delay_spec, "levels": dict(self.levels),
                "worst_level": self.worst, "fit_ok": dict(self.fit_ok), "all_fits_ok": self.all_fits_ok,
                "words": list(self.words), "values": self.values,
                "details": {k: g.to_dict() for k, g in self.grades.items()},
                "fits": self.fits, "bandwidth": self.bandwidth, "dropback": self.dropback,
                "not_graded": dict(self.not_graded),
                "basis": "MIL-F-8785C graded on the equivalent low-order system parameters (fbwhq.loes fits of "
                         "the pilot-input responses); phugoid and spiral have no LOES form here and keep the "
                         "modal grade"}

    def __str__(self) -> str:
        lines = [f"equivalent system ({self.spec} + {self.delay_spec}):"]
        for k, g in self.grades.items():
            c = g.criterion or {}
            v = "-" if g.value is None else f"{g.value:.4g}"
            lines.append(f"  {k:<17} level {g.level if g.level is not None else '-'}  "
                         f"{c.get('quantity', '')} = {v}  ({c.get('source', '')})")
        for ax, f in self.fits.items():
            if isinstance(f, dict):
                p = f["params"]
                keys = [x for x in ("omega_sp", "zeta_sp", "inv_T_theta2", "tau_R", "zeta_d", "omega_d", "tau")
                        if x in p]
                lines.append(f"  fit {ax} ({f['form']}): " + ", ".join(f"{x} = {p[x]:.4g}" for x in keys)
                             + f"; {f['verdict']}")
            else:
                lines.append(f"  fit {ax}: {f}")
        if self.bandwidth:
            b = self.bandwidth
            bw = "-" if b.get("omega_bw") is None else f"{b['omega_bw']:.3g} rad/s"
            tp = "-" if b.get("tau_p") is None else f"{b['tau_p']:.3g} s"
            lines.append(f"  pitch-attitude bandwidth {bw}, phase delay {tp}")
        lines += [f"  NOTE: {w}" for w in self.words]
        return "\n".join(lines)


def _load(spec):
    from .criteria import load_spec

    return load_spec(spec) if isinstance(spec, str) or hasattr(spec, "__fspath__") else spec


def grade_equivalent(model, spec="mil-f-8785c", *, delay_spec=DEFAULT_DELAY_SPEC, aircraft_class: str,
                     category: str, modal_values: Mapping[str, Mapping[str, Any]] | None = None,
                     n_alpha: float | None = None) -> EquivalentAssessment:
    """Grade the equivalent low-order parameters of ``model`` with ``spec`` (MIL-F-8785C) and the
    equivalent time delays with ``delay_spec``.

    The LOES parameters take the place of the modal ones: short period (zeta_sp_e, omega_sp_e),
    CAP (omega_sp_e^2 / (n/alpha), with the airframe's n/alpha ``n_alpha`` [g/rad], else the LOES
    estimate (V/g)/T_theta2), roll mode (tau_R_e), Dutch roll (zeta_d_e, omega_d_e, with |phi/beta|
    from ``modal_values`` where given). A fit whose mismatch exceeds the guidance is graded but
    said to be a poor fit in ``words`` and ``fit_ok`` (a design treats it as not met).
    """
    from .core.hq import grade_mode

    spec_obj, dspec = _load(spec), _load(delay_spec)
    fits = equivalent_fits(model)
    modal_values = modal_values or {}
    words, values, grades, not_graded, fit_ok, fit_docs = [], {}, {}, {}, {}, {}
    for ax in ("pitch", "roll", "dutch_roll"):
        f = fits.get(ax)
        if isinstance(f, loes.LoesFit):
            fit_docs[ax] = f.to_dict()
            w, g_h, p_h, g_l, p_l = f.bode()
            fit_docs[ax]["bode"] = {"omega": w.tolist(), "gain_hos_dB": g_h.tolist(), "phase_hos_deg": p_h.tolist(),
                                    "gain_loes_dB": g_l.tolist(), "phase_loes_deg": p_l.tolist()}
            fit_docs[ax]["channel"] = fits.get("channels", {}).get(ax)
            fit_ok[ax] = bool(f.within_guidance)
            if not f.within_guidance:
                words.append(f"{ax}: POOR FIT, mismatch {f.mismatch:.3g} > guidance "
                             f"{loes.MISMATCH_GUIDANCE['value']:g} (unverified): the equivalent {ax} parameters "
                             "do not represent the response; their levels below are not to be trusted")
        else:
            fit_docs[ax] = f if f is not None else "not fitted"
            not_graded[ax] = fit_docs[ax]
    def _v(n):
        return equivalent_value(model, n)

    p = fits.get("pitch")
    if isinstance(p, loes.LoesFit):
        z, w = p.params.get("zeta_sp"), p.params.get("omega_sp")
        z = None if z is None or not math.isfinite(z) else z
        w = None if w is None or not math.isfinite(w) else w
        values["short_period"] = {"zeta": z, "omega_n": w}
        if w is not None:
            na, na_src = n_alpha, "the airframe's n/alpha"
            if na is None and model.condition.speed:
                inv = p.params.get("inv_T_theta2")
                na, na_src = (model.condition.speed / G0 * inv if inv else None), "(V/g)/T_theta2_e of the LOES"
            if na is not None and na > 0:
                values["cap"] = {"cap": w * w / na, "omega_n": w, "n_alpha": na}
                values["cap_n_alpha_source"] = na_src
        if w is None:
            words.append("pitch: the equivalent short period is aperiodic (a0_sp <= 0 or real roots): no "
                         "omega_sp_e, zeta_sp_e; the short-period and CAP criteria cannot be met")
    r = fits.get("roll")
    if isinstance(r, loes.LoesFit) and "tau_R" in r.params:
        values["roll"] = {"time_constant": float(r.params["tau_R"])}
    d = fits.get("dutch_roll")
    if isinstance(d, loes.LoesFit):
        zd, wd = d.params.get("zeta_d"), d.params.get("omega_d")
        if zd is not None and wd is not None and math.isfinite(zd) and math.isfinite(wd):
            dv = {"zeta": zd, "omega_n": wd}
            pb = (modal_values.get("dutch_roll") or {}).get("phi_beta")
            if pb is not None:
                dv["phi_beta"] = pb
            values["dutch_roll"] = dv
        else:
            words.append("dutch_roll: the equivalent Dutch roll is not oscillatory: no zeta_d_e, omega_d_e")
    for mode in ("short_period", "cap", "roll", "dutch_roll"):
        if mode not in values:
            not_graded.setdefault(mode, "no equivalent parameters (fit missing or not oscillatory)")
            continue
        g = grade_mode(spec_obj, mode, values[mode], aircraft_class, category)
        if g.status == "not_applicable":
            not_graded[mode] = g.reason
            continue
        grades[mode] = g
    for mode, q, key in (("equivalent_pitch", "tau_e_pitch", "time_delay_pitch"),
                         ("equivalent_roll", "tau_e_roll", "time_delay_roll")):
        v = _v(q)
        if v is None:
            not_graded[key] = f"{q} not obtainable (no {mode.split('_')[1]} fit)"
            continue
        values[key] = {q: v}
        g = grade_mode(dspec, mode, {q: v}, aircraft_class, category)
        if g.status != "not_applicable":
            grades[key] = g
        else:
            not_graded[key] = g.reason
    levels = {k: g.level for k, g in grades.items() if g.level is not None}
    bw = fits.get("bandwidth")
    db = fits.get("dropback")
    if fits.get("pitch_note"):
        words.append(fits["pitch_note"])
    for ax in ("pitch", "roll", "dutch_roll"):
        f = fits.get(ax)
        if not isinstance(f, loes.LoesFit):
            continue
        at = [k for k, (lo, hi) in zip(loes.FORMS[f.form].params, loes.FORMS[f.form].bounds)
              if k not in f.fixed and k != "tau" and k in f.params
              and (abs(f.params[k] - hi) <= 1e-6 * max(1.0, abs(hi)) or abs(f.params[k] - lo) <= 1e-6 * max(1.0, abs(lo)))]
        graded = {"pitch": {"inv_T_theta2", "a1_sp", "a0_sp"}, "roll": {"inv_tau_R"}, "dutch_roll": {"a1_d", "a0_d"}}[ax]
        if at:
            hard = [k for k in at if k in graded]
            words.append(f"{ax} fit ({f.form}): {', '.join(f'{k} = {f.params[k]:.4g}' for k in at)} at the bound of its "
                         "range: not identified by the response; "
                         + ("a graded parameter: counted as a poor fit" if hard else
                            "a parameter that is not graded (the graded ones are inside their ranges)"))
            if hard:
                fit_ok[ax] = False
    if fits.get("roll_note"):
        words.append(fits["roll_note"] + "; counted as a poor fit")
        fit_ok["roll"] = False
    words.append("phugoid and spiral have no low-order form here: their levels are the modal ones")
    return EquivalentAssessment(spec=spec_obj.id, delay_spec=dspec.id, levels=levels, grades=grades,
                                fits=fit_docs, fit_ok=fit_ok, words=words,
                                values={k: v for k, v in values.items()},
                                bandwidth=bw.to_dict() if isinstance(bw, loes.BandwidthResult) else None,
                                dropback=db.to_dict() if isinstance(db, loes.DropbackResult) else None,
                                not_graded=not_graded)
