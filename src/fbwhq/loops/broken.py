"""The loop transfer broken at the actuator inputs.

:class:`LoopAtInputs` holds ``L(s) = C (sI - A)^-1 B + D`` as a state-space system whose inputs are
the actuator commands (the break points) and whose outputs are what the controller feeds back to
those commands. The loop is closed by ``u = -y`` (negative feedback, unit gain), so that::

    A_cl = A - B (I + D)^-1 C

is the closed-loop state matrix over :attr:`LoopAtInputs.states`. Every margin of
:mod:`fbwhq.loops.margins` is computed from this one object; ``to_dict()`` writes it to JSON so that
anyone can recompute them.

:meth:`LoopAtInputs.from_state_feedback` builds it from a plant ``(A, B)``, a static gain ``K`` over
plant and augmented states (``u = -K g``) and the loop elements a real aircraft has, in this order
around each loop (break point first)::

    u_i -> pure delay (Pade) -> actuator -> airframe -> sensor lag -> washout -> gain K -> y_i

- actuators: first order ``bw / (s + bw)`` per input [rad/s];
- pure delays per input [s] (computational/transport), by a Pade approximation of stated order;
- zero-order hold of a controller sampled at ``sample_rate`` [Hz]: modelled as a pure delay of half a
  sample period ``T/2`` added to each loop's delay (the first-order phase of the ZOH,
  ``angle(e^{-sT/2})``); the loop stays continuous. Exact discretisation is not done: margins of a
  sampled loop near the Nyquist frequency ``pi/T`` are therefore approximate (stated in docs/loops.md);
- sensors: first-order lags ``1 / (tau s + 1)`` per measured plant state [s];
- washout filters per plant state: a state ``washout:<s>`` with ``z' = (s_m - z) / tau`` where ``s_m`` is
  the sensed ``s``; the washed-out signal ``s_m - z`` is expressed by the entries of ``K`` on ``<s>``
  and ``washout:<s>`` (``+k`` and ``-k``), as :mod:`fbwhq.synthesis.structured` does.

Augmented state names: ``actuator:<input>``, ``washout:<state>``, ``filter:delay_<input>_<k>``,
``filter:sensor_<state>`` (prefixes of :data:`fbwhq.model.AUGMENTED_PREFIXES`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import FbwhqError

__all__ = ["LoopAtInputs", "pade_ss", "CONVENTION", "ZOH_MODEL"]

CONVENTION = "L(s) = C (sI - A)^-1 B + D, broken at the actuator inputs, closed by u = -y"
ZOH_MODEL = "half-period delay T/2 (Pade, same order as the loop's delay), continuous loop"


def pade_ss(delay: float, order: int):
    """State-space ``(A, B, C, D)`` of the ``order``-th Pade approximation of ``exp(-delay s)``.

    ``delay`` [s] >= 0; ``order`` >= 1. For ``delay == 0`` returns empty matrices and ``D = 1``.
    The numerator and denominator are :func:`control.pade`'s; the realisation is the controllable
    canonical form of :func:`scipy.signal.tf2ss`.
    """
    import control  # noqa: PLC0415
    from scipy.signal import tf2ss  # noqa: PLC0415

    if not (isinstance(order, (int, np.integer)) and order >= 1):
        raise FbwhqError(f"pade_order = {order!r}: expected an integer >= 1")
    if not (np.isfinite(delay) and delay >= 0):
        raise FbwhqError(f"delay = {delay!r} s: expected a finite number >= 0")
    if delay == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    num, den = control.pade(float(delay), int(order))
    a, b, c, d = tf2ss(num, den)
    return np.asarray(a, float), np.asarray(b, float), np.asarray(c, float), np.asarray(d, float)


def _per_input(value, names, what, unit):
    """A scalar (every input/state) or a dict name -> value, validated finite and > 0 (or >= 0)."""
    if value is None:
        return {}
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if k not in names:
                raise FbwhqError(f"{what}: {k!r} is not one of {list(names)}")
            if v is None:
                continue
            out[k] = float(v)
    else:
        out = {k: float(value) for k in names}
    for k, v in out.items():
        if not np.isfinite(v) or v < 0 or (v == 0 and what != "delays"):
            raise FbwhqError(f"{what}[{k!r}] = {v!r} {unit}: expected a finite number > 0"
                             + (" (>= 0 for delays)" if what == "delays" else ""))
    return out


@dataclass(frozen=True, eq=False)
class LoopAtInputs:
    """The loop broken at the actuator inputs: ``L(s) = C (sI - A)^-1 B + D``, closed by ``u = -y``.

    Attributes
    ----------
    A, B, C, D : ndarray
        Shapes ``(N, N)``, ``(N, p)``, ``(p, N)``, ``(p, p)``.
    inputs : tuple of str
        The ``p`` break points (actuator inputs), in the order of ``B``'s columns and ``C``'s rows.
    states : tuple of str
        Names of the ``N`` states (plant states first, then augmented states).
    elements : dict
        What is in the loop (actuators, delays, Pade order, sensors, washouts, sample rate, ZOH model).
    notes : tuple of str
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple
    states: tuple
    elements: dict = field(default_factory=dict)
    notes: tuple = ()
    #: surface deflections: ``delta = deflection_C x + diag(deflection_D) u`` (default ``delta = u``: no
    #: actuator or delay model, the break-point signal is the deflection)
    deflection_C: np.ndarray | None = None
    deflection_D: np.ndarray | None = None

    def __post_init__(self):
        A = np.atleast_2d(np.asarray(self.A, float))
        N = A.shape[0] if A.size else 0
        p = len(self.inputs)
        A = A.reshape(N, N)
        B = np.asarray(self.B, float).reshape(N, p)
        C = np.asarray(self.C, float).reshape(p, N)
        D = np.asarray(self.D, float).reshape(p, p)
        if len(self.states) != N:
            raise FbwhqError(f"LoopAtInputs: {len(self.states)} state names for an A of shape {A.shape}")
        if len(set(self.inputs)) != p:
            raise FbwhqError(f"LoopAtInputs: repeated input names {list(self.inputs)}")
        for name, arr in (("A", A), ("B", B), ("C", C), ("D", D)):
            if not np.all(np.isfinite(arr)):
                raise FbwhqError(f"LoopAtInputs: {name} has non-finite entries")
            arr.setflags(write=False)
        for k, v in (("A", A), ("B", B), ("C", C), ("D", D)):
            object.__setattr__(self, k, v)
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "states", tuple(self.states))
        object.__setattr__(self, "notes", tuple(self.notes))
        dC = np.zeros((p, N)) if self.deflection_C is None else np.asarray(self.deflection_C, float).reshape(p, N)
        dD = np.ones(p) if self.deflection_D is None else np.asarray(self.deflection_D, float).reshape(p)
        object.__setattr__(self, "deflection_C", dC)
        object.__setattr__(self, "deflection_D", dD)
        if p == 0:
            raise FbwhqError("LoopAtInputs: no inputs: expected at least one actuator input to break the loop at")
        if D.any() and np.linalg.matrix_rank(np.eye(p) + D) < p:   # D = 0 (every loop built here): I + D = I
            raise FbwhqError("LoopAtInputs: I + D is singular: the loop u = -y is not well posed")

    # ------------------------------------------------------------------ closing
    @property
    def n_inputs(self) -> int:
        return len(self.inputs)

    def closed_loop(self) -> np.ndarray:
        """``A_cl = A - B (I + D)^-1 C``: the loop closed by ``u = -y``."""
        p = self.n_inputs
        return self.A - self.B @ np.linalg.solve(np.eye(p) + self.D, self.C)

    def closed_loop_with_commands(self):
        """``(A_cl, B_r)`` for ``u = r - y``: commands ``r`` added at the actuator inputs (break points)."""
        p = self.n_inputs
        M = np.linalg.inv(np.eye(p) + self.D)
        return self.A - self.B @ M @ self.C, self.B @ M

    def closed_loop_eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.closed_loop())

    def siso(self, j):
        """Loop ``j`` (index or input name) broken, the others closed by ``u_i = -y_i``: ``(A, b, c, d)``.

        With ``o`` the other loops, ``M = (I + D_oo)^-1``::

            A_j = A - B_o M C_o,  b = b_j - B_o M D_oj,  c = c_j - D_jo M C_o,  d = D_jj - D_jo M D_oj
        """
        j = self.inputs.index(j) if isinstance(j, str) else int(j)
        if not 0 <= j < self.n_inputs:
            raise FbwhqError(f"loop index {j}: expected 0..{self.n_inputs - 1} or one of {list(self.inputs)}")
        o = [i for i in range(self.n_inputs) if i != j]
        A, B, C, D = self.A, self.B, self.C, self.D
        b, c, d = B[:, [j]], C[[j], :], D[[j]][:, [j]]
        if not o:
            return A.copy(), b.copy(), c.copy(), d.copy()
        M = np.linalg.inv(np.eye(len(o)) + D[np.ix_(o, o)])
        Bo, Co = B[:, o], C[o, :]
        return (A - Bo @ M @ Co, b - Bo @ M @ D[np.ix_(o, [j])], c - D[np.ix_([j], o)] @ M @ Co,
                d - D[np.ix_([j], o)] @ M @ D[np.ix_(o, [j])])

    def ss(self):
        """The loop as a :class:`control.StateSpace` (inputs and outputs named after :attr:`inputs`)."""
        import control  # noqa: PLC0415

        return control.ss(self.A, self.B, self.C, self.D, inputs=[f"u:{i}" for i in self.inputs],
                          outputs=[f"y:{i}" for i in self.inputs], states=list(self.states))

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict:
        return {"convention": CONVENTION, "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "D": self.D.tolist(), "inputs": list(self.inputs), "states": list(self.states),
                "elements": _jsonable(self.elements), "notes": list(self.notes),
                "deflection_C": self.deflection_C.tolist(), "deflection_D": self.deflection_D.tolist(),
                "deflection_note": "surface deflection delta = deflection_C x + deflection_D * u (elementwise)"}

    @classmethod
    def from_dict(cls, d: dict) -> "LoopAtInputs":
        try:
            inputs = list(d["inputs"])
            N = len(d["A"])
            p = len(inputs)
            return cls(A=np.asarray(d["A"], float).reshape(N, N), B=np.asarray(d["B"], float).reshape(N, p),
                       C=np.asarray(d["C"], float).reshape(p, N), D=np.asarray(d.get("D", np.zeros((p, p))), float),
                       inputs=tuple(inputs), states=tuple(d.get("states") or [f"x{i}" for i in range(N)]),
                       elements=dict(d.get("elements", {})), notes=tuple(d.get("notes", ())),
                       deflection_C=d.get("deflection_C"), deflection_D=d.get("deflection_D"))
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, FbwhqError):
                raise
            raise FbwhqError(f"loop_at_inputs: expected a table with A, B, C, D (lists of rows) and inputs; "
                             f"got keys {sorted(d) if isinstance(d, dict) else type(d).__name__} ({err})") from err

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_state_feedback(cls, A, B, states, inputs, K, *, gain_states=None, loop_inputs=None,
                            actuators=None, washouts=None, sensors=None, delays=None, pade_order: int = 2,
                            sample_rate: float | None = None) -> "LoopAtInputs":
        """The loop of ``u = -K g`` on ``x' = A x + B u``, broken at the actuator inputs.

        Parameters
        ----------
        A, B : array_like
            Plant, shapes ``(n, n)`` and ``(n, m)`` [SI].
        states, inputs : sequence of str
            Names of the ``n`` plant states and ``m`` plant inputs.
        K : array_like, shape (p, q)
            Gains: row ``i`` feeds loop input ``loop_inputs[i]``, column ``k`` multiplies ``gain_states[k]``.
        gain_states : sequence of str, optional
            Names of ``K``'s columns: plant states, ``actuator:<input>`` (needs that actuator) or
            ``washout:<state>`` (needs that washout). Default: the plant ``states``.
        loop_inputs : sequence of str, optional
            The plant inputs that are driven (the break points). Default: all ``inputs``.
        actuators : float or dict, optional
            First-order actuator bandwidth [rad/s], one for all loop inputs or per input name.
        washouts : dict, optional
            Plant state name -> washout time constant [s].
        sensors : float or dict, optional
            Plant state name -> first-order sensor time constant [s] (a float: every state in ``gain_states``).
        delays : float or dict, optional
            Pure delay per loop input [s] (a float: every loop), by a Pade approximation.
        pade_order : int
            Order of the Pade approximations (default 2).
        sample_rate : float, optional
            Controller sampling rate [Hz]; its zero-order hold adds ``T/2 = 1 / (2 sample_rate)`` to every
            loop's delay (see :data:`ZOH_MODEL`).
        """
        A = np.asarray(A, float)
        states = list(states)
        inputs = list(inputs)
        n = len(states)
        if A.shape != (n, n):
            raise FbwhqError(f"A has shape {A.shape}, expected ({n}, {n}) for states {states}")
        B = np.asarray(B, float)
        if B.shape != (n, len(inputs)):
            raise FbwhqError(f"B has shape {B.shape}, expected ({n}, {len(inputs)}) for inputs {inputs}")
        used = list(inputs if loop_inputs is None else loop_inputs)
        for u in used:
            if u not in inputs:
                raise FbwhqError(f"loop input {u!r} is not one of the plant inputs {inputs}")
        gnames = list(states if gain_states is None else gain_states)
        K = np.atleast_2d(np.asarray(K, float))
        if K.shape != (len(used), len(gnames)):
            raise FbwhqError(f"K has shape {K.shape}, expected ({len(used)}, {len(gnames)}): rows {used}, "
                             f"columns {gnames}")
        act = _per_input(actuators, used, "actuators", "rad/s")
        wash = _per_input(washouts, states, "washouts", "s")
        if isinstance(sensors, (int, float)) and not isinstance(sensors, bool):
            sensors = {s: sensors for s in gnames if s in states}
        sens = _per_input(sensors, states, "sensors", "s")
        dly = _per_input(delays, used, "delays", "s")
        if sample_rate is not None:
            if not (np.isfinite(sample_rate) and sample_rate > 0):
                raise FbwhqError(f"sample_rate = {sample_rate!r} Hz: expected a finite number > 0")
            half = 0.5 / float(sample_rate)
            dly = {u: dly.get(u, 0.0) + half for u in used}
        pades = {u: pade_ss(dly[u], pade_order) for u in used if dly.get(u, 0.0) > 0}
        # state layout: plant, actuators, delays, sensors, washouts
        names = list(states)
        idx = {}
        for u in used:
            if u in act:
                idx[f"actuator:{u}"] = len(names)
                names.append(f"actuator:{u}")
        for u, (ap, *_r) in pades.items():
            idx[f"delay:{u}"] = len(names)
            names += [f"filter:delay_{u}_{k}" for k in range(ap.shape[0])]
        for s in states:
            if s in sens:
                idx[f"sensor:{s}"] = len(names)
                names.append(f"filter:sensor_{s}")
        for s in states:
            if s in wash:
                idx[f"washout:{s}"] = len(names)
                names.append(f"washout:{s}")
        N, p = len(names), len(used)
        AL, BL, CL, DL = np.zeros((N, N)), np.zeros((N, p)), np.zeros((p, N)), np.zeros((p, p))
        dC, dD = np.zeros((p, N)), np.ones(p)
        AL[:n, :n] = A

        def measured(s):
            row = np.zeros(N)
            row[idx[f"sensor:{s}"] if s in sens else states.index(s)] = 1.0
            return row

        for i, u in enumerate(used):
            dest = np.zeros(N)  # where the command delta_c,i goes
            if u in act:
                a = idx[f"actuator:{u}"]
                AL[a, a] = -act[u]
                AL[:n, a] = B[:, inputs.index(u)]
                dest[a] = act[u]
            else:
                dest[:n] = B[:, inputs.index(u)]
            if u in pades:
                ap, bp, cp, dp = pades[u]
                k0 = idx[f"delay:{u}"]
                sl = slice(k0, k0 + ap.shape[0])
                AL[sl, sl] = ap
                BL[sl, i] = bp[:, 0]
                AL[:, sl] += np.outer(dest, cp[0])
                BL[:, i] += dest * dp[0, 0]
                if u not in act:
                    dC[i, sl], dD[i] = cp[0], dp[0, 0]
            else:
                BL[:, i] += dest
            if u in act:
                dC[i, idx[f"actuator:{u}"]], dD[i] = 1.0, 0.0
        for s in sens:
            k0 = idx[f"sensor:{s}"]
            AL[k0, states.index(s)] += 1.0 / sens[s]
            AL[k0, k0] -= 1.0 / sens[s]
        for s in wash:
            k0 = idx[f"washout:{s}"]
            AL[k0] += measured(s) / wash[s]
            AL[k0, k0] -= 1.0 / wash[s]
        for c, g in enumerate(gnames):
            if g in states:
                row = measured(g)
            elif g in idx and (g.startswith("actuator:") or g.startswith("washout:")):
                row = np.zeros(N)
                row[idx[g]] = 1.0
            else:
                raise FbwhqError(f"gain state {g!r}: expected a plant state {states}, or 'actuator:<input>' / "
                                 f"'washout:<state>' of an actuator or washout given in this call")
            CL += np.outer(K[:, c], row)
        elements = {"actuators_bandwidth_rad_s": act, "washouts_tau_s": wash, "sensors_tau_s": sens,
                    "delays_s": dly, "pade_order": int(pade_order) if pades else None,
                    "sample_rate_Hz": None if sample_rate is None else float(sample_rate),
                    "zoh_model": ZOH_MODEL if sample_rate is not None else None,
                    "gain_states": gnames, "plant_states": states, "plant_inputs": inputs}
        notes = []
        if sample_rate is not None:
            notes.append(f"zero-order hold at {sample_rate:g} Hz modelled as a delay T/2 = {0.5 / sample_rate * 1e3:.4g} ms")
        if pades:
            notes.append(f"pure delays by order-{pade_order} Pade approximations: "
                         + ", ".join(f"{u} {dly[u] * 1e3:.4g} ms" for u in pades))
        return cls(A=AL, B=BL, C=CL, D=DL, inputs=tuple(used), states=tuple(names), elements=elements,
                   notes=tuple(notes), deflection_C=dC, deflection_D=dD)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    return x
