"""Closed-loop time responses to stated inputs: deflections, rates, step metrics (docs/loops.md).

The closed loop is the :class:`~fbwhq.loops.broken.LoopAtInputs` closed by ``u = r - y``::

    x' = A_cl x + B_r r + E g(t),    A_cl = A - B M C,  B_r = B M,  M = (I + D)^-1

- **pilot step** of stated size [rad] at one actuator input (the break point ``r_i``; with no command path yet,
  issue 12, this is the pilot's input as the actuator sees it), by default a ``"ramp-step"`` reaching its
  size in 0.5 s: a true step tests the actuator, not the loop (a first-order actuator of bandwidth ``bw``
  moves at ``bw x size`` at ``t = 0+``: 15 rad/s x 5 deg = 75 deg/s, beyond a 40 deg/s rate limit with no
  feedback at all). Step metrics are always those of the true step (the linear response scaled);
- **gust** of stated size [m/s] along ``w`` (alpha gust) or ``v`` (beta gust): the air moves, the
  aerodynamic forces and moments respond to the relative velocity, so ``E = -(aerodynamic part of column w
  or v of the plant A)`` (force and moment rows; gust-rate and gust-gradient terms are neglected). Shapes:
  ``"1-cosine"`` ``g(t) = G/2 (1 - cos(2 pi t / T_g))`` for ``0 <= t <= T_g`` (then 0), or ``"step"``.

Surface deflections are ``delta = deflection_C x + deflection_D u`` (the actuator states where the loop has
actuators), rates ``delta'`` from the same closed loop (``(Cd A_cl) x + ...``), both checked against limits.
Without an actuator the deflection follows a step command instantly: its rate at ``t = 0`` is unbounded and
is reported as such (``rate_unbounded_at_step``), the rate thereafter from the closed loop.

Step metrics (10-90 % rise, 2 % settling, overshoot) are given only where a steady state exists: the closed
loop is stable (finite DC gain), the steady state is not ~0 relative to the peak (``|y_ss| >= 5 %`` of
``max |y|``; else the response is a pulse, e.g. pitch rate with theta fed back), and the response is inside
the 2 % band of ``y_ss`` over the last 10 % of the window. Otherwise the metrics are ``None`` with the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import FbwhqError

__all__ = ["Scenario", "Response", "default_scenarios", "simulate", "simulate_many", "step_metrics", "limit_checks",
           "DEFAULT_PILOT_STEP", "DEFAULT_GUST", "DEFAULT_GUST_DURATION", "DEFAULT_T_END"]

#: Pilot step at each actuator input [rad] (5 deg of surface command; our choice, not a spec value).
DEFAULT_PILOT_STEP = math.radians(5.0)
#: Time a pilot input takes to reach its size [s] (our choice: a stick is not moved in zero time).
DEFAULT_PILOT_RAMP = 0.5
#: Peak gust velocity per axis [m/s] (our choice, not a spec value) and its 1-cosine duration [s].
DEFAULT_GUST = {"w": 5.0, "v": 5.0}
DEFAULT_GUST_DURATION = 2.0
DEFAULT_T_END = 30.0
DEFAULT_N = 3001
STEADY_FRACTION = 0.05
SETTLE_BAND = 0.02


@dataclass(frozen=True)
class Scenario:
    """One stated input: ``kind`` ``"pilot_step"`` (``axis`` = an actuator input, ``size`` [rad]) or ``"gust"``
    (``axis`` = ``"w"`` or ``"v"``, ``size`` [m/s] peak). ``shape``: ``"step"``, ``"ramp-step"`` (linear to
    ``size`` over ``duration`` [s], then held) or ``"1-cosine"`` (``duration`` [s] long, then 0)."""

    name: str
    kind: str
    axis: str
    size: float
    shape: str = "step"
    duration: float | None = None

    def to_dict(self) -> dict:
        unit = "rad" if self.kind == "pilot_step" else "m/s"
        return {"name": self.name, "kind": self.kind, "axis": self.axis, "size": self.size, "unit": unit,
                "shape": self.shape, "duration_s": self.duration}

    def derivative(self, t: np.ndarray) -> np.ndarray:
        """d signal / dt away from the jumps (a step's impulse at t = 0 is not included)."""
        if self.shape == "step":
            return np.zeros_like(t)
        T = float(self.duration)
        if self.shape == "ramp-step":
            return np.where(t < T, self.size / T, 0.0)
        if self.shape == "1-cosine":
            return np.where(t <= T, 0.5 * self.size * (2 * np.pi / T) * np.sin(2 * np.pi * t / T), 0.0)
        return self.signal(t)  # raises the shape error

    def signal(self, t: np.ndarray) -> np.ndarray:
        if self.shape == "step":
            return np.full_like(t, self.size)
        if self.shape == "ramp-step":
            T = float(self.duration)
            return self.size * np.clip(t / T, 0.0, 1.0)
        if self.shape == "1-cosine":
            T = float(self.duration)
            return np.where(t <= T, 0.5 * self.size * (1 - np.cos(2 * np.pi * t / T)), 0.0)
        raise FbwhqError(f"scenario {self.name!r}: shape {self.shape!r}, expected 'step', 'ramp-step' or '1-cosine'")


def default_scenarios(inputs, *, pilot_step: float | dict = DEFAULT_PILOT_STEP, pilot_ramp: float | None = DEFAULT_PILOT_RAMP,
                      gust: dict | None = None, gust_duration: float = DEFAULT_GUST_DURATION,
                      gust_shape: str = "1-cosine", plant_states=("w", "v")) -> list:
    """A pilot step at each input (a ramp-step over ``pilot_ramp`` s; None: a true step) and a gust along
    ``w`` and ``v`` (where those states exist)."""
    out = []
    for i in inputs:
        size = pilot_step.get(i) if isinstance(pilot_step, dict) else pilot_step
        if size:
            out.append(Scenario(name=f"pilot_step:{i}", kind="pilot_step", axis=i, size=float(size),
                                shape="step" if not pilot_ramp else "ramp-step",
                                duration=None if not pilot_ramp else float(pilot_ramp)))
    for ax, g in (DEFAULT_GUST if gust is None else gust).items():
        if ax in plant_states and g:
            out.append(Scenario(name=f"gust:{ax}", kind="gust", axis=ax, size=float(g), shape=gust_shape,
                                duration=float(gust_duration) if gust_shape == "1-cosine" else None))
    return out


@dataclass(frozen=True, eq=False)
class Response:
    scenario: Scenario
    t: np.ndarray
    deflection: dict          # input -> array [rad]
    rate: dict                # input -> array [rad/s]
    outputs: dict             # name -> array
    metrics: dict             # output name -> dict or {"metrics": None, "reason": ...} (pilot steps only)
    peak_deflection: dict     # input -> max |delta| [rad]
    peak_rate: dict           # input -> max |delta'| [rad/s]
    rate_unbounded_at_step: dict = field(default_factory=dict)
    notes: tuple = ()

    def to_dict(self, traces: bool = False) -> dict:
        d = {"scenario": self.scenario.to_dict(), "peak_deflection_rad": dict(self.peak_deflection),
             "peak_rate_rad_s": dict(self.peak_rate), "rate_unbounded_at_step": dict(self.rate_unbounded_at_step),
             "metrics": self.metrics, "t_end_s": float(self.t[-1]), "notes": list(self.notes)}
        if traces:
            d["t"] = self.t.tolist()
            d["deflection"] = {k: v.tolist() for k, v in self.deflection.items()}
            d["rate"] = {k: v.tolist() for k, v in self.rate.items()}
            d["outputs"] = {k: v.tolist() for k, v in self.outputs.items()}
        return d


def _plant_states(loop):
    ps = loop.elements.get("plant_states") if isinstance(loop.elements, dict) else None
    return list(ps) if ps else [s for s in loop.states if ":" not in s]


def _output_rows(loop, speed):
    ps = _plant_states(loop)
    N = len(loop.states)
    rows = {}
    for s in ("q", "p", "r", "theta", "phi", "u"):
        if s in ps:
            c = np.zeros(N)
            c[loop.states.index(s)] = 1.0
            rows[s] = c
    if speed:
        for s, name in (("w", "alpha"), ("v", "beta")):
            if s in ps:
                c = np.zeros(N)
                c[loop.states.index(s)] = 1.0 / speed
                rows[name] = c
    return rows


def step_metrics(t, y, y_ss) -> dict:
    """Rise (10-90 %), 2 % settling, overshoot of ``y`` towards ``y_ss``, or ``None`` metrics with the reason."""
    import control  # noqa: PLC0415

    t = np.asarray(t, float)
    y = np.asarray(y, float)
    peak = float(np.max(np.abs(y))) if y.size else 0.0
    if y_ss is None or not np.isfinite(y_ss):
        return {"metrics": None, "reason": "no finite steady state (closed loop unstable or singular)"}
    if peak == 0 or abs(y_ss) < STEADY_FRACTION * peak:
        return {"metrics": None, "steady_state": float(y_ss),
                "reason": f"steady state {y_ss:.3g} is below {STEADY_FRACTION:.0%} of the peak |y| {peak:.3g}: the "
                          "response is a pulse, rise time and overshoot are undefined"}
    tail = t >= t[-1] - 0.1 * (t[-1] - t[0])
    if np.max(np.abs(y[tail] - y_ss)) > SETTLE_BAND * abs(y_ss):
        return {"metrics": None, "steady_state": float(y_ss),
                "reason": f"not inside the {SETTLE_BAND:.0%} band of the steady state {y_ss:.3g} over the last 10 % "
                          f"of the {t[-1]:.3g} s window"}
    si = control.step_info(y, T=t, yfinal=float(y_ss), SettlingTimeThreshold=SETTLE_BAND)
    return {"metrics": {"rise_time_s": float(si["RiseTime"]), "settling_time_s": float(si["SettlingTime"]),
                        "overshoot_percent": float(si["Overshoot"]), "peak": float(si["Peak"]),
                        "steady_state": float(y_ss)}, "reason": None}


def _common(loop, speed):
    """What every scenario of ``loop`` shares: ``(A_cl, B_r, Cd, Dd, plant states, output rows, Cy)``."""
    p = loop.n_inputs
    N = len(loop.states)
    A_cl, B_r = loop.closed_loop_with_commands()
    M = np.linalg.inv(np.eye(p) + loop.D)
    Cd = loop.deflection_C - (loop.deflection_D[:, None] * (M @ loop.C))
    Dd = loop.deflection_D[:, None] * M
    rows = _output_rows(loop, speed)
    Cy = np.array(list(rows.values())) if rows else np.zeros((0, N))
    return A_cl, B_r, Cd, Dd, _plant_states(loop), rows, Cy


def _input_of(loop, scenario, B_r, Dd, ps, plant_A):
    """``(E, Dg)`` of one scenario: where its signal enters the closed loop and the deflections."""
    p = loop.n_inputs
    N = len(loop.states)
    if scenario.kind == "pilot_step":
        if scenario.axis not in loop.inputs:
            raise FbwhqError(f"scenario {scenario.name!r}: input {scenario.axis!r} is not one of {list(loop.inputs)}")
        j = loop.inputs.index(scenario.axis)
        return B_r[:, [j]], Dd[:, [j]]
    if scenario.kind == "gust":
        if plant_A is None:
            raise FbwhqError(f"scenario {scenario.name!r}: a gust needs plant_A (the airframe A over {ps})")
        if scenario.axis not in ps:
            raise FbwhqError(f"scenario {scenario.name!r}: gust axis {scenario.axis!r} is not a plant state {ps}")
        PA = np.asarray(plant_A, float)
        if PA.shape != (len(ps), len(ps)):
            raise FbwhqError(f"plant_A has shape {PA.shape}, expected ({len(ps)}, {len(ps)})")
        col = PA[:, ps.index(scenario.axis)].copy()
        for i, s in enumerate(ps):
            if s not in ("u", "w", "v", "q", "p", "r"):
                col[i] = 0.0  # kinematic rows do not see the air
        E = np.zeros((N, 1))
        for i, s in enumerate(ps):
            E[loop.states.index(s), 0] = -col[i]
        return E, np.zeros((p, 1))
    raise FbwhqError(f"scenario {scenario.name!r}: kind {scenario.kind!r}, expected 'pilot_step' or 'gust'")


def _time(t_end, n):
    if not (t_end > 0 and n >= 10):
        raise FbwhqError(f"t_end = {t_end!r} s, n = {n!r}: expected t_end > 0 and n >= 10")
    return np.linspace(0.0, float(t_end), int(n))


def _response(loop, scenario, t, A_cl, E, Dg, rows, Y, ystep, *, stable=None) -> Response:
    """The :class:`Response` from the outputs ``Y`` (rows: outputs, deflections, deflection rates without the
    direct term) of the scenario's input and, for a ramp-step pilot input, the true step's outputs ``ystep``.
    ``stable``: whether ``A_cl`` is stable, when the caller knows (:func:`simulate_many`: once for all scenarios)."""
    p = loop.n_inputs
    ny = len(rows)
    outs = {k: Y[i] for i, k in enumerate(rows)}
    defl = {u: Y[ny + i] for i, u in enumerate(loop.inputs)}
    gdot = scenario.derivative(t)
    rate = {u: Y[ny + p + i] + Dg[i, 0] * gdot for i, u in enumerate(loop.inputs)}
    unbounded = {}
    notes = []
    if scenario.shape == "step":
        for i, u in enumerate(loop.inputs):
            if abs(Dg[i, 0]) > 0:
                unbounded[u] = True
        if unbounded:
            notes.append("no actuator model on " + ", ".join(unbounded) + ": the deflection jumps at t = 0 (rate "
                         "unbounded there); peak rates are those after the jump")
    metrics = {}
    if scenario.kind == "pilot_step":
        if stable is None:
            stable = bool(np.all(np.linalg.eigvals(A_cl).real < 0))
        if scenario.shape == "step":
            ystep = outs
        x_ss = np.linalg.solve(-A_cl, E[:, 0]) if stable else None   # one solve for every output row
        for k, c in rows.items():
            y_ss = None
            if stable:
                y_ss = float(c @ x_ss * scenario.size)
            metrics[k] = step_metrics(t, ystep[k], y_ss)
    return Response(scenario=scenario, t=t, deflection=defl, rate=rate, outputs=outs, metrics=metrics,
                    peak_deflection={u: float(np.max(np.abs(v))) for u, v in defl.items()},
                    peak_rate={u: float(np.max(np.abs(v))) for u, v in rate.items()},
                    rate_unbounded_at_step=unbounded, notes=tuple(notes))


def simulate(loop, scenario: Scenario, *, plant_A=None, speed: float | None = None, t_end: float = DEFAULT_T_END,
             n: int = DEFAULT_N) -> Response:
    """Closed-loop response of ``loop`` to one :class:`Scenario` (module docstring), by
    :func:`control.forced_response` (the reference of :func:`simulate_many`).

    ``plant_A`` (the airframe ``A`` over the plant states) is needed for gusts; ``speed`` [m/s] adds the
    outputs ``alpha`` and ``beta``.
    """
    import control  # noqa: PLC0415

    A_cl, B_r, Cd, Dd, ps, rows, Cy = _common(loop, speed)
    E, Dg = _input_of(loop, scenario, B_r, Dd, ps, plant_A)
    t = _time(t_end, n)
    g = scenario.signal(t)
    C_all = np.vstack([Cy, Cd, Cd @ A_cl])
    D_all = np.vstack([np.zeros((Cy.shape[0], 1)), Dg, Cd @ E])
    sys = control.ss(A_cl, E, C_all, D_all)
    res = control.forced_response(sys, T=t, U=g[None, :])
    Y = np.atleast_2d(res.outputs)
    ystep = None
    if scenario.kind == "pilot_step" and scenario.shape != "step":  # metrics are those of the true step
        rs = control.forced_response(control.ss(A_cl, E, Cy, np.zeros((Cy.shape[0], 1))), T=t,
                                     U=np.full((1, len(t)), scenario.size))
        Ys = np.atleast_2d(rs.outputs)
        ystep = {k: Ys[i] for i, k in enumerate(rows)}
    return _response(loop, scenario, t, A_cl, E, Dg, rows, Y, ystep)


#: Steps per block of :func:`_lti_foh` (about the square root of :data:`DEFAULT_N`).
_BLOCK = 56


def _lti_foh(A, E, U, dt):
    """States ``X`` (n_steps, N, S) of ``x' = A x + E[:, s] u_s(t)``, ``x(0) = 0``, for the S inputs ``U`` (S, n_steps)
    interpolated linearly between the samples: the discretisation of :func:`control.forced_response` for each input
    (the matrix exponential of ``[[A dt, e dt, 0], [0, 0, 1], [0, 0, 0]]`` that it builds for one input, so ``Ad``,
    ``Bd0``, ``Bd1`` are its numbers; ``x_i = Ad x_(i-1) + Bd0 u_(i-1) + Bd1 u_i``), the recursion evaluated for all
    inputs at once in blocks of :data:`_BLOCK` steps (zero-start responses of every block together, then the block
    starts, then ``Ad^j`` times them) instead of one step at a time."""
    from scipy.linalg import expm  # noqa: PLC0415

    N, S = E.shape
    n = U.shape[1]
    Ad = np.empty((S, N, N))
    Bd0 = np.empty((S, N))
    Bd1 = np.empty((S, N))
    done = {}
    for s in range(S):   # as control.forced_response builds it for a one-input system
        key = E[:, s].tobytes()
        if key in done:  # the same column (a ramp-step and its true step): the same exponential
            j = done[key]
            Ad[s], Bd1[s], Bd0[s] = Ad[j], Bd1[j], Bd0[j]
            continue
        done[key] = s
        Mx = np.block([[A * dt, E[:, [s]] * dt, np.zeros((N, 1))], [np.zeros((1, N + 1)), np.identity(1)],
                       [np.zeros((1, N + 2))]])
        eM = expm(Mx)
        Ad[s] = eM[:N, :N]
        Bd1[s] = eM[:N, N + 1]
        Bd0[s] = eM[:N, N] - Bd1[s]
    # forcing of step i (1..n-1): F[i-1, s] = Bd0[s] u_s[i-1] + Bd1[s] u_s[i] (the samples time-major first: the
    # same products on a contiguous copy)
    Ut = np.ascontiguousarray(U.T)
    F = Bd0[None, :, :] * Ut[:-1, :, None] + Bd1[None, :, :] * Ut[1:, :, None]
    m = n - 1
    b = max(1, min(_BLOCK, m))
    nb = -(-m // b)
    Fp = np.zeros((nb * b, S, N))
    Fp[:m] = F
    Fb = Fp.reshape(nb, b, S, N)
    # zero-start response inside every block at once: Y[k, j] = sum_(l <= j) Ad^(j-l) F[k, l]
    Y = np.empty_like(Fb)
    y = np.zeros((nb, S, N))
    for j in range(b):
        y = np.matmul(Ad[None], y[..., None])[..., 0] + Fb[:, j]
        Y[:, j] = y
    P = np.empty((b, S, N, N))   # P[j] = Ad^(j+1)
    P[0] = Ad
    for j in range(1, b):
        P[j] = np.matmul(Ad, P[j - 1])
    starts = np.zeros((nb, S, N))   # the state before each block
    for k in range(1, nb):
        starts[k] = np.matmul(P[b - 1], starts[k - 1][..., None])[..., 0] + Y[k - 1, b - 1]
    Xb = Y + np.matmul(P[None], starts[:, None, :, :, None])[..., 0]   # Ad^(j+1) x_start of every block
    X = np.zeros((n, S, N))
    X[1:] = Xb.reshape(nb * b, S, N)[:m]
    return X.transpose(0, 2, 1)


def simulate_many(loop, scenarios, *, plant_A=None, speed: float | None = None, t_end: float = DEFAULT_T_END,
                  n: int = DEFAULT_N) -> list:
    """``[simulate(loop, s, ...) for s in scenarios]`` with one discretisation for all of them (and the true
    steps behind the ramp-step metrics): the same exact first-order-hold discretisation as
    :func:`control.forced_response`, the recursion over all inputs at once in blocks (:func:`_lti_foh`).
    Equal to :func:`simulate` to round-off (tests/test_checks_perf.py)."""
    scenarios = list(scenarios)
    if not scenarios:
        return []
    A_cl, B_r, Cd, Dd, ps, rows, Cy = _common(loop, speed)
    t = _time(t_end, n)
    cols, sigs, parts = [], [], []
    for sc in scenarios:
        E, Dg = _input_of(loop, sc, B_r, Dd, ps, plant_A)
        k = len(cols)
        cols.append(E[:, 0])
        sigs.append(sc.signal(t))
        ks = None
        if sc.kind == "pilot_step" and sc.shape != "step":
            ks = len(cols)
            cols.append(E[:, 0])
            sigs.append(np.full(len(t), sc.size))
        parts.append((sc, E, Dg, k, ks))
    U = np.array(sigs)
    X = _lti_foh(A_cl, np.array(cols).T, U, t[1] - t[0])
    C_all = np.vstack([Cy, Cd, Cd @ A_cl])
    stable = bool(np.all(np.linalg.eigvals(A_cl).real < 0))   # once (each _response asked it again)
    out = []
    for sc, E, Dg, k, ks in parts:
        D_all = np.vstack([np.zeros((Cy.shape[0], 1)), Dg, Cd @ E])
        Y = C_all @ X[:, :, k].T + D_all @ U[[k]]
        ystep = None
        if ks is not None:
            Ys = Cy @ X[:, :, ks].T
            ystep = {name: Ys[i] for i, name in enumerate(rows)}
        out.append(_response(loop, sc, t, A_cl, E, Dg, rows, Y, ystep, stable=stable))
    return out


def limit_checks(responses, deflection_limits: dict | None, rate_limits: dict | None) -> list:
    """One record per (scenario, input, quantity) with a limit: ``{"scenario", "input", "quantity", "value",
    "limit", "passed"}``; a rate unbounded at a step fails its rate limit."""
    out = []
    for r in responses:
        for u in r.peak_deflection:
            lim = (deflection_limits or {}).get(u)
            if lim is not None:
                v = r.peak_deflection[u]
                out.append({"scenario": r.scenario.name, "input": u, "quantity": "deflection", "value": v,
                            "limit": float(lim), "unit": "rad", "passed": bool(v <= lim)})
            lim = (rate_limits or {}).get(u)
            if lim is not None:
                v = math.inf if r.rate_unbounded_at_step.get(u) else r.peak_rate[u]
                out.append({"scenario": r.scenario.name, "input": u, "quantity": "rate", "value": v,
                            "limit": float(lim), "unit": "rad/s", "passed": bool(v <= lim)})
    return out
