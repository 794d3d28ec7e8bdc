"""The acceptance gate's checks as data (issue 11; docs/loops.md "Floors").

Each check is a :class:`GateCheck` ``(name, value, floor, passed, sentence)``; a :class:`Gate` is their list,
``passed`` only when every check passes. Producers:

- :func:`margin_checks`: loop-at-a-time gain margin (both directions, the smaller in |dB|) and phase margin
  (smallest |PM| over the gain crossovers) at every actuator input, floors 6 dB and 45 deg
  (:data:`GM_FLOOR_DB`, :data:`PM_FLOOR_DEG`), and the closed loop stable;
- :func:`disk_margin_check`: the simultaneous (multi-loop) balanced disk margin, floor :data:`DISK_FLOOR`;
- :func:`limit_check_list`: surface deflections and rates within their limits for the stated inputs;
- :func:`bandwidth_check`: the fastest closed-loop airframe root within the actuator bandwidth;
- :func:`stability_check`: every closed-loop root (airframe, actuator, washout, sensor, filter) stable;
- :func:`graded_checks`: every mode (and the CAP) graded; optionally each at the target level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.text import root
from ..errors import FbwhqError

__all__ = ["GateCheck", "Gate", "Assessment", "acceptance_gate", "margin_checks", "disk_margin_check", "limit_check_list", "bandwidth_check",
           "stability_check", "graded_checks", "root_owners", "GM_FLOOR_DB", "PM_FLOOR_DEG", "DISK_FLOOR",
           "FLOOR_SOURCES"]

#: Loop-at-a-time floors: 6 dB and 45 deg at each actuator input. These are the figures commonly attributed
#: to MIL-F-9490D (flight control systems, 1975) for aircraft modes below the first structural mode; the
#: paragraph and table were NOT verified from the standard itself in this work (the standard's text was not
#: available to us), so they are used as common practice.
GM_FLOOR_DB = 6.0
PM_FLOOR_DEG = 45.0
#: Simultaneous (multi-loop) balanced disk margin floor. alpha = 2/3 is the balanced disk whose gain range is
#: exactly [1/2, 2] (+/- 6.02 dB) with a phase of +/- 36.87 deg (Seiler, Packard & Gahinet 2020); 0.66 is set
#: just below it (gain range [0.503, 1.985] = +/- 5.96 dB, phase +/- 36.5 deg), so that full-state LQR, whose
#: return difference guarantees sigma_max(S) <= 1 and hence alpha >= 2/3, passes. It asks every input to
#: tolerate about the 6 dB of the loop-at-a-time floor *at the same time*, and less phase (36.5 deg, not 45).
DISK_FLOOR = 0.66
FLOOR_SOURCES = {
    "gain_margin": "6 dB: common practice, attributed to MIL-F-9490D (paragraph not verified here)",
    "phase_margin": "45 deg: common practice, attributed to MIL-F-9490D (paragraph not verified here)",
    "disk_margin": "alpha 0.66 ~ +/-5.96 dB and +/-36.5 deg simultaneously at every input (balanced disk, "
                   "Seiler, Packard & Gahinet 2020, IEEE CSM 40(5)); our choice, just below LQR's 2/3",
}


def _f(x):
    if x is None:
        return None
    x = float(x)
    return None if not math.isfinite(x) else x


@dataclass(frozen=True)
class GateCheck:
    """One gate check. ``value`` and ``floor`` in ``unit``; ``sense`` says which side passes: ``">="`` (value at
    least the floor) or ``"<="`` (at most); ``passed`` is False for a value that could not be computed."""

    name: str
    value: float | None
    floor: float | None
    passed: bool
    sentence: str
    unit: str = ""
    sense: str = ">="
    source: str = ""

    def to_dict(self) -> dict:
        v = self.value
        inf = isinstance(v, (int, float)) and math.isinf(v)
        return {"name": self.name, "value": _f(v), "value_infinite": bool(inf),
                "value_sign": (1 if v > 0 else -1) if inf else None, "floor": _f(self.floor),
                "sense": self.sense, "unit": self.unit, "passed": bool(self.passed), "sentence": self.sentence,
                "source": self.source}


@dataclass(frozen=True)
class Gate:
    checks: tuple

    @property
    def passed(self) -> bool:
        return bool(self.checks) and all(c.passed for c in self.checks)

    def failed(self) -> list:
        return [c.name for c in self.checks if not c.passed]

    def to_list(self) -> list:
        return [c.to_dict() for c in self.checks]

    def to_dict(self) -> dict:
        return {"passed": self.passed, "failed": self.failed(), "checks": self.to_list()}

    def __str__(self) -> str:
        lines = [f"acceptance gate: {'PASSED' if self.passed else 'FAILED'} ({len(self.checks) - len(self.failed())}"
                 f"/{len(self.checks)} checks)"]
        lines += [f"  [{'ok' if c.passed else 'FAIL'}] {c.sentence}" for c in self.checks]
        return "\n".join(lines)

    @classmethod
    def of(cls, *groups) -> "Gate":
        out = []
        for g in groups:
            out += [g] if isinstance(g, GateCheck) else list(g)
        return cls(checks=tuple(out))


def _num(x, fmt=".3g"):
    if x is None:
        return "n/a"
    return ("infinite" if x > 0 else "-infinite") if math.isinf(x) else format(x, fmt)


def margin_checks(report, *, gm_floor_db: float = GM_FLOOR_DB, pm_floor_deg: float = PM_FLOOR_DEG) -> list:
    """Loop-at-a-time gain and phase margin checks at every input of a :class:`~fbwhq.loops.margins.MarginReport`."""
    out = []
    for name, m in report.loops.items():
        stable = m.closed_loop_stable
        gm = m.gain_margin_dB
        up, dn = m.gain_up_dB, m.gain_down_dB
        out.append(GateCheck(
            name=f"gain_margin:{name}", value=gm if stable else None, floor=gm_floor_db, unit="dB",
            passed=bool(stable and gm >= gm_floor_db),
            sentence=(f"{name}: gain margin "
                      + (f"+{up:.1f} dB (x{m.gain_up:.3g}) up at {m.gain_up_frequency:.3g} rad/s" if math.isfinite(up)
                         else "infinite up (no gain increase destabilises)")
                      + (f", {dn:.1f} dB (x{m.gain_down:.3g}) down at {m.gain_down_frequency:.3g} rad/s"
                         if math.isfinite(dn) else ", infinite down (no gain reduction destabilises)")
                      + f" (other loops closed); floor {gm_floor_db:g} dB both ways"
                      + ("" if stable else "; the closed loop is UNSTABLE")),
            source=FLOOR_SOURCES["gain_margin"]))
        pms = [abs(p) for _, p, _ in m.gain_crossovers]
        pm = min(pms) if pms else math.inf
        out.append(GateCheck(
            name=f"phase_margin:{name}", value=pm if stable else None, floor=pm_floor_deg, unit="deg",
            passed=bool(stable and pm >= pm_floor_deg),
            sentence=(f"{name}: phase margin " + (f"{m.phase_margin_deg:.1f} deg" if math.isfinite(m.phase_margin_deg)
                                                  else "infinite (no gain crossover)")
                      + (f" at {m.phase_crossover_frequency:.3g} rad/s" if m.phase_crossover_frequency else "")
                      + f" (smallest |PM| over {len(pms)} crossover(s); + = room for lag), delay margin "
                      + (f"{m.delay_margin * 1e3:.0f} ms" if math.isfinite(m.delay_margin) else "infinite")
                      + f"; floor {pm_floor_deg:g} deg" + ("" if stable else "; the closed loop is UNSTABLE")),
            source=FLOOR_SOURCES["phase_margin"]))
    return out


def disk_margin_check(report, *, floor: float = DISK_FLOOR) -> GateCheck:
    """The simultaneous disk margin of a :class:`MarginReport` against ``floor``."""
    mm = report.multiloop
    a = float(mm["alpha"])
    lo, hi = mm.get("gain_range") or [None, None]
    hi_db = 20 * math.log10(hi) if hi else math.inf
    return GateCheck(
        name="disk_margin:simultaneous", value=a, floor=floor, unit="-", passed=bool(a >= floor),
        sentence=(f"simultaneous disk margin at the {len(report.loops)} actuator inputs alpha = {a:.3g}"
                  + (f" at {mm['frequency']:.3g} rad/s" if mm.get("frequency") is not None else "")
                  + f" (every input +/-{_num(hi_db, '.2f')} dB or +/-{_num(mm.get('phase_deg'), '.1f')} deg at once); "
                  f"floor {floor:g}" + ("" if mm.get("closed_loop_stable", True) else "; closed loop UNSTABLE")),
        source=FLOOR_SOURCES["disk_margin"])


def limit_check_list(records, *, missing_limits=()) -> list:
    """Gate checks from :func:`fbwhq.loops.responses.limit_checks` records (worst scenario per input and
    quantity), plus a failing check for every input named in ``missing_limits`` (no limit known)."""
    worst = {}
    for r in records:
        key = (r["quantity"], r["input"])
        ratio = r["value"] / r["limit"] if r["limit"] > 0 else math.inf
        if key not in worst or ratio > worst[key][0]:
            worst[key] = (ratio, r)
    out = []
    for (q, u), (ratio, r) in sorted(worst.items()):
        out.append(GateCheck(
            name=f"{q}:{u}", value=r["value"], floor=r["limit"], unit=r["unit"], sense="<=", passed=bool(r["passed"]),
            sentence=(f"{u}: peak {q} {_num(r['value'])} {r['unit']} in {r['scenario']} (worst of the stated inputs), "
                      f"limit {r['limit']:.3g} {r['unit']}"),
            source="the case file's [input_limits]"))
    for u in missing_limits:
        out.append(GateCheck(name=f"limits_known:{u}", value=None, floor=None, passed=False, sense="<=",
                             sentence=f"{u}: no deflection/rate limit known: cannot be checked"))
    return out


def root_owners(A_cl, names) -> list:
    """``[(eigenvalue, owner state name), ...]``: each closed-loop root with the state of largest participation
    factor ``|v_k w_k|`` (right and left eigenvectors), so that actuator, washout, sensor and filter roots are
    told from airframe roots without the mode namer."""
    A_cl = np.asarray(A_cl, float)
    lam, V = np.linalg.eig(A_cl)
    try:
        W = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        W = np.linalg.pinv(V)
    P = np.abs(V * W.T)
    return [(lam[k], names[int(np.argmax(P[:, k]))]) for k in range(len(lam))]


def stability_check(A_cl, names, *, owners=None) -> GateCheck:
    """Every closed-loop root in the open left half plane (strictly). ``owners``: :func:`root_owners` of
    ``A_cl`` when already computed."""
    owners = root_owners(A_cl, names) if owners is None else owners
    z, who = max(owners, key=lambda o: o[0].real)
    ok = bool(z.real < 0)
    return GateCheck(name="stability:all_roots", value=float(z.real), floor=0.0, unit="1/s", sense="<",
                     passed=ok,
                     sentence=(f"every closed-loop root stable (airframe, actuator, washout, sensor, filter): largest "
                               f"real part {z.real:.4g} 1/s (root {root(z)}, mostly {who})"),
                     source="Re(lambda) < 0 for all eigenvalues of A_cl (numpy.linalg.eig)")


def bandwidth_check(A_cl, names, bandwidth: float | None, plant_states=None, *, owners=None) -> GateCheck:
    """The fastest closed-loop root owned by an airframe state within the actuator ``bandwidth`` [rad/s].
    ``owners``: :func:`root_owners` of ``A_cl`` when already computed."""
    plant = set(plant_states) if plant_states is not None else {s for s in names if ":" not in s}
    air = [z for z, who in (root_owners(A_cl, names) if owners is None else owners) if who in plant]
    fast = max((abs(z) for z in air), default=0.0)
    if bandwidth is None:
        return GateCheck(name="bandwidth", value=float(fast), floor=None, unit="rad/s", sense="<=", passed=False,
                         sentence=f"fastest closed-loop airframe root {fast:.3g} rad/s; no actuator bandwidth known")
    if not (np.isfinite(bandwidth) and bandwidth > 0):
        raise FbwhqError(f"bandwidth = {bandwidth!r} rad/s: expected a finite number > 0")
    return GateCheck(name="bandwidth", value=float(fast), floor=float(bandwidth), unit="rad/s", sense="<=",
                     passed=bool(fast <= bandwidth),
                     sentence=(f"fastest closed-loop airframe root |lambda| = {fast:.3g} rad/s, actuator bandwidth "
                               f"{bandwidth:.3g} rad/s"),
                     source="roots assigned to states by participation factors (root_owners)")


def graded_checks(levels: dict, reasons: dict | None = None, *, target: int | None = None,
                  expected=None) -> list:
    """One check per mode: graded (a level, not None) and, with ``target``, at that level or better.

    ``levels``: mode -> level (1..4) or None; ``reasons``: mode -> why it is not graded. ``expected``: modes
    that must be present (e.g. the nominal design's, or phugoid, short_period, cap, dutch_roll, roll, spiral);
    an item may be a tuple of alternatives, e.g. ``("roll", "roll_spiral")``: a coupled roll-spiral mode is
    graded by its own criterion in place of roll and spiral. A missing one is not graded (a failure): when
    roll and a washout root coalesce the grader returns no roll entry at all.
    """
    levels = dict(levels)
    for group in expected or ():
        alts = (group,) if isinstance(group, str) else tuple(group)
        if not any(a in levels for a in alts):
            mode = alts[0]
            levels[mode] = None
            reasons = {**(reasons or {}), mode: (reasons or {}).get(
                mode, "absent from the closed-loop grades" + (f" (nor {', '.join(alts[1:])})" if alts[1:] else ""))}
    out = []
    for mode, lv in levels.items():
        why = (reasons or {}).get(mode, "no reason given")
        if lv is None:
            out.append(GateCheck(name=f"graded:{mode}", value=None, floor=target, unit="level", sense="<=",
                                 passed=False, sentence=f"{mode}: NOT GRADED ({why}): counts as a failure"))
        elif target is not None:
            out.append(GateCheck(name=f"level:{mode}", value=float(lv), floor=float(target), unit="level",
                                 sense="<=", passed=bool(lv <= target),
                                 sentence=f"{mode}: Level {lv if lv < 4 else 'worse than 3'}, target Level {target}"))
        else:
            out.append(GateCheck(name=f"graded:{mode}", value=float(lv), floor=None, unit="level", sense="<=",
                                 passed=True, sentence=f"{mode}: graded (Level {lv})"))
    if not levels:
        out.append(GateCheck(name="graded:any", value=None, floor=target, passed=False, unit="level",
                             sentence="no mode graded at all"))
    return out


@dataclass(frozen=True, eq=False)
class Assessment:
    """Everything the gate looked at: the :class:`Gate`, the margins, the responses and the limit records."""

    gate: Gate
    margins: object          # MarginReport
    responses: list          # [Response]
    limit_records: list

    def to_dict(self, traces: bool = False) -> dict:
        return {"gate": self.gate.to_list(), "gate_passed": self.gate.passed, "gate_failed": self.gate.failed(),
                "margins": self.margins.to_dict(), "responses": [r.to_dict(traces=traces) for r in self.responses],
                "limit_checks": [{**r, "value": _f(r["value"]), "value_infinite": math.isinf(r["value"])}
                                 for r in self.limit_records],
                "floors": {"gain_margin_dB": GM_FLOOR_DB, "phase_margin_deg": PM_FLOOR_DEG,
                           "disk_margin": DISK_FLOOR, "sources": dict(FLOOR_SOURCES)}}


def acceptance_gate(loop, *, levels: dict, level_reasons: dict | None = None, target: int | None = 1,
                    plant_A=None, speed: float | None = None, deflection_limits: dict | None = None,
                    rate_limits: dict | None = None, bandwidth: float | None = None, scenarios=None,
                    gm_floor_db: float = GM_FLOOR_DB, pm_floor_deg: float = PM_FLOOR_DEG,
                    disk_floor: float = DISK_FLOOR, t_end: float | None = None,
                    expected_modes=None) -> Assessment:
    """The whole acceptance gate of one closed loop.

    Parameters
    ----------
    loop : LoopAtInputs
        The loop broken at the actuator inputs; it should carry the actuators (and any delays, sensors) of
        the real aircraft, whether or not the synthesis modelled them.
    levels, level_reasons, target, expected_modes :
        Closed-loop level per mode (and ``cap``), None = not graded (with its reason); the target level
        (None: only "graded" is checked); modes that must be present (a missing one fails as not graded).
    plant_A, speed :
        The airframe ``A`` over the plant states (for gusts) and the speed [m/s] (alpha, beta outputs).
    deflection_limits, rate_limits, bandwidth :
        Per input [rad], [rad/s]; actuator bandwidth [rad/s]. An input without a limit fails ``limits_known``.
    scenarios :
        Default :func:`fbwhq.loops.responses.default_scenarios` (5 deg pilot step per input, 5 m/s 1-cosine
        gusts in w and v over 2 s).
    """
    from .margins import margins_at_inputs
    from .responses import DEFAULT_T_END, default_scenarios, limit_checks, simulate_many

    rep = margins_at_inputs(loop)
    ps = loop.elements.get("plant_states") or [s for s in loop.states if ":" not in s]
    if scenarios is None:
        scenarios = default_scenarios(loop.inputs, plant_states=ps if plant_A is not None else ())
    # all scenarios with one discretisation (simulate_many = [simulate(loop, s, ...) for s in scenarios])
    resp = simulate_many(loop, scenarios, plant_A=plant_A, speed=speed, t_end=t_end or DEFAULT_T_END)
    recs = limit_checks(resp, deflection_limits, rate_limits)
    missing = [u for u in loop.inputs if (deflection_limits or {}).get(u) is None or (rate_limits or {}).get(u) is None]
    A_cl = loop.closed_loop()
    owners = root_owners(A_cl, list(loop.states))   # one eigen-decomposition for both root checks
    gate = Gate.of(stability_check(A_cl, list(loop.states), owners=owners),
                   graded_checks(levels, level_reasons, target=target, expected=expected_modes),
                   margin_checks(rep, gm_floor_db=gm_floor_db, pm_floor_deg=pm_floor_deg),
                   disk_margin_check(rep, floor=disk_floor),
                   limit_check_list(recs, missing_limits=missing),
                   bandwidth_check(A_cl, list(loop.states), bandwidth, plant_states=ps, owners=owners))
    return Assessment(gate=gate, margins=rep, responses=resp, limit_records=recs)
