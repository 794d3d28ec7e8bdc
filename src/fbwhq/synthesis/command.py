"""The command path: pilot inputs per axis on top of a designed regulator (issue 12, items 1-2).

A synthesis method designs the regulator ``u_c = -K y + r`` (:class:`fbwhq.synthesis.contract.Controller`,
the command ``r`` at the actuator inputs). This module adds what a fly-by-wire aircraft has between
the pilot and that ``r``, without touching ``K``:

* **Loop elements** (:class:`LoopElements`): a pure computational/transport delay and the zero-order
  hold of a controller sampled at a stated rate (a delay of half a sample period, as
  :mod:`fbwhq.loops.broken` does), both by a Pade approximation at every actuator command; first-order
  sensor lags on every fed-back plant state; first-order actuators where the controller has none
  (bandwidth from the case's ``[input_limits]``); actuator position and rate limits (used by the
  time responses, :func:`pilot_step_responses`).
* **Command architectures** per axis (:data:`ARCHITECTURES`): ``pitch_rate``, ``load_factor``
  (n_z) or ``cstar`` on the pitch stick; ``roll_rate`` on the roll stick; ``sideslip`` on the
  pedals (beta command, turn coordination: the roll-rate command is flown at zero sideslip).

How a held command gives what it asks, with theta and phi fed back (a command generator tracker,
Broussard & O'Brien 1979 style): for each axis the linear model's own trajectory under a held
command is solved for, ``z_ref = Z0 c + Z1 xi`` and ``v_ref = V0 c + V1 xi`` with ``xi' = c``
(``xi`` is the commanded attitude, e.g. the integral of the commanded pitch rate), from

    A Z1 + B V1 = 0,   A Z0 + B V0 = Z1,   plus the axis's constraints (q = c, theta(0) = 0, ...)

over the loop with all its elements (``A, B`` of the loop broken at the actuator inputs). The
command to the regulator is then ``r = v_ref + C z_ref = N0 c + N1 xi`` (``N0 = C Z0 + V0``,
``N1 = C Z1 + V1``), so the error ``z - z_ref`` obeys the designed closed loop and decays: a held
command gives exactly the steady pitch rate (load factor, C*, roll rate, sideslip) asked for. The
attitude reference that the theta/phi feedback compares against is fed forward through ``xi``. An
optional lead-lag prefilter ``(T1 s + 1)/(T2 s + 1)`` per axis (unit steady gain) shapes the
command.

Pilot inputs are in command units: pitch stick [rad/s] (pitch_rate), [g] (load_factor), [g] C*
(cstar); roll stick [rad/s]; pedals [rad] of sideslip. Stick gradients/force feel are not modelled.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ..core.constants import G0
from ..errors import FbwhqError
from .contract import Controller, loop_at_inputs

__all__ = ["CommandPathError", "command_path_step", "LoopElements", "CommandPath", "ARCHITECTURES", "PILOT_INPUTS", "DEFAULT_LOOP_ELEMENTS",
           "augmented_loop", "design_command_path", "pilot_step_responses", "U_CO", "DEFAULT_PILOT_STEPS",
           "DELAY_BUDGET", "lead_prefilters", "LEAD_RATIO", "held_command_check", "command_path_lines"]

PILOT_INPUTS = ("pitch_stick", "roll_stick", "pedals")
#: axis -> architectures (the first is the default)
ARCHITECTURES = {"pitch_stick": ("pitch_rate", "load_factor", "cstar"), "roll_stick": ("roll_rate",),
                 "pedals": ("sideslip",)}
#: C* crossover speed U_co = 400 ft/s = 121.92 m/s (Tobie, Elliott & Malcom 1966, "A new longitudinal
#: handling qualities criterion", NAECON): C* = n_z + (U_co / g) q.
U_CO = 121.92
#: Total delay budget [s]: the Level 1 allowable equivalent time delay 0.10 s (MIL-F-8785C 3.5.3 and
#: MIL-STD-1797A 4.2.1.2 / 4.5.1.5 via E. Morelli, SIDPAC milstd.m tau_lim = [0.1, 0.2, 0.25] s;
#: src/fbwhq/criteria/mil-f-8785c-time-delay.toml). The default elements below sum, as low-frequency
#: delays (delay + T/2 + sensor lag + actuator 1/bandwidth), to at most this budget for a 15 rad/s
#: actuator.
DELAY_BUDGET = 0.10
#: Pilot step sizes of the design output's time responses [command units].
DEFAULT_PILOT_STEPS = {"pitch_stick": {"pitch_rate": math.radians(3.0), "load_factor": 0.1, "cstar": 0.1},
                       "roll_stick": {"roll_rate": math.radians(3.0)}, "pedals": {"sideslip": math.radians(2.0)}}


#: Largest residual of the unit-row steady-state equations accepted [-]: the seed cases' small
#: longitudinal-lateral coupling makes the decoupled reference (other axis held at zero) inconsistent
#: at the 1e-6 level; the residual is reported with each axis.
RESIDUAL_TOL = 1e-4


class CommandPathError(FbwhqError, ValueError):
    """A command path cannot be built: bad architecture or element value, or the plant cannot hold
    the commanded steady state."""


def _pos(name, v, allow_zero=True, allow_none=False):
    if v is None and allow_none:
        return None
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and (v >= 0 if allow_zero else v > 0)
    if not ok:
        raise CommandPathError(f"loop element {name} = {v!r}; expected a finite number "
                               f"{'>= 0' if allow_zero else '> 0'}" + (" or none" if allow_none else ""))
    return float(v)


@dataclass(frozen=True)
class LoopElements:
    """Elements of a real loop (a design file's ``[loop_elements]`` table).

    delay : pure computational + transport delay at every actuator command [s]
    sample_rate : controller sample rate [Hz] (zero-order hold = delay T/2); None = continuous
    sensor_lag : first-order lag time constant of every fed-back plant state's sensor [s]
    actuator_bandwidth : first-order actuator [rad/s] added where the controller has none; None = the
        case's ``[input_limits]`` bandwidth (else 15 rad/s)
    pade_order : order of the Pade approximation of delay + T/2
    """

    delay: float = 0.015
    sample_rate: float | None = 80.0
    sensor_lag: float = 0.010
    actuator_bandwidth: float | None = None
    pade_order: int = 3
    sources: dict = field(default_factory=lambda: {
        "budget": f"{DELAY_BUDGET} s = Level 1 allowable equivalent time delay, MIL-F-8785C 3.5.3 / MIL-STD-1797A "
                  "(values via Morelli SIDPAC milstd.m; paragraphs not verified, see criteria/mil-f-8785c-time-delay.toml)",
        "delay": "15 ms computational + transport: an assumption inside the budget, not a measured value",
        "sample_rate": "80 Hz: an assumption (ZOH modelled as T/2 = 6.25 ms delay, fbwhq.loops.broken ZOH_MODEL)",
        "sensor_lag": "10 ms first-order sensor lag: an assumption",
        "actuator": "the case file's [input_limits] bandwidth (1/bandwidth counted as its low-frequency delay)"},
        compare=False)

    def __post_init__(self):
        _pos("delay", self.delay)
        _pos("sample_rate", self.sample_rate, allow_zero=False, allow_none=True)
        _pos("sensor_lag", self.sensor_lag)
        _pos("actuator_bandwidth", self.actuator_bandwidth, allow_zero=False, allow_none=True)
        if not (isinstance(self.pade_order, int) and not isinstance(self.pade_order, bool) and 1 <= self.pade_order <= 8):
            raise CommandPathError(f"loop element pade_order = {self.pade_order!r}; expected an integer 1..8")

    @property
    def input_delay(self) -> float:
        """delay + T/2 of the ZOH [s]."""
        return self.delay + (0.5 / self.sample_rate if self.sample_rate else 0.0)

    def budget_used(self, actuator_bandwidth: float | None) -> float:
        """Sum of the elements' low-frequency delays [s]: delay + T/2 + sensor lag + 1/actuator bandwidth."""
        return self.input_delay + self.sensor_lag + (1.0 / actuator_bandwidth if actuator_bandwidth else 0.0)

    @classmethod
    def from_dict(cls, d: dict | None) -> "LoopElements":
        if d is None:
            return cls()
        if not isinstance(d, dict):
            raise CommandPathError(f"[loop_elements] = {d!r}; expected a table")
        known = {"delay_s": "delay", "sample_rate_hz": "sample_rate", "sensor_lag_s": "sensor_lag",
                 "actuator_bandwidth": "actuator_bandwidth", "pade_order": "pade_order"}
        bad = sorted(set(d) - set(known))
        if bad:
            raise CommandPathError(f"[loop_elements]: unknown key(s) {bad}; expected {sorted(known)}")
        kw = {known[k]: (None if v == "none" else v) for k, v in d.items()}
        return cls(**kw)

    def to_dict(self) -> dict:
        return {"delay_s": self.delay, "sample_rate_hz": self.sample_rate, "sensor_lag_s": self.sensor_lag,
                "actuator_bandwidth": self.actuator_bandwidth, "pade_order": self.pade_order,
                "input_delay_s": self.input_delay, "budget_s": DELAY_BUDGET, "sources": dict(self.sources)}


DEFAULT_LOOP_ELEMENTS = LoopElements()
#: Lead ratio T1/T2 of the command-path lead prefilter (:func:`lead_prefilters`): the prefilter's pole sits at
#: this multiple of the lag it cancels (4 x 15 rad/s = 60 rad/s on the seed cases, far below the 80 Hz ZOH's
#: Nyquist pi f_s = 251 rad/s); its high-frequency gain T1/T2 = 4 is the price, shown by the pilot steps'
#: actuator position/rate limits. A design choice, not a cited value.
LEAD_RATIO = 4.0
NO_ELEMENTS = LoopElements(delay=0.0, sample_rate=None, sensor_lag=0.0)


def _actuator_bandwidths(plant, controller, elements) -> dict:
    """Bandwidth [rad/s] of each ``actuator:<input>`` state of the loop (the diagonal of its open-loop row)."""
    A, _, _, names, inputs, _ = augmented_loop(plant, controller, elements)
    return {inp: float(-A[names.index(f"actuator:{inp}"), names.index(f"actuator:{inp}")])
            for inp in inputs if f"actuator:{inp}" in names}


def lead_prefilters(cp: "CommandPath", plant, controller, axis: str) -> list:
    """Lead prefilters ``(T1 s + 1)/(T2 s + 1)`` for one pilot input, derived from the loop itself.

    The pilot command reaches the airframe through the loop's elements in series (delay + ZOH T/2, then
    the first-order actuator); their low-frequency lag is what the equivalent time delay picks up on top of
    the airframe (the sensor lag sits in the feedback path and is not compensated here). The lead cancels
    that lag on the command path only (the regulator and its margins are unchanged): ``T1`` = 1/bandwidth of
    the actuator the axis's feed-forward drives hardest (largest ``|N0|`` entry), then, as a second
    candidate, that plus ``delay + T/2``; ``T2 = T1 /`` :data:`LEAD_RATIO`, and ``1/T2`` at most half the
    sampling Nyquist ``pi f_s / 2``. Returns ``[(T1, T2, why), ...]``.
    """
    k = list(cp.inputs).index(axis)
    col = np.abs(cp.N0[:, k])
    inp = cp.loop_inputs[int(np.argmax(col))]
    bw = _actuator_bandwidths(plant, controller, cp.elements).get(inp)
    if not bw or not math.isfinite(bw) or bw <= 0:
        return []
    el = cp.elements
    w_max = (math.pi * el.sample_rate / 2.0) if el.sample_rate else math.inf
    out = []
    for T1, why in ((1.0 / bw, f"cancels the {inp} actuator lag 1/{bw:.4g} s"),
                    (1.0 / bw + el.input_delay, f"cancels the {inp} actuator lag 1/{bw:.4g} s + delay "
                                                f"{el.input_delay * 1e3:.4g} ms")):
        if T1 <= 0:
            continue
        T2 = max(T1 / LEAD_RATIO, 1.0 / w_max)
        if T2 < T1:
            out.append((T1, T2, why + f"; pole 1/T2 = {1 / T2:.4g} rad/s"))
    return out


NO_ELEMENTS = LoopElements(delay=0.0, sample_rate=None, sensor_lag=0.0)


def _pade(delay, order):
    from ..loops.broken import pade_ss  # noqa: PLC0415  (layer 4, below synthesis)

    return pade_ss(delay, order)


def _series_at_input(A, B, C, j, elem, names, new_names):
    """Insert ``elem = (Ae, Be, Ce, De)`` in series before input column ``j``."""
    Ae, Be, Ce, De = (np.atleast_2d(np.asarray(x, float)) for x in elem)
    n, k = A.shape[0], Ae.shape[0]
    if k == 0:
        B = B.copy()
        B[:, j] = B[:, j] * float(De[0, 0])
        return A, B, C, names
    A2 = np.zeros((n + k, n + k))
    A2[:n, :n] = A
    A2[:n, n:] = np.outer(B[:, j], Ce.ravel())
    A2[n:, n:] = Ae
    B2 = np.vstack([B, np.zeros((k, B.shape[1]))])
    B2[:n, j] = B[:, j] * float(De[0, 0])
    B2[n:, j] = Be.ravel()
    C2 = np.hstack([C, np.zeros((C.shape[0], k))])
    return A2, B2, C2, list(names) + list(new_names)


def augmented_loop(plant, controller: Controller, elements: LoopElements = DEFAULT_LOOP_ELEMENTS):
    """The loop broken at the actuator inputs with the loop elements inserted.

    Returns ``(A, B, C, states, inputs, notes)``: ``z' = A z + B v``, the regulator ``v = -C z + r``;
    ``states`` = plant states, controller states, then ``actuator:<input>`` (added where the controller
    has none), ``filter:delay_<input>_<k>``, ``sensor:<state>``.
    """
    ctl = controller.for_plant(plant) if hasattr(plant, "condition") else controller
    L = loop_at_inputs(plant, ctl)
    A, B, C = L.A.copy(), L.B.copy(), L.C.copy()
    names, inputs, notes = list(L.states), list(L.inputs), []
    plant_states = list(plant.states)
    nx = len(plant_states)
    # sensors: the regulator reads lagged plant states
    if elements.sensor_lag > 0:
        used = [i for i in range(nx) if np.any(np.abs(C[:, i]) > 0)]
        n, k, tau = A.shape[0], len(used), elements.sensor_lag
        A2 = np.zeros((n + k, n + k))
        A2[:n, :n] = A
        for r, i in enumerate(used):
            A2[n + r, i] = 1.0 / tau
            A2[n + r, n + r] = -1.0 / tau
        C2 = np.hstack([C, np.zeros((C.shape[0], k))])
        for r, i in enumerate(used):
            C2[:, n + r] = C[:, i]
            C2[:, i] = 0.0
        A, B, C = A2, np.vstack([B, np.zeros((k, B.shape[1]))]), C2
        names += [f"sensor:{plant_states[i]}" for i in used]
        notes.append(f"sensor lag {tau * 1e3:.3g} ms on {[plant_states[i] for i in used]}")
    # actuators where the controller has none
    lim = (plant.extra.get("input_limits", {}) if hasattr(plant, "extra") else {}) or {}
    for j, inp in enumerate(inputs):
        if f"actuator:{inp}" in names:
            continue
        bw = elements.actuator_bandwidth or (lim.get(inp, {}) or {}).get("bandwidth") or 15.0
        A, B, C, names = _series_at_input(A, B, C, j, (np.array([[-bw]]), np.array([[bw]]), np.array([[1.0]]),
                                                       np.array([[0.0]])), names, [f"actuator:{inp}"])
        notes.append(f"actuator {inp}: first order {bw:g} rad/s added (the regulator has none)")
    d = elements.input_delay
    if d > 0:
        pa = _pade(d, elements.pade_order)
        for j, inp in enumerate(inputs):
            k = pa[0].shape[0]
            A, B, C, names = _series_at_input(A, B, C, j, pa, names, [f"filter:delay_{inp}_{i}" for i in range(k)])
        notes.append(f"delay {d * 1e3:.4g} ms (= {elements.delay * 1e3:.4g} ms + ZOH T/2) by Pade order "
                     f"{elements.pade_order} at every actuator command")
    return A, B, C, names, inputs, notes


def _reference(A, B, names, axis, arch, speed, plant_states):
    """Solve the held-command trajectory ``(Z0, Z1, V0, V1)`` of one axis (per unit command)."""
    n, m = A.shape[0], B.shape[1]
    idx = {s: names.index(s) for s in plant_states}
    lon = [s for s in ("u", "w", "q", "theta") if s in idx]
    lat = [s for s in ("v", "p", "r", "phi") if s in idx]
    # unknown vector: [Z1 (n), V1 (m), Z0 (n), V0 (m)]
    N = 2 * (n + m)
    rows, rhs = [], []
    E1 = np.zeros((n, N)); E1[:, :n] = A; E1[:, n:n + m] = B                                    # A Z1 + B V1 = 0
    E2 = np.zeros((n, N)); E2[:, :n] = -np.eye(n); E2[:, n + m:2 * n + m] = A; E2[:, 2 * n + m:] = B  # A Z0 + B V0 = Z1
    keep = np.ones(n, bool)
    if axis == "pitch_stick" and "u" in idx:
        # short-term steady state: the speed is not commanded (u_ref = 0) and the speed equation is left
        # out of the reference -- a constant pitch rate of the full linear model needs the speed to grow
        # without bound (u ~ 7000 m/s per rad/s on case 1a); the speed drifts in the response instead
        keep[idx["u"]] = False
    rows += [E1[keep], E2[keep]]
    rhs += [np.zeros(int(keep.sum())), np.zeros(int(keep.sum()))]

    def fix(which, s, val):
        r = np.zeros(N)
        r[(0 if which == 1 else n + m) + idx[s]] = 1.0
        rows.append(r[None, :]); rhs.append(np.array([val]))

    ramp = True
    if axis == "pitch_stick":
        need = {"q", "theta", "w"} if arch != "pitch_rate" else {"q", "theta"}
        if not need <= set(idx):
            raise CommandPathError(f"pitch command {arch!r} needs states {sorted(need)}; the plant has {plant_states}")
        if "u" in idx:
            fix(0, "u", 0.0); fix(1, "u", 0.0)
        for s in lat:
            fix(0, s, 0.0); fix(1, s, 0.0)
        fix(1, "q", 0.0)
        fix(0, "theta", 0.0)
        if arch == "pitch_rate":
            fix(0, "q", 1.0)
        else:
            if not speed:
                raise CommandPathError(f"pitch command {arch!r} needs the speed U0 (n_z = (U0 q - w_dot)/g)")
            kq = speed / G0 + (U_CO / G0 if arch == "cstar" else 0.0)
            r = np.zeros(N)
            r[n + m + idx["q"]] = kq          # (U0/g) q0 (+ U_co/g q0)
            r[idx["w"]] = -1.0 / G0          # - w_dot / g = - w1 / g
            rows.append(r[None, :]); rhs.append(np.array([1.0]))
    elif axis == "roll_stick":
        if not {"p", "phi", "v"} <= set(idx):
            raise CommandPathError(f"roll-rate command needs states p, phi, v; the plant has {plant_states}")
        for s in lon:
            fix(0, s, 0.0); fix(1, s, 0.0)
        # steady bank-angle rate dphi/dt = c (the phi row of A carries phi' = p + tan(theta0) r, so body
        # p = c - tan(theta0) r: with a coordinated turn's r growing, a constant body p is not a solution
        # of the linear model when theta0 != 0)
        fix(1, "phi", 1.0); fix(0, "phi", 0.0)
        fix(0, "v", 0.0); fix(1, "v", 0.0)     # turn coordination: zero sideslip
    elif axis == "pedals":
        if not {"p", "r", "v"} <= set(idx) or not speed:
            raise CommandPathError(f"sideslip command needs states v, p, r and the speed; the plant has {plant_states}")
        ramp = False
        for s in lon:
            fix(0, s, 0.0)
        fix(0, "v", float(speed)); fix(0, "p", 0.0); fix(0, "r", 0.0)
        r = np.zeros((n + m, N)); r[:, :n + m] = np.eye(n + m)   # no ramp: Z1 = 0, V1 = 0
        rows.append(r); rhs.append(np.zeros(n + m))
    else:
        raise CommandPathError(f"axis {axis!r}; expected one of {PILOT_INPUTS}")
    M, b = np.vstack(rows), np.concatenate(rhs)
    # equilibrate (Pade states of a 15 ms delay put entries ~1e7 next to ones): unit rows, unit columns
    rs = np.linalg.norm(M, axis=1); rs[rs == 0] = 1.0
    Mr = M / rs[:, None]
    cs = np.linalg.norm(Mr, axis=0); cs[cs == 0] = 1.0
    y, *_ = np.linalg.lstsq(Mr / cs[None, :], b / rs, rcond=None)
    sol = y / cs
    res = float(np.linalg.norm((M @ sol - b) / rs))   # residual of the unit-row equations
    rank = int(np.linalg.matrix_rank(Mr / cs[None, :]))
    if res > RESIDUAL_TOL:
        raise CommandPathError(f"{axis} {arch}: the plant cannot hold the commanded steady state with its inputs "
                               f"(residual {res:.3g} of the steady-state equations)")
    Z1, V1, Z0, V0 = sol[:n], sol[n:n + m], sol[n + m:2 * n + m], sol[2 * n + m:]
    return Z0, Z1, V0, V1, ramp, {"residual": res, "unique": rank == N}


@dataclass(frozen=True, eq=False)
class CommandPath:
    """The command path and the closed loop whose inputs are the pilot inputs.

    ``r = N0 c_f + N1 xi`` at the regulator's command inputs, ``xi' = c_f`` (one integrator per axis
    with an attitude ramp), ``c_f`` the prefiltered pilot input. Closed loop with pilot inputs:
    ``x' = A x + B c`` over ``states`` (loop states, then ``filter:cmd_xi_<axis>``,
    ``filter:prefilter_<axis>``); ``inputs`` = :data:`PILOT_INPUTS`.
    """

    architecture: dict
    N0: np.ndarray
    N1: np.ndarray
    prefilter: dict
    elements: LoopElements
    A: np.ndarray
    B: np.ndarray
    states: tuple
    inputs: tuple
    loop_inputs: tuple
    units: dict
    reference: dict
    notes: tuple = ()
    speed: float | None = None

    @property
    def eigenvalues(self):
        return np.linalg.eigvals(self.A)

    def output_row(self, name: str) -> np.ndarray:
        """Row ``c`` with ``y = c x + d c_pilot`` for a state name, ``beta``, ``nz`` [g] or ``cstar``; returns (c, d)."""
        n = len(self.states)
        c, d = np.zeros(n), np.zeros(len(self.inputs))
        st = list(self.states)
        if name in st:
            c[st.index(name)] = 1.0
        elif name == "beta":
            c[st.index("v")] = 1.0 / self.speed
        elif name in ("nz", "cstar"):
            kw, kq = st.index("w"), st.index("q")
            c = -self.A[kw].copy() / G0
            d = -self.B[kw].copy() / G0
            c[kq] += self.speed / G0 + (U_CO / G0 if name == "cstar" else 0.0)
        else:
            raise CommandPathError(f"output {name!r}; expected a state, beta, nz or cstar")
        return c, d

    def to_ss(self, outputs=("q", "theta", "nz", "p", "phi", "beta", "r")):
        """python-control ``StateSpace`` from the pilot inputs to ``outputs``."""
        import control  # noqa: PLC0415

        rows = [self.output_row(o) for o in outputs]
        return control.ss(self.A, self.B, np.array([r[0] for r in rows]), np.array([r[1] for r in rows]),
                          states=list(self.states), inputs=list(self.inputs), outputs=list(outputs), name="pilot_loop")

    def steady_state(self, axis: str, output: str, t: float = 30.0) -> float:
        """Response of ``output`` at time ``t`` to a held unit ``axis`` command (matrix exponential)."""
        from scipy.linalg import expm  # noqa: PLC0415

        j = list(self.inputs).index(axis)
        n = len(self.states)
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = self.A
        M[:n, n] = self.B[:, j]
        x = (expm(M * t)[:n, n])
        c, d = self.output_row(output)
        return float(c @ x + d[j])

    def to_dict(self) -> dict:
        return {"architecture": dict(self.architecture), "inputs": list(self.inputs), "units": dict(self.units),
                "loop_inputs": list(self.loop_inputs), "N0": self.N0.tolist(), "N1": self.N1.tolist(),
                "prefilter": {k: list(v) for k, v in self.prefilter.items()}, "loop_elements": self.elements.to_dict(),
                "states": list(self.states), "A": self.A.tolist(), "B": self.B.tolist(),
                "reference": self.reference, "notes": list(self.notes),
                "law": "r = N0 c_f + N1 xi, xi' = c_f (per axis with an attitude ramp), c_f = prefiltered pilot input; "
                       "regulator v = -C z + r unchanged; x' = A x + B c over states (inputs = pilot inputs)"}

    def pilot_model(self, plant):
        """The pilot-input closed loop as a :class:`fbwhq.model.LinearModel` (provenance ``design``,
        inputs = pilot inputs, ``extra["command_path"]`` = :meth:`model_table`), for
        :func:`fbwhq.grading.grade`; ``condition.n_alpha`` is the airframe's (-V Z_w / g of ``plant``)."""
        from ..core.cap import n_alpha  # noqa: PLC0415

        cond = plant.condition
        if cond.n_alpha is None and cond.speed and "w" in plant.states:
            i = list(plant.states).index("w")
            cond = dataclasses.replace(cond, n_alpha=float(n_alpha(float(plant.A[i, i]), cond.speed)))
        return plant.replace(A=self.A, B=self.B, states=tuple(self.states), inputs=tuple(self.inputs), condition=cond,
                             provenance="design", id=f"{plant.id}-pilot", extra={**plant.extra, "command_path": self.model_table()},
                             variants=(), variant=plant.variant)

    def model_table(self) -> dict:
        """The ``[command_path]`` table read back by :func:`fbwhq.equivalent.pilot_channels`."""
        return {"states": list(self.states), "A": self.A.tolist(), "B": self.B.tolist(), "inputs": list(self.inputs),
                "architecture": dict(self.architecture), "loop_elements": self.elements.to_dict()}


def design_command_path(plant, controller: Controller, *, architecture: dict | None = None,
                        elements: LoopElements = DEFAULT_LOOP_ELEMENTS, prefilter: dict | None = None) -> CommandPath:
    """Build the command path of ``controller`` (regulator kept as designed) on ``plant``.

    Parameters
    ----------
    plant : LinearModel
        The open-loop airframe the controller was designed for (8 canonical states).
    controller : Controller
        A synthesis result's controller.
    architecture : dict, optional
        ``{"pitch_stick": "pitch_rate" | "load_factor" | "cstar", "roll_stick": "roll_rate",
        "pedals": "sideslip"}``; missing axes take the first of :data:`ARCHITECTURES`.
    elements : LoopElements
        Delay, ZOH, sensor lags, actuators (default :data:`DEFAULT_LOOP_ELEMENTS`).
    prefilter : dict, optional
        axis -> ``(T1, T2)`` [s] of a lead-lag ``(T1 s + 1)/(T2 s + 1)`` on that pilot input.
    """
    arch = {a: ARCHITECTURES[a][0] for a in PILOT_INPUTS}
    for a, v in (architecture or {}).items():
        if a not in ARCHITECTURES or v not in ARCHITECTURES[a]:
            raise CommandPathError(f"architecture {a} = {v!r}; expected one of "
                                   + "; ".join(f"{k}: {', '.join(x)}" for k, x in ARCHITECTURES.items()))
        arch[a] = v
    pf = {}
    for a, v in (prefilter or {}).items():
        if a not in PILOT_INPUTS or not (isinstance(v, (list, tuple)) and len(v) == 2):
            raise CommandPathError(f"prefilter {a} = {v!r}; expected an axis of {PILOT_INPUTS} -> (T1, T2) [s]")
        pf[a] = (_pos(f"prefilter {a} T1", v[0]), _pos(f"prefilter {a} T2", v[1], allow_zero=False))
    A, B, C, names, loop_inputs, notes = augmented_loop(plant, controller, elements)
    speed = plant.condition.speed
    n, m = A.shape[0], B.shape[1]
    N0, N1 = np.zeros((m, 3)), np.zeros((m, 3))
    refs, ramps = {}, []
    for k, axis in enumerate(PILOT_INPUTS):
        Z0, Z1, V0, V1, ramp, info = _reference(A, B, names, axis, arch[axis], speed, list(plant.states))
        N0[:, k] = C @ Z0 + V0
        N1[:, k] = C @ Z1 + V1
        if ramp:
            ramps.append(k)
        refs[axis] = {"architecture": arch[axis], **info,
                      "steady_state_per_unit": {s: float(Z0[names.index(s)]) for s in plant.states},
                      "steady_rate_per_unit": {s: float(Z1[names.index(s)]) for s in plant.states}}
    Acl = A - B @ C
    # states: loop z, integrators xi (ramp axes), prefilters f
    nxi, pf_axes = len(ramps), [a for a in PILOT_INPUTS if a in pf]
    nf = len(pf_axes)
    Nt = n + nxi + nf
    Ab, Bb = np.zeros((Nt, Nt)), np.zeros((Nt, 3))
    Ab[:n, :n] = Acl
    # c_f = Pf_x f + Pf_u c  (per axis)
    Pf_x, Pf_u = np.zeros((3, nf)), np.eye(3)
    for i, a in enumerate(pf_axes):
        k = PILOT_INPUTS.index(a)
        T1, T2 = pf[a]
        Ab[n + nxi + i, n + nxi + i] = -1.0 / T2
        Bb[n + nxi + i, k] = 1.0 / T2
        Pf_x[k, i] = 1.0 - T1 / T2
        Pf_u[k, k] = T1 / T2
    # loop: z' = Acl z + B (N0 c_f + N1 xi)
    Ab[:n, n + nxi:] = B @ N0 @ Pf_x
    Bb[:n] = B @ N0 @ Pf_u
    for i, k in enumerate(ramps):
        Ab[:n, n + i] = B @ N1[:, k]
        Ab[n + i, n + nxi:] = Pf_x[k]
        Bb[n + i] = Pf_u[k]
    states = tuple(names) + tuple(f"filter:cmd_xi_{PILOT_INPUTS[k]}" for k in ramps) + \
        tuple(f"filter:prefilter_{a}" for a in pf_axes)
    units = {"pitch_stick": {"pitch_rate": "rad/s of q", "load_factor": "g of n_z", "cstar": "g of C*"}[arch["pitch_stick"]],
             "roll_stick": "rad/s of p", "pedals": "rad of beta"}
    return CommandPath(architecture=arch, N0=N0, N1=N1, prefilter=pf, elements=elements, A=Ab, B=Bb, states=states,
                       inputs=PILOT_INPUTS, loop_inputs=tuple(loop_inputs), units=units, reference=refs,
                       notes=tuple(notes), speed=speed)


# ----------------------------------------------------------------------------- pilot-step responses

def _step_setup(cp: CommandPath, plant, steps):
    """What both pilot-step integrators start from: the case's ``[input_limits]``, the actuator states,
    their position and rate limits (else 20 deg / 40 deg/s), the output rows and the pilot steps."""
    limits = ((plant.extra.get("input_limits", {}) if plant is not None else {}) or {})
    st = list(cp.states)
    acts = {s.split(":", 1)[1]: st.index(s) for s in st if s.startswith("actuator:")}
    pos = {k: float((limits.get(k) or {}).get("deflection", math.radians(20.0))) for k in acts}
    rate = {k: float((limits.get(k) or {}).get("rate", math.radians(40.0))) for k in acts}
    outs = ("q", "theta", "nz", "p", "phi", "beta", "r")
    rows = {o: cp.output_row(o) for o in outs}
    steps = steps or {a: DEFAULT_PILOT_STEPS[a][cp.architecture[a]] for a in PILOT_INPUTS}
    return limits, acts, pos, rate, outs, rows, steps


def _pilot_step_responses_loop(cp: CommandPath, plant=None, *, steps: dict | None = None, t_end: float = 10.0,
                               dt: float = 0.002) -> dict:
    """Reference of :func:`pilot_step_responses`: one pilot input at a time, scalar limits (tests compare)."""
    limits, acts, pos, rate, outs, rows, steps = _step_setup(cp, plant, steps)
    st = list(cp.states)
    res = {}
    nt = int(round(t_end / dt))
    for axis, size in steps.items():
        j = list(cp.inputs).index(axis)
        u = np.zeros(len(cp.inputs)); u[j] = size
        Bu = cp.B @ u

        def f(x):
            dx = cp.A @ x + Bu
            for k, i in acts.items():
                dx[i] = min(max(dx[i], -rate[k]), rate[k])
                if (x[i] >= pos[k] and dx[i] > 0) or (x[i] <= -pos[k] and dx[i] < 0):
                    dx[i] = 0.0
            return dx
        x = np.zeros(len(st))
        every = max(1, int(round(0.05 / dt)))
        T, Y, ACT = [0.0], {o: [0.0] for o in outs}, {k: [0.0] for k in acts}
        hit = {k: {"position": False, "rate": False} for k in acts}
        for i in range(1, nt + 1):
            k1 = f(x); k2 = f(x + 0.5 * dt * k1); k3 = f(x + 0.5 * dt * k2); k4 = f(x + dt * k3)
            dx = (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
            x = x + dt * dx
            for k, ii in acts.items():
                x[ii] = min(max(x[ii], -pos[k]), pos[k])
                hit[k]["position"] |= abs(x[ii]) >= pos[k] * (1 - 1e-9)
                hit[k]["rate"] |= abs(k1[ii]) >= rate[k] * (1 - 1e-9)
            if i % every == 0:
                T.append(i * dt)
                for o in outs:
                    c, d = rows[o]
                    Y[o].append(float(c @ x + d @ u))
                for k, ii in acts.items():
                    ACT[k].append(float(x[ii]))
        res[axis] = {"architecture": cp.architecture[axis], "command": size, "command_unit": cp.units[axis],
                     "t": T, "outputs": Y, "actuators": ACT, "limits_reached": hit,
                     "limits": {"position_rad": pos, "rate_rad_s": rate,
                                "source": "the case file's [input_limits]" if limits else "defaults 20 deg, 40 deg/s"},
                     "final": {o: Y[o][-1] for o in outs}}
    return res


#: Below the limits the pilot-step RK4 step is one linear map (:func:`_rk4_linear`); False = every step by
#: its four clipped stages (the reference of that shortcut, kept for tests).
_LINEAR_STEPS = True
#: The linear steps between two output samples as one block (powers of the step map) where every step's checks
#: pass (:func:`pilot_step_responses`); False = one linear step at a time (the reference of that shortcut).
_BLOCK_STEPS = True
#: A step is taken as linear only where every stage's actuator rate and position stay below (1 - this) of
#: their limits [-]: far enough that round-off cannot move a stage across a limit.
LINEAR_MARGIN = 1.0e-6


def _rk4_linear(A, BU, dt, ia, rv, pv):
    """The RK4 step of ``x' = A x + BU`` with no limit active, as ``X_new = Phi X + c0``, and the actuator
    rows of the four stages' derivatives and states as ``Mx X + m0``, with their bounds ``lim`` (rate, then
    position, each reduced by :data:`LINEAR_MARGIN`): built by running the stage recursion of
    :func:`pilot_step_responses` (k = A s + u; s2 = x + dt/2 k1, s3 = x + dt/2 k2, s4 = x + dt k3) on the
    identity (the x part) and on the unit input (the u part)."""
    n = A.shape[0]
    eye = np.eye(n)
    h = 0.5 * dt
    Sx, Su = [eye], [np.zeros((n, n))]                   # stage states (x part, u part)
    Kx, Ku = [], []
    for step in (h, h, dt, None):
        Kx.append(A @ Sx[-1])
        Ku.append(A @ Su[-1] + eye)
        if step is not None:
            Sx.append(eye + step * Kx[-1])
            Su.append(step * Ku[-1])
    Phi = eye + dt * (Kx[0] + 2 * Kx[1] + 2 * Kx[2] + Kx[3]) / 6.0
    c0 = dt * ((Ku[0] + 2 * Ku[1] + 2 * Ku[2] + Ku[3]) / 6.0) @ BU
    # the new state's actuator rows are checked too (against the position limit): then the position clip
    # after the step changes nothing and no limit flag can be set by it
    rows_x = [K[ia] for K in Kx] + [S[ia] for S in Sx] + [Phi[ia]]
    rows_u = [(K @ BU)[ia] for K in Ku] + [(S @ BU)[ia] for S in Su] + [c0[ia]]
    Mx, m0 = np.vstack(rows_x), np.vstack(rows_u)
    lim = np.vstack([rv * (1 - LINEAR_MARGIN)] * 4 + [pv * (1 - LINEAR_MARGIN)] * 5)
    return Phi, c0, Mx, m0, lim


def pilot_step_responses(cp: CommandPath, plant=None, *, steps: dict | None = None, t_end: float = 10.0,
                         dt: float = 0.002, linear: bool | None = None, block: bool | None = None) -> dict:
    """Responses to a step of each pilot input, with actuator position and rate limits applied.

    Fixed-step RK4 of ``x' = A x + B c``; the derivative of each first-order ``actuator:<input>``
    state is clipped to the case's rate limit and held at its position limit (``[input_limits]``,
    else 20 deg / 40 deg/s), so a saturating actuator shows. Returns per pilot input: times,
    the main outputs, actuator positions, whether a limit was reached, and the commanded value.

    A step none of whose four stages (nor the new state) comes within :data:`LINEAR_MARGIN` of a limit is
    taken as the one linear map the four unclipped stages make (:func:`_rk4_linear`; the same RK4 step, equal
    to round-off); ``linear=False`` takes every step by its clipped stages (the reference). Between two output
    samples the linear steps go as one block where all of them stay clear of the limits (:data:`_BLOCK_STEPS`;
    ``block=False``: one step at a time).
    """
    limits, acts, pos, rate, outs, rows, steps = _step_setup(cp, plant, steps)
    st = list(cp.states)
    nt = int(round(t_end / dt))
    every = max(1, int(round(0.05 / dt)))
    axes = list(steps.items())
    # all pilot inputs at once: column k of X is the state of the step of axes[k] (the columns do not
    # interact; the same RK4 step and limits as one loop per input, _pilot_step_responses_loop)
    U = np.zeros((len(cp.inputs), len(axes)))
    for k, (axis, size) in enumerate(axes):
        U[list(cp.inputs).index(axis), k] = size
    BU = cp.B @ U
    A = cp.A
    ia = np.array(list(acts.values()), dtype=int)
    names_a = list(acts)
    rv = np.array([rate[k] for k in names_a])[:, None]
    pv = np.array([pos[k] for k in names_a])[:, None]

    if ia.size and np.array_equal(ia, np.arange(ia[0], ia[0] + ia.size)):
        ia = slice(int(ia[0]), int(ia[0]) + len(names_a))      # contiguous actuator states: views, no copies
    n_act = len(names_a)

    def f(X):
        dX = A @ X
        dX += BU
        if n_act:
            di = dX[ia]
            np.clip(di, -rv, rv, out=di)
            xi = X[ia]
            di[((xi >= pv) & (di > 0)) | ((xi <= -pv) & (di < 0))] = 0.0
            dX[ia] = di
        return dX
    X = np.zeros((len(st), len(axes)))
    T = [0.0]
    Ys = [[np.zeros(len(axes))] for _ in outs]
    ACTs = [X[ia].copy()]
    hit_pos = np.zeros((n_act, len(axes)), dtype=bool)
    hit_rate = np.zeros((n_act, len(axes)), dtype=bool)
    crow = [(np.asarray(rows[o][0]), np.asarray(rows[o][1])) for o in outs]
    lin = _rk4_linear(A, BU, dt, ia, rv, pv) if (_LINEAR_STEPS if linear is None else linear) else None
    n = len(st)
    if lin is not None:
        Phi, c0, Mx, m0, lim = lin
        Mfull, mfull = np.vstack([Phi, Mx]), np.vstack([c0, m0])     # the step and its checks in one product
    blk = None
    if lin is not None and (_BLOCK_STEPS if block is None else block) and every > 1:
        # `every` linear steps at once: X_{k+j} = Phi^j X_k + s_j (s_j = Phi s_{j-1} + c0), and the checks of
        # step j (Mx X_{k+j-1} + m0) stacked for j = 1..every: where every check of the block passes, the
        # block is those steps (equal to round-off); otherwise its steps are taken one at a time
        Pj, sj = [np.eye(n)], [np.zeros_like(c0)]
        for _ in range(every):
            Pj.append(Phi @ Pj[-1])
            sj.append(Phi @ sj[-1] + c0)
        blk = (np.vstack([Mx @ Pj[j] for j in range(every)]), np.vstack([Mx @ sj[j] + m0 for j in range(every)]),
               np.vstack([lim] * every), Pj[every], sj[every])

    def record(i, X):
        T.append(i * dt)
        for y, (c, d) in zip(Ys, crow):
            y.append(c @ X + d @ U)
        ACTs.append(X[ia].copy())
    i = 0
    while i < nt:
        if blk is not None and i % every == 0 and i + every <= nt:
            G, g, limb, Pm, sm = blk
            Yb = G @ X
            Yb += g
            if (np.abs(Yb) <= limb).all():
                X = Pm @ X + sm
                i += every
                record(i, X)
                continue
        i += 1
        # where no column (pilot input) has a stage (or the new state) within LINEAR_MARGIN of a rate or
        # position limit, f is linear in all four stages: the RK4 step is Phi X + c0, the same step in one
        # product, and the position clip after it is the identity; otherwise (a limit near or active in any
        # column) the four clipped stages, as the reference
        linear_step = False
        if lin is not None:
            Y = Mfull @ X
            Y += mfull
            linear_step = bool((np.abs(Y[n:]) <= lim).all())
        if linear_step:
            X = Y[:n]
        else:
            k1 = f(X); k2 = f(X + 0.5 * dt * k1); k3 = f(X + 0.5 * dt * k2); k4 = f(X + dt * k3)
            dX = (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
            X = X + dt * dX
            if n_act:
                X[ia] = np.minimum(np.maximum(X[ia], -pv), pv)
                hit_pos |= np.abs(X[ia]) >= pv * (1 - 1e-9)
                hit_rate |= np.abs(k1[ia]) >= rv * (1 - 1e-9)
        if i % every == 0:
            record(i, X)
    res = {}
    for k, (axis, size) in enumerate(axes):
        Y = {o: [float(v[k]) for v in y] for o, y in zip(outs, Ys)}
        ACT = {a: [float(v[m, k]) for v in ACTs] for m, a in enumerate(names_a)}
        hit = {a: {"position": bool(hit_pos[m, k]), "rate": bool(hit_rate[m, k])} for m, a in enumerate(names_a)}
        res[axis] = {"architecture": cp.architecture[axis], "command": size, "command_unit": cp.units[axis],
                     "t": list(T), "outputs": Y, "actuators": ACT, "limits_reached": hit,
                     "limits": {"position_rad": pos, "rate_rad_s": rate,
                                "source": "the case file's [input_limits]" if limits else "defaults 20 deg, 40 deg/s"},
                     "final": {o: Y[o][-1] for o in outs}}
    return res


# ----------------------------------------------------------------------------- held commands

#: Held-command check: the steady value must be within this fraction of the command [-] (a check of the
#: command path's own algebra on the loop with its elements; not a cited requirement).
HELD_TOL = 0.02
#: Times [s] of the held-command check: the short-term pitch value on the full model, the steady values.
HELD_T_SHORT, HELD_T_STEADY = 5.0, 60.0


def held_command_check(cp: "CommandPath") -> dict:
    """What a held unit pilot command gives, per axis (issue 12: the steady state the architecture promises).

    * pitch stick: the commanded quantity (q, n_z or C*) at :data:`HELD_T_STEADY` with the speed held
      (``u' = 0``, an ideal autothrottle: the speed is not commanded, see module docstring), and on the full
      model at :data:`HELD_T_SHORT` and :data:`HELD_T_STEADY` s (short-term only: the speed drifts);
    * roll stick: the bank-angle rate (phi(t + 0.5) - phi(t - 0.5)) and beta at :data:`HELD_T_STEADY`;
    * pedals: beta at :data:`HELD_T_STEADY`.

    Each as a fraction of the command (``holds`` = within :data:`HELD_TOL`). Computed by the matrix
    exponential of the pilot loop (:meth:`CommandPath.steady_state`).
    """
    out_pitch = {"pitch_rate": "q", "load_factor": "nz", "cstar": "cstar"}[cp.architecture["pitch_stick"]]
    held = cp
    if "u" in cp.states:
        A = cp.A.copy()
        A[list(cp.states).index("u")] = 0.0
        held = dataclasses.replace(cp, A=A)
    T = HELD_T_STEADY
    pitch_held = held.steady_state("pitch_stick", out_pitch, T)
    phi_rate = cp.steady_state("roll_stick", "phi", T + 0.5) - cp.steady_state("roll_stick", "phi", T - 0.5)
    beta_roll = cp.steady_state("roll_stick", "beta", T)
    beta_ped = cp.steady_state("pedals", "beta", T)
    ok = lambda v: bool(abs(v - 1.0) <= HELD_TOL)  # noqa: E731
    return {
        "pitch_stick": {"output": out_pitch, "speed_held": pitch_held, "holds": ok(pitch_held),
                        "full_model_short": cp.steady_state("pitch_stick", out_pitch, HELD_T_SHORT),
                        "full_model_steady": cp.steady_state("pitch_stick", out_pitch, T),
                        "t_short_s": HELD_T_SHORT, "t_steady_s": T,
                        "note": "short-term hold: the speed is not commanded (no thrust input in the model); with "
                                "the speed held (ideal autothrottle) the held command gives the value asked; on the "
                                "full model the speed drifts and the value decays (full_model_steady)"},
        "roll_stick": {"output": "bank-angle rate", "value": phi_rate, "beta": beta_roll,
                       "holds": ok(phi_rate) and abs(beta_roll) <= HELD_TOL, "t_s": T},
        "pedals": {"output": "beta", "value": beta_ped, "holds": ok(beta_ped), "t_s": T},
        "tolerance": HELD_TOL, "per": "unit command (values are fractions of the command)"}


# ----------------------------------------------------------------------------- the design step

def _drop_none(x):
    if isinstance(x, dict):
        return {k: _drop_none(v) for k, v in x.items() if v is not None}
    if isinstance(x, (list, tuple)):
        return [_drop_none(v) for v in x]
    return x


def command_path_step(result, model, *, architecture: dict | None = None, elements: LoopElements | None = None,
                      delay_spec: str = "mil-f-8785c-time-delay"):
    """The design's command-path step (issue 12 item 6): build the command path on the chosen
    regulator, grade the pilot-input closed loop through its equivalent low-order systems
    (MIL-F-8785C on the LOES parameters + the allowable equivalent time delay), simulate the pilot
    steps, and fold the outcome into the design result.

    ``result`` is a :class:`fbwhq.design.DesignResult` (its ``synthesis`` holds the controller); the
    returned copy has ``command_path`` (a dict: the command path, ``equivalent``, ``pilot_steps``,
    ``active_criteria``, ``met``), ``target_met`` = the modal target AND the equivalent-system target
    (every equivalent level and time delay at the target Level, every fit within the mismatch guidance),
    and the reasons / notes extended. Only for a MIL-F-8785C design (the equivalent-system rules are
    that spec's); otherwise the step is recorded as not applied.
    """
    from ..equivalent import grade_equivalent  # noqa: PLC0415
    from ..grading import grade  # noqa: PLC0415

    level = {"level1": 1, "level2": 2}.get(result.target, 1)
    spec_id = result.open_loop.spec
    cls, cat = result.open_loop.aircraft_class, result.open_loop.category
    out: dict = {"applied": False}
    ctl = getattr(result.synthesis, "controller", None)
    if spec_id != "mil-f-8785c" or ctl is None:
        out["reason"] = (f"spec {spec_id!r}: the equivalent-system grading is MIL-F-8785C's; not applied"
                         if ctl is not None else "no controller")
        return dataclasses.replace(result, notes=list(result.notes) + [f"command path: {out['reason']}"])
    if elements is None:
        table = model.extra.get("loop_elements") if isinstance(model.extra, dict) else None
        elements = LoopElements.from_dict(table) if table else DEFAULT_LOOP_ELEMENTS
    try:
        cp = design_command_path(model, ctl, architecture=architecture, elements=elements)
    except CommandPathError as err:
        out["reason"] = str(err)
        return dataclasses.replace(result, target_met=False, reasons=list(result.reasons) + [f"command path: {err}"])
    pm = cp.pilot_model(model)
    eq = grade_equivalent(pm, "mil-f-8785c", delay_spec=delay_spec, aircraft_class=cls, category=cat,
                          modal_values=result.open_loop.values, n_alpha=pm.condition.n_alpha)
    tried = []
    # the designed part of the command path: where an axis's equivalent delay (or fit) misses the target, a
    # lead prefilter on that pilot input cancels the lag of the loop elements in the command path
    # (lead_prefilters: derived from this loop's actuator and delay, not tuned); the first that meets it is kept
    for axis, item, fit in (("pitch_stick", "time_delay_pitch", "pitch"), ("roll_stick", "time_delay_roll", "roll")):
        if eq.levels.get(item, 4) <= level and eq.fit_ok.get(fit, False):
            continue
        tau_key = "tau_e_pitch" if fit == "pitch" else "tau_e_roll"
        f0 = eq.fits.get(fit)
        tried.append({"axis": axis, "prefilter": None, "why": "without a prefilter (the reason for the trials)",
                      "level": eq.levels.get(item), "tau_e": (eq.values.get(item) or {}).get(tau_key),
                      "fit_ok": eq.fit_ok.get(fit), "mismatch": f0.get("mismatch") if isinstance(f0, dict) else None,
                      "form": f0.get("form") if isinstance(f0, dict) else None, "met": False})
        for T1, T2, why in lead_prefilters(cp, model, ctl, axis):
            pf = {**cp.prefilter, axis: (T1, T2)}
            cp2 = design_command_path(model, ctl, architecture=cp.architecture, elements=elements, prefilter=pf)
            pm2 = cp2.pilot_model(model)
            eq2 = grade_equivalent(pm2, "mil-f-8785c", delay_spec=delay_spec, aircraft_class=cls, category=cat,
                                   modal_values=result.open_loop.values, n_alpha=pm2.condition.n_alpha)
            ok = eq2.levels.get(item, 4) <= level and eq2.fit_ok.get(fit, False)
            f2 = eq2.fits.get(fit)
            tried.append({"axis": axis, "prefilter": [T1, T2], "why": why, "level": eq2.levels.get(item),
                          "mismatch": f2.get("mismatch") if isinstance(f2, dict) else None,
                          "form": f2.get("form") if isinstance(f2, dict) else None,
                          "tau_e": (eq2.values.get(item) or {}).get(tau_key), "fit_ok": eq2.fit_ok.get(fit), "met": ok})
            if ok:
                cp, pm, eq = cp2, pm2, eq2
                break
    modal = grade(pm, "mil-f-8785c", aircraft_class=cls, category=cat, equivalent=False)
    bad = {k: v for k, v in eq.levels.items() if v > level}
    poor = [k for k, ok in eq.fit_ok.items() if not ok]
    missing = [k for k in ("short_period", "cap", "roll", "dutch_roll", "time_delay_pitch", "time_delay_roll")
               if k not in eq.levels]
    met_eq = not bad and not poor and not missing
    stable = bool(np.max(np.linalg.eigvals(cp.A).real) <= 1e-9)
    reasons = []
    for k, v in bad.items():
        g = eq.grades[k]
        c = g.criterion or {}
        reasons.append(f"equivalent system: {k} Level {v} ({c.get('quantity')} = {g.value}, {c.get('source', '')})")
    reasons += [f"equivalent system: {k} fit is poor (mismatch above guidance): not graded as met" for k in poor]
    reasons += [f"equivalent system: {k} not graded ({eq.not_graded.get(k, 'no fit')})" for k in missing]
    if met_eq:
        reasons.append(f"equivalent system (LOES of the pilot-input responses, loop elements in the loop): every "
                       f"mode and both equivalent time delays at Level {level} or better")
    active = {"modal": f"{spec_id} on the closed-loop eigenvalues (regulator alone, no loop elements)",
              "equivalent": "mil-f-8785c on the LOES parameters: short_period (zeta_sp_e, omega_sp_e), cap "
                            "(omega_sp_e^2/(n/alpha)), roll (tau_R_e), dutch_roll (zeta_d_e, omega_d_e); phugoid and "
                            "spiral modal (no LOES form)",
              "time_delay": f"{delay_spec}: tau_e_pitch, tau_e_roll",
              "mismatch": "fits within the (unverified) mismatch guidance 10",
              "not_active": "mil-std-1797a (bandwidth / dropback / omega_sp T_theta2) not part of the level1 target"}
    held = held_command_check(cp)
    held_ok = all(held[a]["holds"] for a in PILOT_INPUTS)
    for a in PILOT_INPUTS:
        if not held[a]["holds"]:
            reasons.append(f"held command: {a} does not hold (steady value "
                           f"{held[a].get('speed_held', held[a].get('value')):.4g} of the command)")
    active["held_commands"] = (f"a held pilot command gives the steady value asked within {HELD_TOL:.0%} "
                               "(pitch with the speed held: short-term hold only)")
    out = {"applied": True, "command_path": cp.to_dict(), "equivalent": eq.to_dict(), "prefilter_trials": tried,
           "held_commands": held,
           "pilot_loop_modal_levels": dict(modal.levels), "pilot_loop_stable": stable,
           "pilot_steps": pilot_step_responses(cp, model), "active_criteria": active, "met": met_eq and stable and held_ok,
           "model_table": _drop_none(cp.model_table())}
    notes = list(result.notes) + [f"command path: {n}" for n in cp.notes] + [f"equivalent: {w}" for w in eq.words]
    hp = held["pitch_stick"]
    notes.append(f"held pitch command ({hp['output']}): {hp['speed_held']:.3f} of the command with the speed held; on "
                 f"the full model {hp['full_model_short']:.3f} at {hp['t_short_s']:g} s, {hp['full_model_steady']:.3f} "
                 f"at {hp['t_steady_s']:g} s (short-term hold only: the speed is not commanded)")
    for t in tried:
        if t["met"] and t["prefilter"]:
            notes.append(f"command path: {t['axis']} lead prefilter ({t['prefilter'][0]:.4g} s + 1)/"
                         f"({t['prefilter'][1]:.4g} s + 1): {t['why']}")
    for axis, r in out["pilot_steps"].items():
        hits = [f"{k} {w}" for k, h in r["limits_reached"].items() for w, v in h.items() if v]
        if hits:
            notes.append(f"pilot step {axis} ({r['command']:.4g} {r['command_unit']}): actuator limit reached: "
                         + ", ".join(hits) + " (the response is limited, see command_path.pilot_steps)")
    # a failing equivalent-system / held-command item is said first (the CLI's one-line reason reads the first ones)
    failing = [x for x in reasons if not x.startswith("equivalent system (LOES")]
    passing = [x for x in reasons if x.startswith("equivalent system (LOES")]
    if not stable:
        failing.insert(0, "command path: the pilot-input closed loop (loop elements in the loop) is unstable")
    # (the modal/gate reasons stay first when the modal target itself failed)
    merged = (failing + list(result.reasons) + passing if failing and result.target_met
              else list(result.reasons) + failing + passing)
    return dataclasses.replace(result, target_met=bool(result.target_met and out["met"]),
                               reasons=merged, notes=notes, command_path=out)


def command_path_lines(cp_out: dict | None) -> list:
    """Text lines of a design's command-path step (``DesignResult.command_path``) for the design's text output:
    architecture and prefilters, the equivalent time delays against the limit, the held-command check and the
    pilot steps (end values, limits reached)."""
    if not cp_out:
        return []
    if not cp_out.get("applied"):
        return ["", f"command path: not applied ({cp_out.get('reason', '')})"]
    c = cp_out["command_path"]
    eq = cp_out.get("equivalent") or {}
    val = eq.get("values") or {}
    lines = ["", "command path (pilot inputs; loop elements: delay "
             f"{c['loop_elements']['delay_s'] * 1e3:.4g} ms, ZOH {c['loop_elements']['sample_rate_hz']} Hz, sensor lag "
             f"{c['loop_elements']['sensor_lag_s'] * 1e3:.4g} ms, budget {c['loop_elements']['budget_s']:g} s): "
             + ", ".join(f"{k} {v}" for k, v in c["architecture"].items())]
    for a, (T1, T2) in (c.get("prefilter") or {}).items():
        lines.append(f"  prefilter {a}: ({T1:.4g} s + 1)/({T2:.4g} s + 1)")
    lv = eq.get("levels") or {}
    for item, key in (("time_delay_pitch", "tau_e_pitch"), ("time_delay_roll", "tau_e_roll")):
        v = (val.get(item) or {}).get(key)
        if v is not None:
            lines.append(f"  {key} = {v:.4g} s (Level {lv.get(item, '-')}; Level 1 limit {DELAY_BUDGET:g} s)")
    fits = eq.get("fits") or {}
    for ax, f in fits.items():
        if isinstance(f, dict):
            lines.append(f"  LOES {ax}: {f.get('form')}, mismatch {f.get('mismatch', float('nan')):.3g}"
                         + ("" if f.get("within_guidance", True) else " (POOR FIT)"))
    lines.append("  equivalent-system levels: " + ", ".join(f"{k} {v}" for k, v in lv.items()))
    h = cp_out.get("held_commands") or {}
    if h:
        hp, hr, hd = h["pitch_stick"], h["roll_stick"], h["pedals"]
        lines.append(f"  held commands (fraction of the command): pitch {hp['output']} {hp['speed_held']:.3f} with the "
                     f"speed held, {hp['full_model_short']:.3f} at {hp['t_short_s']:g} s and {hp['full_model_steady']:.3f} "
                     f"at {hp['t_steady_s']:g} s on the full model (short-term hold only: speed not commanded); roll "
                     f"bank-angle rate {hr['value']:.3f} (beta {hr['beta']:.2g}); pedals beta {hd['value']:.3f}")
    for a, st in (cp_out.get("pilot_steps") or {}).items():
        fin = st["final"]
        hits = [f"{k} {w}" for k, hh in st["limits_reached"].items() for w, v in hh.items() if v]
        lines.append(f"  pilot step {a} {st['command']:.4g} {st['command_unit']}, at {st['t'][-1]:g} s: "
                     + ", ".join(f"{o} {fin[o]:.4g}" for o in ("q", "nz", "p", "phi", "beta") if o in fin)
                     + f"; limits reached: {', '.join(hits) or 'none'}")
    return lines
