"""Structured (measured-output) stability augmentation with actuators and a yaw-rate washout (CasADi).

Architecture (the one a fly-by-wire transport flies): each gain feeds one measured signal to one
control input, ``delta_c,j = - sum_i K_i y_i``; default

* pitch input (largest ``|M_delta|``): pitch rate ``q`` (``K_q``), angle of attack
  ``alpha = w / V`` (``K_alpha``; or normal acceleration ``nz``), pitch attitude ``theta``
  (``K_theta``, for the phugoid);
* roll input (largest ``|L_delta|`` of the others): roll rate ``p`` (``K_p``), bank angle ``phi``
  (``K_phi``, for the spiral);
* yaw input (largest ``|N_delta|`` of the rest): sideslip ``beta = v / V`` (``K_beta``) and yaw rate
  through a washout ``r_w = s / (s + 1/tau_w) r`` (``K_r_washout``), so a steady turn is not opposed;

first-order actuators ``delta' = omega_a (delta_c - delta)`` (state ``actuator:<input>``) and the
washout state ``washout:r`` (``xi' = (r - xi) / tau_w``, ``r_w = r - xi``). The closed-loop matrix
is affine in the gains, ``A_cl(k) = A_0 + sum_i k_i E_i``.

Optimisation: minimise the scaled effort ``J = sum_i (k_i / s_i)^2`` (``s_i = u_max / y_max,i``,
Bryson's nominal gain) subject to every target mode inside its region with margin.

Why this method (an SQP outer loop on invariant-subspace coefficients). CasADi has no eigenvalue
function, and eigenvalues are not smooth where a pair splits into two real roots (a square-root
branch point) - exactly where a short period or a roll-spiral pair often has to go. Instead each
two-root mode is described by the characteristic polynomial ``s^2 + a1 s + a0`` of ``A_cl``
restricted to its invariant subspace, ``M = L^T A_cl R`` (``R, L`` real bases of the right and
left invariant subspaces from the spectral projector, ``L^T R = I``): ``a1 = -tr M``,
``a0 = det M`` are analytic in the gains as long as the group is separated from the rest of the
spectrum, complex or split alike, and their first derivatives are exact from
``dM/dk_i = L^T E_i R``. Every target bound is a smooth inequality in ``(a1, a0)``:
``zeta >= z``: ``2 z sqrt(a0) <= a1``; ``zeta <= z``: ``a1 <= 2 z sqrt(a0)``;
``omega_n`` bounds on ``a0``; every root decays at least at ``d`` iff the shifted polynomial is
Hurwitz, ``a1 > 2 d`` and ``d^2 - a1 d + a0 > 0``. Roll and spiral are treated together as the
two-root lateral group that is not the Dutch roll: the roll root below ``u_R`` and the spiral
root real iff ``p(u_R) = u_R^2 + a1 u_R + a0 <= 0``, and both below ``u_S`` by the shifted
Hurwitz test - the same constraints whether that group is currently a coupled oscillation or two
real roots, so the optimiser can split a roll-spiral oscillation. Augmented modes (actuators,
washout) must decay at ``targets.augmented_decay_min``. Where an airframe root has coalesced with a
filter root (ambiguous naming, e.g. roll and a 1 s washout), the targets of the missing modes are
imposed on the coupled pair, a one-root mode with ``a1^2 >= 4 a0`` (split into real roots).
Evaluation (issue 16): ``a1 = -(lambda_1 + lambda_2)``, ``a0 = lambda_1 lambda_2`` and their gradients from one
``eig`` of ``A_cl`` with the eigenvalue derivatives ``d lambda / d k_i = l^H E_i r / (l^H r)`` wherever the
group's roots have a condition number up to :data:`KAPPA_EIG`; near a coalescence (larger condition numbers,
where the single-root derivatives blow up) from the restriction ``M`` above - the same values (tested to
1e-9). The mode groups are carried from one evaluation to the next by continuity (:class:`_Groups`: the
first-order predicted roots matched by minimum-cost assignment, as :func:`fbwhq.batch.track_modes`), named
from scratch when that match is ambiguous, every :data:`RENAME_EVERY` evaluations and at the end of every SQP
run (which goes on from there when the names from scratch differ); the rows of all groups are evaluated as
arrays (:class:`_Plan`). Each ``E_i`` has one nonzero row (the actuator row of its input), so the gradients
``l^H E_i r`` are summed over that row only (:func:`_eig_gradients`: the same products in the same order, 1/N of
the work); the specs, plan and index arrays of a naming are memoised by its index sets (:func:`_structure`).
Each iteration linearises the constraints at the current gains and solves a convex QP with
elastic slacks (penalty ``rho``) and a trust region with Clarabel (:data:`QP_SOLVER`); a step is
accepted on the exact merit ``J + rho sum max(0, g)``, after a second-order correction (the
least step back into the trial point's own linearised region) when the plain step fails, else the
trust region shrinks; a final restoration step lands strictly inside every constraint. This is
more robust than one NLP with an eigenvalue callback (no second derivatives of eigenvalues,
graceful infeasible linearisations) and than a global Routh-Hurwitz polynomial (which cannot
give per-mode regions). The starts are the least-squares projections of full-state answers
(``place_modes``, ``lqr_design``, or the given matrices) on the architecture, and zero gains;
each start is run twice, with and without the second-order correction (the two variants of the
path end in different local minima often enough to matter), and the least-effort answer that
meets the targets is kept (``all_starts=False``: the first that meets them, best start first).

The answer is re-verified with ``numpy.linalg.eigvals`` and :func:`satisfied` on the full
augmented matrix (its modes named by :func:`closed_loop_modes`, actuator modes reported).
"""

from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import dataclass, field

import numpy as np

from ..core.modes import spectral_projector
from ..core.naming import _closed_loop_groups
from ._solvers import CLARABEL_THREADS
from .targets import DesignTargets, closed_loop_modes, content_key as _targets_key, memo_lookup, satisfied

__all__ = ["Architecture", "StructuredResult", "structured_design", "default_architecture", "project_gains",
           "architecture_from", "output_feedback_controller", "gain_sign_check", "EXPECTED_SIGN", "run"]

from ..core.constants import G0  # noqa: E402  [m/s^2], one spelling
SIGNALS = ("q", "alpha", "nz", "theta", "beta", "r", "r_washout", "p", "phi", "u")

# Full-state start gains (place_modes, lqr_design) by the exact content of what they are computed
# from. They depend on the airframe (A, B, states, inputs, speed) and the targets only, not on the
# washout, the actuator bandwidth or the effort scale, so a design that runs the structured SQP
# with other washouts (robust design) or structured_multi (its nominal model's LQR start) would
# otherwise repeat the same searches. Same inputs -> the same deterministic computation, so a hit
# returns the same gains; a miss (any byte different) computes them. Bounded (least recently used).
_START_CACHE: dict = {}
_START_LOCK = threading.Lock()  # the memo's bookkeeping (not the computation) under one lock
START_CACHE_SIZE = 32


def _start_gain(method: str, A, B, states, targets, inputs, speed) -> np.ndarray:
    """``place_modes(A, B, states, targets).K`` (method "place") or ``lqr_design(A, B, states, targets,
    inputs=inputs, speed=speed, demand=False).K`` (method "lqr"), computed once per content (a copy is
    returned; exceptions propagate and are not stored)."""
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    key = (method, A.shape, A.tobytes(), B.shape, B.tobytes(), tuple(states), tuple(inputs),
           None if speed is None else float(speed), _targets_key(targets))

    def compute():
        if method == "place":
            from .place import place_modes  # noqa: PLC0415

            return np.array(place_modes(A, B, list(states), targets).K, dtype=float)
        if method == "lqr":
            from .lqr import lqr_design  # noqa: PLC0415

            return np.array(lqr_design(A, B, list(states), targets, inputs=list(inputs), speed=speed,
                                       demand=False).K, dtype=float)
        raise ValueError(f"_start_gain: method = {method!r}, expected 'place' or 'lqr'")

    K = memo_lookup(_START_CACHE, _START_LOCK, key, START_CACHE_SIZE, compute)
    return K.copy()


@dataclass(frozen=True)
class Architecture:
    """Which measured signal feeds which input, and the loop dynamics.

    gains : tuple of (gain name, signal, input name); signals from ``q, alpha, nz, theta, beta,
        r, r_washout, p, phi, u``
    actuator_bandwidth : first-order actuator pole [rad/s]
    washout_tau : yaw-rate washout time constant [s]
    speed : true airspeed for alpha, beta and nz [m/s]
    """

    gains: tuple
    actuator_bandwidth: float = 20.0
    washout_tau: float = 1.0
    speed: float = 90.0

    @property
    def names(self) -> list[str]:
        return [g[0] for g in self.gains]

    @property
    def inputs(self) -> list[str]:
        out = []
        for _, _, i in self.gains:
            if i not in out:
                out.append(i)
        return out

    @property
    def has_washout(self) -> bool:
        return any(s == "r_washout" for _, s, _ in self.gains)

    def describe(self) -> str:
        rows = [f"{name}: {sig} -> {inp}" for name, sig, inp in self.gains]
        return ("delta_c = -sum K_i y_i; " + "; ".join(rows) + f"; actuators 1st order at {self.actuator_bandwidth:g} "
                f"rad/s" + (f"; yaw-rate washout s/(s + 1/{self.washout_tau:g} s)" if self.has_washout else ""))

    def to_dict(self) -> dict:
        return {"gains": [list(g) for g in self.gains], "actuator_bandwidth": self.actuator_bandwidth,
                "washout_tau": self.washout_tau, "speed": self.speed, "description": self.describe()}

    def controller_for(self, plant, gains: dict):
        """The SAS ``gains`` on this architecture as a Controller for ``plant``
        (:func:`output_feedback_controller`)."""
        return output_feedback_controller(plant, self, gains)


def default_architecture(B, states, inputs, speed, *, actuator_bandwidth=20.0, washout_tau=1.0,
                         alpha_signal="alpha") -> Architecture:
    """Pitch, roll and yaw inputs from the largest |B| in the q, p and r rows; see module doc."""
    B = np.asarray(B, float)
    s = list(states)
    inputs = list(inputs)
    left = list(range(len(inputs)))
    gains = []

    def take(row):
        j = max(left, key=lambda j: abs(B[s.index(row), j]))
        if abs(B[s.index(row), j]) == 0:
            return None
        left.remove(j)
        return inputs[j]

    if "q" in s and left:
        j = take("q")
        if j:
            gains += [("K_q", "q", j), ("K_alpha" if alpha_signal == "alpha" else "K_nz", alpha_signal, j),
                      ("K_theta", "theta", j)]
    # one lateral input left (a yaw damper on a rudder-only model): it goes to the axis it moves most,
    # |N_delta| >= |L_delta| -> yaw (beta, washed-out r), else roll (p, phi) (helper "ux", issue 17)
    yaw_only = (len(left) == 1 and "p" in s and "r" in s
                and abs(B[s.index("r"), left[0]]) >= abs(B[s.index("p"), left[0]]) > 0)
    if "p" in s and left and not yaw_only:
        j = take("p")
        if j:
            gains += [("K_p", "p", j), ("K_phi", "phi", j)]
    if "r" in s and left:
        j = take("r")
        if j:
            gains += [("K_beta", "beta", j), ("K_r_washout", "r_washout", j)]
    return Architecture(tuple(gains), actuator_bandwidth, washout_tau, speed)


#: Physically expected sign of a gain ``delta_c = -K y`` on ``signal`` feeding an input, as a factor of the sign
#: of that input's moment derivative in ``row`` (M_delta for pitch signals, L_delta for roll, N_delta for yaw):
#: ``sign(K) = factor * sign(B[row, input])`` makes the loop add damping (q, p, r) or stiffness (alpha, n_z, theta,
#: phi: -K M_delta < 0 adds a restoring moment; beta: -K N_delta > 0 adds weathercock stability).
EXPECTED_SIGN = {"q": ("q", 1.0), "alpha": ("q", 1.0), "nz": ("q", 1.0), "theta": ("q", 1.0), "p": ("p", 1.0),
                 "phi": ("p", 1.0), "r": ("r", 1.0), "r_washout": ("r", 1.0), "beta": ("r", -1.0)}


def gain_sign_check(architecture, gains: dict, B, states, inputs, *, rel_zero: float = 1e-6) -> dict:
    """Each gain's sign against the physical expectation (:data:`EXPECTED_SIGN`).

    Returns ``{"by_gain": {name: {"value", "expected_sign", "consistent", "derivative"}}, "consistent": bool,
    "inconsistent": [names], "sentences": [...]}``; a gain below ``rel_zero`` of the largest |gain| is
    consistent either way; a signal without an expectation (``u``) is not judged.
    """
    arch = architecture_from(architecture)
    B = np.asarray(B, float)
    states, inputs = list(states), list(inputs)
    big = max((abs(float(v)) for v in gains.values()), default=0.0)
    out, bad, sent = {}, [], []
    for name, sig, inp in arch.gains:
        k = float(gains[name])
        if sig not in EXPECTED_SIGN or inp not in inputs:
            out[name] = {"value": k, "expected_sign": None, "consistent": None, "derivative": None}
            continue
        row, f = EXPECTED_SIGN[sig]
        dv = float(B[states.index(row), inputs.index(inp)])
        exp = int(np.sign(f * dv))
        ok = bool(exp == 0 or abs(k) <= rel_zero * big or np.sign(k) == exp)
        out[name] = {"value": k, "expected_sign": exp, "consistent": ok, "derivative": f"B[{row},{inp}] = {dv:.4g}"}
        if not ok:
            bad.append(name)
        sent.append(f"{name} = {k:+.3g} ({sig} -> {inp}): expected sign {'+' if exp > 0 else '-'} from "
                    f"B[{row},{inp}] = {dv:+.3g} ({'damping' if sig in ('q', 'p', 'r', 'r_washout') else 'stiffness'})"
                    + ("" if ok else ": OPPOSITE (the loop removes damping/stiffness there)"))
    return {"by_gain": out, "consistent": not bad, "inconsistent": bad, "sentences": sent}


# --------------------------------------------------------------------------- the augmented loop

class _Loop:
    """A_cl(k) = A0 + sum k_i E_i over [x; actuators; washout]."""

    def __init__(self, A, B, states, inputs, arch: Architecture):
        self.states = list(states)
        self.inputs = list(inputs)
        self.arch = arch
        n = len(states)
        used = arch.inputs
        self.used = used
        na = len(used)
        self.nw = 1 if arch.has_washout else 0
        N = n + na + self.nw
        self.N, self.n = N, n
        wa, V = arch.actuator_bandwidth, arch.speed
        Bu = np.column_stack([B[:, self.inputs.index(i)] for i in used]) if used else np.zeros((n, 0))
        A0 = np.zeros((N, N))
        A0[:n, :n] = A
        A0[:n, n:n + na] = Bu
        A0[n:n + na, n:n + na] = -wa * np.eye(na)
        if self.nw:
            ww = 1.0 / arch.washout_tau
            A0[N - 1, self.states.index("r")] = ww
            A0[N - 1, N - 1] = -ww
        self.A0 = A0
        self.names = self.states + [f"actuator:{i}" for i in used] + (["washout:r"] if self.nw else [])
        si = {x: k for k, x in enumerate(self.states)}
        E, C = [], []
        for name, sig, inp in arch.gains:
            c = np.zeros(N)
            if sig in ("q", "theta", "p", "phi", "r", "u"):
                c[si[sig]] = 1.0
            elif sig == "alpha":
                c[si["w"]] = 1.0 / V
            elif sig == "beta":
                c[si["v"]] = 1.0 / V
            elif sig == "r_washout":
                c[si["r"]] = 1.0
                c[N - 1] = -1.0
            elif sig == "nz":  # n_z = (V q - w') / g, positive up [g]
                c[:] = -A0[si["w"], :] / G0
                c[si["q"]] += V / G0
            else:
                raise ValueError(f"unknown signal {sig!r}; expected one of {SIGNALS}")
            j = n + used.index(inp)
            Ei = np.zeros((N, N))
            Ei[j, :] = -wa * c
            E.append(Ei)
            C.append(c)
        self.E = np.array(E)
        self.C = np.array(C)
        # each E_i has one nonzero row (the actuator row of its input): the eigenvalue gradients need only those
        # rows (:func:`_eig_gradients`); None when some E_i has more than one (a loop built otherwise)
        rows = [np.flatnonzero(np.any(Ei != 0, axis=1)) for Ei in self.E]
        if all(len(r) <= 1 for r in rows):
            self.E_row = np.array([int(r[0]) if len(r) else 0 for r in rows], int)
            self.E_rows = self.E[np.arange(len(rows)), self.E_row, :] if len(rows) else np.zeros((0, N))
        else:
            self.E_row = self.E_rows = None

    def A_cl(self, k):
        """``A0 + sum_i k_i E_i``: ``numpy.tensordot(k, E, axes=1)``'s own product (``dot`` of ``k`` as a row with
        ``E`` as an ``(n_gain, N*N)`` view), without its axis bookkeeping; bytes equal (tested)."""
        k = np.asarray(k, float)
        E = self.E
        E2 = getattr(self, "_E2", None)
        if E2 is None or E2.base is not E or k.shape != (E.shape[0],):
            if k.shape != (E.shape[0],) or not E.flags.c_contiguous:
                return self.A0 + np.tensordot(k, E, axes=1)
            E2 = self._E2 = E.reshape(E.shape[0], -1)
        return self.A0 + np.dot(k.reshape(1, -1), E2).reshape(E.shape[1:])


def architecture_from(arch) -> Architecture:
    """An :class:`Architecture` from itself or its ``to_dict()`` form (design files, JSON)."""
    if isinstance(arch, Architecture):
        return arch
    return Architecture(tuple(tuple(g) for g in arch["gains"]), float(arch["actuator_bandwidth"]),
                        float(arch["washout_tau"]), float(arch["speed"]))


def _controller_of(loop: _Loop, k, gains=None):
    """The :class:`fbwhq.synthesis.contract.Controller` of ``loop`` with gain vector ``k``:
    dynamic elements from ``A0`` (actuators, washout), signals from the gain rows ``C``."""
    from .contract import OUTPUT_FEEDBACK, Controller  # noqa: PLC0415

    n, N, arch = loop.n, loop.N, loop.arch
    used = list(loop.used)
    signals = list(dict.fromkeys(sig for _, sig, _ in arch.gains))
    K = np.zeros((len(used), len(signals)))
    M = np.zeros((len(signals), N))
    for (name, sig, inp), kv, c in zip(arch.gains, np.asarray(k, float), loop.C):
        K[used.index(inp), signals.index(sig)] += kv
        M[signals.index(sig)] = c
    B_cmd = np.zeros((N - n, len(used)))
    C = np.zeros((len(loop.inputs), N - n))
    for j, inp in enumerate(used):
        B_cmd[j, j] = arch.actuator_bandwidth
        C[loop.inputs.index(inp), j] = 1.0
    return Controller(OUTPUT_FEEDBACK, tuple(loop.states), tuple(loop.inputs), tuple(used), tuple(signals), K, M,
                      states=tuple(loop.names[n:]), A=loop.A0[n:, n:], B=loop.A0[n:, :n], B_cmd=B_cmd, C=C,
                      D=np.zeros((len(loop.inputs), len(used))),
                      gains=dict(gains) if gains is not None else dict(zip(arch.names, map(float, k))),
                      architecture=arch)


def output_feedback_controller(plant, architecture, gains: dict):
    """The structured SAS ``gains`` on ``architecture`` as a Controller for ``plant`` (a LinearModel
    or anything with A, B, states, inputs); the sensors use the plant's true airspeed when it has one."""
    arch = architecture_from(architecture)
    speed = getattr(getattr(plant, "condition", None), "speed", None)
    if speed:
        arch = dataclasses.replace(arch, speed=float(speed))
    A = np.asarray(plant.A, float)
    loop = _Loop(A, np.asarray(plant.B, float).reshape(A.shape[0], -1), list(plant.states), list(plant.inputs), arch)
    return _controller_of(loop, [gains[nm] for nm in arch.names], gains)


def project_gains(loop: _Loop, K_full: np.ndarray, inputs) -> np.ndarray:
    """Least-squares gains whose static state feedback best matches ``u = -K_full x``.

    Per input row ``j``: ``K_full[j] ~ sum_i k_i c_i`` over the gains feeding input ``j``, with
    ``c_i`` the signal's row over the airframe states (the washout taken as ``r``, actuators static).
    """
    K_full = np.asarray(K_full, float)
    n = loop.n
    k = np.zeros(len(loop.arch.gains))
    for inp in loop.used:
        idx = [i for i, g in enumerate(loop.arch.gains) if g[2] == inp]
        Cj = np.array([loop.C[i][:n] for i in idx]).T
        sol, *_ = np.linalg.lstsq(Cj, K_full[list(inputs).index(inp)], rcond=None)
        k[idx] = sol
    return k


# --------------------------------------------------------------------------- constraints

def _restriction(A, w, group, proj=None):
    """Real bases R, L (L^T R = I) of the invariant subspace of ``w[group]`` and M = L^T A R. ``proj``: a dict
    ``{tuple(group): spectral projector}`` of this ``A`` and ``w`` shared with the namer of the same evaluation
    (:data:`SHARE_PROJECTORS`), read and filled here."""
    key = tuple(group)
    Pc = None if proj is None else proj.get(key)
    if Pc is None:
        Pc = spectral_projector(A, w, group)
        if proj is not None:
            proj[key] = Pc
    P = Pc.real
    kdim = len(group)
    U, s, Vt = np.linalg.svd(P)
    R = U[:, :kdim]
    LT = np.linalg.pinv(R) @ P
    return R, LT, LT @ A @ R


def _group_constraints(tag, M, dM, b, scale):
    """Values and gradients of the smooth constraints g <= 0 of one group from its restriction.

    M : (k, k) restriction; dM : (n_gain, k, k) its derivatives; b : dict of bounds with keys
    zeta_min, zeta_max, omega_n_min, omega_n_max, decay (list), roll_u (float).
    """
    return _coeff_constraints(tag, _coeffs_of_restriction(M, dM), b, scale)


def _coeffs_of_restriction(M, dM):
    """``("root", lambda, d lambda)`` of a 1x1 restriction, ``("pair", a1, a0, d a1, d a0)`` of a 2x2 one
    (``s^2 + a1 s + a0`` its characteristic polynomial)."""
    if M.shape == (1, 1):
        return ("root", float(M[0, 0]), np.asarray(dM[:, 0, 0], float))
    adj = np.array([[M[1, 1], -M[0, 1]], [-M[1, 0], M[0, 0]]])
    return ("pair", float(-np.trace(M)), float(np.linalg.det(M)), -np.einsum("kii->k", dM),
            np.einsum("ij,kji->k", adj, dM))


def _coeff_constraints(tag, c, b, scale):
    """The constraints of :func:`_group_constraints` from the group's coefficients ``c``
    (:func:`_coeffs_of_restriction` form)."""
    out = []
    if c[0] == "root":
        lam, dl = c[1], c[2]
        for d in b.get("decay", []):
            out.append((f"{tag}: Re <= {-d:.4g}", (lam + d) / scale, dl / scale))
        return out
    _, a1, a0, da1, da0 = c
    s2 = scale * scale
    needs_pos = any(b.get(x) is not None for x in ("zeta_min", "zeta_max", "omega_n_min", "omega_n_max"))
    if needs_pos:
        floor = (0.05 * scale) ** 2
        out.append((f"{tag}: a0 > 0", (floor - a0) / s2, -da0 / s2))
    sq = math.sqrt(max(a0, 1e-12))
    dsq = da0 / (2 * sq)
    if b.get("zeta_min") is not None:
        z = b["zeta_min"]
        out.append((f"{tag}: zeta >= {z:.4g}", (2 * z * sq - a1) / scale, (2 * z * dsq - da1) / scale))
    if b.get("zeta_max") is not None:
        z = b["zeta_max"]
        out.append((f"{tag}: zeta <= {z:.4g}", (a1 - 2 * z * sq) / scale, (da1 - 2 * z * dsq) / scale))
    if b.get("omega_n_min") is not None:
        w2 = b["omega_n_min"] ** 2
        out.append((f"{tag}: omega_n >= {b['omega_n_min']:.4g}", (w2 - a0) / s2, -da0 / s2))
    if b.get("omega_n_max") is not None:
        w2 = b["omega_n_max"] ** 2
        out.append((f"{tag}: omega_n <= {b['omega_n_max']:.4g}", (a0 - w2) / s2, da0 / s2))
    for d in b.get("decay", []):
        out.append((f"{tag}: a1 > 2 d ({d:.4g})", (2 * d - a1) / scale, -da1 / scale))
        out.append((f"{tag}: p(-d) > 0 ({d:.4g})", -(d * d - a1 * d + a0) / s2, -(-da1 * d + da0) / s2))
    if b.get("split"):
        out.append((f"{tag}: real roots (a1^2 >= 4 a0)", (4 * a0 - a1 * a1) / s2, (4 * da0 - 2 * a1 * da1) / s2))
    if b.get("roll_u") is not None:
        u = b["roll_u"]
        out.append((f"{tag}: roll root <= {u:.4g} (p(u) <= 0)", (u * u + a1 * u + a0) / s2, (da1 * u + da0) / s2))
    return out


def _pair_bounds(targets: DesignTargets, name):
    e = targets.effective(name, True)
    if e is None:
        return None
    return {"zeta_min": e.zeta_min, "zeta_max": e.zeta_max, "omega_n_min": e.omega_n_min,
            "omega_n_max": e.omega_n_max, "decay": [e.decay_min] if e.decay_min is not None else []}


def _scale_of(b, c):
    """Scale of a group's constraints: its bounds and its size (``sqrt|a0|`` of a pair, ``|lambda|`` of a root);
    ``c`` its coefficients (:func:`_coeffs_of_restriction`) or its restriction matrix."""
    if isinstance(c, np.ndarray):
        c = ("pair", 0.0, float(np.linalg.det(c)), None, None) if c.shape == (2, 2) else ("root", float(c[0, 0]), None)
    vals = [abs(x) for x in (b.get("omega_n_min"), b.get("omega_n_max")) if x]
    vals += [abs(x) for x in b.get("decay", []) if x]
    if b.get("roll_u") is not None:
        vals.append(abs(b["roll_u"]))
    vals.append(math.sqrt(abs(c[2])) if c[0] == "pair" else abs(c[1]))
    return max(max(vals) if vals else 0.0, 0.02)


#: Eigenvalue condition number (||l|| ||r|| / |l^H r|) up to which a group's coefficients and their gradients come
#: from the eigenvectors (``d lambda / d k = l^H E r / l^H r``); above it (near a coalescence, where the single-root
#: derivatives blow up and only their symmetric functions stay smooth) from the invariant-subspace restriction
#: (Schur projector). The cancellation error of the eigenvector sums is about eps * kappa^2, 1e-8 here.
KAPPA_EIG = 1e4
#: Continuity naming: a root is carried from the reference evaluation to the new one when its distance to its
#: (first-order predicted) reference root is below this fraction of the distance from that root to the nearest
#: root of any other group; otherwise the groups are named from scratch (:func:`closed_loop_groups`).
CARRY_FRACTION = 0.25
#: Continuity naming: evaluations carried in a row before the groups are named from scratch again.
RENAME_EVERY = 8


def _eig_lr(A):
    """Eigenvalues, left and right eigenvectors, ``l^H r`` and the condition numbers ``||l|| ||r|| / |l^H r|`` of
    ``A``: the right vectors of ``numpy.linalg.eig``, the left ones from the rows of their inverse (``l^H r = 1``);
    ``scipy.linalg.eig(left=True)`` where the vector matrix is singular."""
    w, vr = np.linalg.eig(A)
    try:
        with np.errstate(all="ignore"):
            vlh = np.linalg.inv(vr)
        if not np.all(np.isfinite(vlh)):
            raise np.linalg.LinAlgError("eigenvector matrix singular")
        vl = vlh.conj().T
        den = np.ones(len(w), complex)
        # np.linalg.norm(v, axis=0) as numpy computes it (its vector 2-norm branch), without its dispatch
        kappa = np.sqrt(np.add.reduce((vl.conj() * vl).real, axis=0)) * np.sqrt(np.add.reduce((vr.conj() * vr).real,
                                                                                             axis=0))
        return w, vl, vr, den, kappa
    except np.linalg.LinAlgError:
        import scipy.linalg  # noqa: PLC0415

        w, vl, vr = scipy.linalg.eig(A, left=True, right=True)
        den = np.sum(vl.conj() * vr, axis=0)
        num = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
        with np.errstate(divide="ignore"):
            kappa = np.where(np.abs(den) > 0, num / np.maximum(np.abs(den), 1e-300), np.inf)
        return w, vl, vr, den, kappa


class _Groups:
    """The mode groups of ``A_cl(k)`` along one SQP path, with indices into the evaluation's own eigenvalues.

    From scratch: :func:`closed_loop_groups` (participation naming). Carried: each root of the reference
    evaluation (the last one), moved to its first-order prediction ``lambda + (d lambda / d k) dk`` (the
    plain reference root where its condition number exceeds :data:`KAPPA_EIG`), is matched to a new root by
    the minimum-cost assignment (as :func:`fbwhq.batch.track_modes`); the match is kept only when
    unambiguous (:data:`CARRY_FRACTION`, a one-root group stays real, a two-root group stays a conjugate pair
    or two real roots), and at most :data:`RENAME_EVERY` times in a row. ``fresh=True`` names from scratch.
    """

    def __init__(self, names):
        self.names = list(names)
        self.ref = None
        self.since = 0
        self.counts = {"scratch": 0, "carried": 0}
        self._sets_of = None  # (reference naming, root count, its index sets and other-group mask)

    @staticmethod
    def _index_sets(g):
        return ([("a", k, tuple(v)) for k, v in g["airframe"].items()]
                + [("u", k, tuple(v)) for k, v in g["augmented"].items()])

    def __call__(self, A, k, eig, dw, kappa, fresh=False, proj=None):
        w = eig[0]
        g = None
        if not fresh and self.ref is not None and self.since < RENAME_EVERY:
            g = self._carry(k, w)
        if g is None:
            g = self._scratch(A, eig, proj)
            self.since = 0
            self.counts["scratch"] += 1
        else:
            self.since += 1
            self.counts["carried"] += 1
        self.ref = (np.array(k, float), w, dw, kappa, g)
        return g

    def _scratch(self, A, eig, proj=None):
        """Names from scratch (:func:`closed_loop_groups` with ``clusters=False``: its rule, the condition number
        alone); ``proj``: the evaluation's projector memo, shared with the restrictions (:data:`SHARE_PROJECTORS`);
        the namer's notes are not read here, so not written (:data:`NAMER_NOTES`)."""
        grp = _closed_loop_groups(A, self.names, eig=eig, schur=False, cluster_rule=False, _projectors=proj,
                                  _notes=NAMER_NOTES)  # (= closed_loop_groups(A, names, eig=eig, clusters=False))
        return {"airframe": {nm: sorted(v) for nm, v in grp["airframe"].items()},
                "augmented": {nm: sorted(v) for nm, v in grp["augmented"].items()},
                "ambiguous": [sorted(a) for a in grp.get("ambiguous", [])]}

    def _reference_sets(self, g0, n):
        """``(sets, other)`` of the reference naming ``g0`` over ``n`` roots: its index sets and the mask of root
        pairs in different groups; None when a root is in no group. Kept for the last ``g0`` seen."""
        last = self._sets_of
        if last is not None and last[0] is g0 and last[1] == n:
            return last[2]
        sets = self._index_sets(g0)
        gl = [-1] * n
        for j, (_, _, idx) in enumerate(sets):
            for i in idx:
                gl[i] = j
        if min(gl, default=0) < 0:
            out = None
        else:
            gid = np.array(gl)
            out = (sets, gid[:, None] != gid[None, :])
        self._sets_of = (g0, n, out)
        return out

    def _carry(self, k, w):
        k0, w0, dw0, kap0, g0 = self.ref
        if len(w0) != len(w):
            return None
        pred = w0 + np.where(kap0 <= KAPPA_EIG, (np.asarray(k, float) - k0) @ dw0, 0.0)
        ref = self._reference_sets(g0, len(w0))
        if ref is None:
            return None
        sets, other = ref
        cost = np.abs(pred[:, None] - w[None, :])
        r, c = _assignment(cost)
        dp = np.abs(pred[:, None] - pred[None, :])
        gap = np.where(other, dp, np.inf).min(axis=1)
        if not np.all(cost[r, c] <= CARRY_FRACTION * gap[r]):
            return None
        m = dict(zip(r.tolist(), c.tolist()))
        wl = w.tolist()  # Python complex: the same values, exact comparisons without numpy per root
        out = {"airframe": {}, "augmented": {}}
        for kind, nm, idx in sets:
            new = sorted(m[i] for i in idx)
            if len(new) == 1 and wl[new[0]].imag != 0.0:
                return None
            if len(new) == 2:
                z0, z1 = wl[new[0]], wl[new[1]]
                if not ((z0.imag == 0.0 and z1.imag == 0.0) or z0 == z1.conjugate()):
                    return None
            out["airframe" if kind == "a" else "augmented"][nm] = new
        out["ambiguous"] = [sorted(m[i] for i in a) for a in g0.get("ambiguous", [])]
        return out


#: The nearest-root assignment is taken as the minimum-cost one (:func:`_assignment`) when every row's nearest
#: column is unique and closer than its second nearest by more than this fraction of the largest cost.
ASSIGNMENT_MARGIN = 1e-9


def _assignment(cost):
    """``scipy.optimize.linear_sum_assignment(cost)`` of a square cost matrix: where each row's nearest column is a
    different column and nearer than the row's second nearest by more than :data:`ASSIGNMENT_MARGIN` times the
    largest entry, that nearest-column permutation is the unique minimum (any other permutation moves at least
    two rows to a column at least that margin dearer), which the solver returns (tested against it); otherwise
    the solver."""
    n = cost.shape[0]
    if n >= 2 and cost.shape == (n, n):
        two = np.partition(cost, 1, axis=1)
        top = float(cost.max())
        c = cost.argmin(axis=1)
        if (math.isfinite(top) and len(set(c.tolist())) == n
                and bool(np.all(two[:, 1] - two[:, 0] > ASSIGNMENT_MARGIN * top))):
            return np.arange(n), c
    from scipy.optimize import linear_sum_assignment  # noqa: PLC0415

    return linear_sum_assignment(cost)


def _coeffs_of_group(loop, A, w, vl, vr, den, kappa, dw, idx, proj=None):
    """Coefficients (:func:`_coeffs_of_restriction` form) of the group ``idx`` of ``A = A_cl(k)``: from the
    eigenvalues and their eigenvector gradients ``dw`` where every root of the group has a condition number
    up to :data:`KAPPA_EIG`, else from the invariant-subspace restriction (:func:`_restriction`)."""
    idx = list(idx)
    if len(idx) == 1 and kappa[idx[0]] <= KAPPA_EIG:
        return ("root", float(w[idx[0]].real), dw[:, idx[0]].real.copy())
    if len(idx) == 2 and max(kappa[idx]) <= KAPPA_EIG:
        l1, l2 = w[idx]
        d1, d2 = dw[:, idx[0]], dw[:, idx[1]]
        return ("pair", float(-(l1 + l2).real), float((l1 * l2).real), -(d1 + d2).real, (d1 * l2 + l1 * d2).real)
    R, LT, M = _restriction(A, w, idx, proj)
    return _coeffs_of_restriction(M, np.einsum("ij,kjl,lm->kim", LT, loop.E, R))


def _group_specs(grp, targets: DesignTargets, bounds=None):
    """The constrained groups of one naming: ``[(tag, indices, bounds)]`` and notes (the rules of the module doc).

    ``bounds``: a dict memoising ``_pair_bounds`` per mode name (the targets are frozen)."""
    memo = {} if bounds is None else bounds

    def pb(name):
        if name not in memo:
            memo[name] = _pair_bounds(targets, name)
        return memo[name]

    specs, notes = [], []
    air = grp["airframe"]
    for name in ("phugoid", "short_period", "dutch_roll"):
        b = pb(name)
        if b is not None and name in air:
            specs.append((name, air[name], b))
        elif b is not None:
            notes.append(f"{name}: not found in the closed loop")
    lat = air.get("roll_spiral") or (air.get("roll", []) + air.get("spiral", []))
    if "roll_spiral" in targets.modes and lat:
        specs.append(("roll_spiral", sorted(lat), pb("roll_spiral")))
    elif lat and ("roll" in targets.modes or "spiral" in targets.modes):
        if "(roll+spiral)" not in memo:
            er, es = targets.effective("roll", True), targets.effective("spiral", True)
            b = {"decay": []}
            if es is not None and es.decay_min is not None:
                b["decay"].append(es.decay_min)
            if er is not None and er.decay_min is not None:
                b["roll_u"] = -er.decay_min
            memo["(roll+spiral)"] = (b, er, es)
        b, er, es = memo["(roll+spiral)"]
        if len(lat) == 2:
            specs.append(("roll+spiral", sorted(lat), b))
        else:
            for nm, e in (("roll", er), ("spiral", es)):
                if e is not None and e.decay_min is not None and nm in air:
                    specs.append((nm, air[nm], memo.setdefault(f"({nm} alone)", {"decay": [e.decay_min]})))
    # ambiguous structure (an airframe root coalesced with a filter or actuator root): the target
    # modes missing from the naming are imposed on the coupled pair, and a one-root mode also asks
    # the pair to split into real roots (discriminant a1^2 - 4 a0 >= 0), so the optimiser is pushed
    # out of the coalescence instead of seeing no constraint
    coupled = [tuple(a) for a in grp.get("ambiguous", []) if len(a) == 2]
    missing = [k for k in targets.modes if k not in air and not (k in ("roll", "spiral") and "roll_spiral" in air)]
    for a in coupled:
        for name in missing:
            b = pb(name)
            if name in ("roll", "spiral"):
                b = memo.setdefault(f"({name} split)", {"decay": b["decay"], "split": True})
            specs.append((f"{name} (coupled)", list(a), b))
    da = targets.augmented_decay_min
    for name, idx in grp["augmented"].items():
        if tuple(sorted(idx)) in coupled:
            continue
        if len(idx) <= 2:
            specs.append((name, idx, memo.setdefault("(augmented)", {"decay": [da]})))
        else:
            notes.append(f"{name}: cluster of {len(idx)} roots not constrained")
    return specs, notes


class _Plan:
    """The constraint rows of one group structure (the tags and sizes of :func:`_group_specs`) as arrays:
    row ``r`` of group ``j`` is ``(alpha + beta x1 + gamma x0 + delta sqrt(max(x0, 1e-12)) + eta x1^2) / scale_j^p``
    with ``(x1, x0) = (a1, a0)`` of a pair, ``(lambda, 0)`` of a root and ``scale_j = max(static_j, size_j, 0.02)``
    (:func:`_scale_of`); the same values and gradients as :func:`_coeff_constraints`, without Python per row."""

    def __init__(self, specs):
        names, cols = [], []
        static, sizes = [], []
        for j, (tag, idx, b) in enumerate(specs):
            n = len(idx)
            sizes.append(n)
            vals = [abs(x) for x in (b.get("omega_n_min"), b.get("omega_n_max")) if x]
            vals += [abs(x) for x in b.get("decay", []) if x]
            if b.get("roll_u") is not None:
                vals.append(abs(b["roll_u"]))
            static.append(max(vals) if vals else 0.0)

            def row(name, a=0.0, be=0.0, ga=0.0, de=0.0, et=0.0, pw=1):
                names.append(name)
                cols.append((j, a, be, ga, de, et, pw))

            if n == 1:
                for d in b.get("decay", []):
                    row(f"{tag}: Re <= {-d:.4g}", a=d, be=1.0)
                continue
            if any(b.get(x) is not None for x in ("zeta_min", "zeta_max", "omega_n_min", "omega_n_max")):
                row(f"{tag}: a0 > 0", ga=-1.0, pw=2)  # + floor (0.05 scale)^2, added at evaluation
                cols[-1] = cols[-1] + ("floor",)
            if b.get("zeta_min") is not None:
                z = b["zeta_min"]
                row(f"{tag}: zeta >= {z:.4g}", be=-1.0, de=2 * z)
            if b.get("zeta_max") is not None:
                z = b["zeta_max"]
                row(f"{tag}: zeta <= {z:.4g}", be=1.0, de=-2 * z)
            if b.get("omega_n_min") is not None:
                row(f"{tag}: omega_n >= {b['omega_n_min']:.4g}", a=b["omega_n_min"] ** 2, ga=-1.0, pw=2)
            if b.get("omega_n_max") is not None:
                row(f"{tag}: omega_n <= {b['omega_n_max']:.4g}", a=-b["omega_n_max"] ** 2, ga=1.0, pw=2)
            for d in b.get("decay", []):
                row(f"{tag}: a1 > 2 d ({d:.4g})", a=2 * d, be=-1.0)
                row(f"{tag}: p(-d) > 0 ({d:.4g})", a=-d * d, be=d, ga=-1.0, pw=2)
            if b.get("split"):
                row(f"{tag}: real roots (a1^2 >= 4 a0)", ga=4.0, et=-1.0, pw=2)
            if b.get("roll_u") is not None:
                u = b["roll_u"]
                row(f"{tag}: roll root <= {u:.4g} (p(u) <= 0)", a=u * u, be=u, ga=1.0, pw=2)
        self.names = names
        self.sizes = sizes
        self.static = np.array(static, float)
        c = cols
        self.gi = np.array([x[0] for x in c], int)
        self.alpha, self.beta, self.gamma, self.delta, self.eta = (np.array([x[i] for x in c], float) for i in range(1, 6))
        self.pw = np.array([x[6] for x in c], int)
        self.floor = np.array([len(x) > 7 for x in c], bool)
        sz = np.array(sizes, int)
        self.p2, self.p1 = np.flatnonzero(sz == 2), np.flatnonzero(sz == 1)  # pair and one-root groups
        self.p2l, self.p1l = self.p2.tolist(), self.p1.tolist()

    def evaluate(self, x1, x0, dx1, dx0, size):
        """Values (n_rows,) and Jacobian (n_rows, n_gain) from the group coefficients."""
        scale = np.maximum(np.maximum(self.static, size), 0.02)
        sg = scale[self.gi]
        sc = sg ** self.pw
        a = self.alpha + np.where(self.floor, (0.05 * sg) ** 2, 0.0)
        x1r, x0r = x1[self.gi], x0[self.gi]
        sq = np.sqrt(np.maximum(x0r, 1e-12))
        g = (a + self.beta * x1r + self.gamma * x0r + self.delta * sq + self.eta * x1r * x1r) / sc
        c1 = self.beta + 2 * self.eta * x1r
        c0 = self.gamma + self.delta / (2 * sq)
        G = (c1[:, None] * dx1[self.gi] + c0[:, None] * dx0[self.gi]) / sc[:, None]
        return g, G


def _above(values, idx, bound):
    """``numpy.max(values[idx]) > bound`` on a list of floats (False when any of them is NaN, as numpy's max)."""
    v = [values[i] for i in idx]
    if any(x != x for x in v):
        return False
    return max(v) > bound


def _eig_gradients(loop: _Loop, vl, vr, den):
    """``d lambda_i / d k`` = ``l_i^H E r_i / (l_i^H r_i)`` for every gain (rows) and root (columns).

    Each ``E_k`` has one nonzero row ``j_k`` (:class:`_Loop`), so the sum ``sum_j sum_l conj(l_ji) E_kjl r_li`` has
    nonzero terms only at ``j = j_k``: the einsum over those rows adds the same products in the same order as the
    einsum over all of them (bit for bit, tests/test_structured_speed.py), with 1/N of the work."""
    with np.errstate(all="ignore"):
        if loop.E_rows is not None:
            return np.einsum("ki,kl,li->ki", vl.conj()[loop.E_row, :], loop.E_rows, vr) / den
        return np.einsum("ji,kjl,li->ki", vl.conj(), loop.E, vr) / den


#: One evaluation's spectral projectors shared between the namer from scratch (its Schur participations) and the
#: invariant-subspace restrictions: near a coalescence both take the projector of the same group of the same
#: ``A_cl(k)`` and eigenvalues (the same ``spectral_projector(A, w, group)`` call, so the same matrix); False: each
#: computes its own (the reference path, tests/test_structured_shared.py).
SHARE_PROJECTORS = True
#: The SQP's namer from scratch writes its notes (True: the reference path); the SQP reads only the groups.
NAMER_NOTES = False

#: Group structures memoised per constraint cache (then cleared): :func:`_structure`.
STRUCTURES_MAX = 256


def _structure(grp, targets, cache):
    """``(plan, notes, idx, i1, i2, i0)`` of one naming ``grp``: its :func:`_group_specs` (``notes``), their
    :class:`_Plan` (shared by every structure with the same tags and sizes, as before), the group index lists
    and the index arrays of the pair and one-root groups. A function of the naming's index sets and the targets
    only, so memoised in ``cache`` (kept by the caller for the same targets) by those index sets."""
    skey = (tuple((nm, tuple(v)) for nm, v in grp["airframe"].items()),
            tuple((nm, tuple(v)) for nm, v in grp["augmented"].items()),
            tuple(tuple(a) for a in grp.get("ambiguous", [])))
    memo = cache.get("structures")
    if memo is None or len(memo) >= STRUCTURES_MAX:
        memo = cache["structures"] = {}
    hit = memo.get(skey)
    if hit is not None:
        return hit
    specs, notes = _group_specs(grp, targets, cache.setdefault("bounds", {}))
    key = tuple((tag, len(idx)) for tag, idx, _ in specs)
    plan = cache.get(key)
    if plan is None:
        plan = cache[key] = _Plan(specs)
    idx = [list(s[1]) for s in specs]
    i1 = np.array([idx[j][0] for j in plan.p2l]) if plan.p2.size else None
    i2 = np.array([idx[j][1] for j in plan.p2l]) if plan.p2.size else None
    i0 = np.array([idx[j][0] for j in plan.p1l]) if plan.p1.size else None
    hit = memo[skey] = (plan, tuple(notes), idx, i1, i2, i0)
    return hit


def _constraints(loop: _Loop, k, targets: DesignTargets, groups: _Groups | None = None, fresh: bool = False,
                 cache: dict | None = None):
    """All constraints g_j(k) <= 0 (scaled) with gradients, from the current mode groups.

    ``groups``: a :class:`_Groups` carrying the names along an SQP path (None: named from scratch);
    ``cache``: a dict kept by the caller for the same ``targets`` (bounds, :class:`_Plan` and index arrays per
    structure, :func:`_structure`)."""
    A = loop.A_cl(k)
    w, vl, vr, den, kappa = _eig_lr(A)
    dw = _eig_gradients(loop, vl, vr, den)
    # near a coalescence the namer's Schur participations and the restrictions below take the projectors of the
    # same groups of this A and w: computed once (SHARE_PROJECTORS)
    coalescing = not kappa.max() <= KAPPA_EIG          # (True for NaN)
    proj = {} if SHARE_PROJECTORS and coalescing else None
    grp = (groups or _Groups(loop.names))(A, k, (w, vl, vr), dw, kappa, fresh=fresh, proj=proj)
    cache = {} if cache is None else cache
    plan, notes, idx, i1, i2, i0 = _structure(grp, targets, cache)
    nk, ng = len(k), len(idx)
    x1, x0, size = np.zeros(ng), np.zeros(ng), np.zeros(ng)
    dx1, dx0 = np.zeros((ng, nk)), np.zeros((ng, nk))
    p2, p1 = plan.p2, plan.p1
    if p2.size:
        l1, l2, d1, d2 = w[i1], w[i2], dw[:, i1].T, dw[:, i2].T
        x1[p2] = -(l1 + l2).real
        x0[p2] = (l1 * l2).real
        dx1[p2] = -(d1 + d2).real
        dx0[p2] = (d1 * l2[:, None] + l1[:, None] * d2).real
    if p1.size:
        x1[p1] = w[i0].real
        dx1[p1] = dw[:, i0].T.real
    # near a coalescence (some root's kappa above KAPPA_EIG, or NaN): the invariant-subspace restriction (Schur
    # projector) for the groups concerned; with every kappa at most KAPPA_EIG no group is
    kl = kappa.tolist() if coalescing else None
    for j in range(ng if kl is not None else 0):
        if _above(kl, idx[j], KAPPA_EIG):
            c = _coeffs_of_group(loop, A, w, vl, vr, den, kappa, dw, idx[j], proj)
            if c[0] == "root":
                x1[j], dx1[j] = c[1], c[2]
            else:
                x1[j], x0[j], dx1[j], dx0[j] = c[1], c[2], c[3], c[4]
    size[p2] = np.sqrt(np.abs(x0[p2]))
    size[p1] = np.abs(x1[p1])
    g, G = plan.evaluate(x1, x0, dx1, dx0, size)
    return list(plan.names), g, G.reshape(len(g), nk), list(notes)


def _constraints_by_rows(loop: _Loop, k, targets: DesignTargets):
    """:func:`_constraints` row by row (:func:`_coeff_constraints` per group, named from scratch): the
    reference the vectorised evaluation is tested against."""
    A = loop.A_cl(k)
    w, vl, vr, den, kappa = _eig_lr(A)
    with np.errstate(all="ignore"):
        dw = np.einsum("ji,kjl,li->ki", vl.conj(), loop.E, vr) / den
    grp = _Groups(loop.names)(A, k, (w, vl, vr), dw, kappa, fresh=True)
    specs, notes = _group_specs(grp, targets)
    rows = []
    for tag, idx, b in specs:
        c = _coeffs_of_group(loop, A, w, vl, vr, den, kappa, dw, idx)
        rows.extend(_coeff_constraints(tag, c, b, _scale_of(b, c)))
    return ([r[0] for r in rows], np.array([r[1] for r in rows]),
            np.array([r[2] for r in rows]).reshape(len(rows), len(k)), notes)


# --------------------------------------------------------------------------- result

@dataclass(frozen=True, eq=False)
class StructuredResult:
    """Result of :func:`structured_design`.

    gains : dict gain name -> value [input unit per signal unit]
    architecture : Architecture
    A_cl : augmented closed-loop matrix; state_names : its states
    eigenvalues : numpy eigenvalues of A_cl
    modes : dict name -> Mode (airframe and augmented, :func:`closed_loop_modes`)
    ok, violations : targets met in the stated region; margin_ok with margins
    effort : {"J": scaled sum of squares, "sum_sq": plain sum of squares}
    status : "converged" (step or merit change below tol, feasible) | "trust_collapsed" (feasible,
        the trust region shrank below tol: a local stop on a curved constraint boundary) |
        "max_iter" | "stalled" (trust region collapsed, constraints not met) | "failed" (QP failure)
    starts : per start: ok, J, status, iterations
    """

    gains: dict
    architecture: Architecture
    A_cl: np.ndarray
    state_names: list
    eigenvalues: np.ndarray
    modes: dict
    ok: bool
    violations: list
    margin_ok: bool
    effort: dict
    status: str
    iterations: int
    start: str
    history: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    starts: list = field(default_factory=list)

    @property
    def augmented_modes(self) -> dict:
        return {k: v for k, v in self.modes.items() if ":" in k}


#: The QP solver of the SQP sub-problems: "clarabel" (interior point, the problem handed over as matrices: about
#: a millisecond) or "ipopt" (casadi.Opti, the first implementation: about 30 ms; kept for comparison).
QP_SOLVER = "clarabel"


def _solve_qp(k, s, g, G, tr, rho, inset=1e-6, elastic=True, H=None):
    """One SQP sub-problem (see :func:`_solve_qp_ipopt` for the problem) with :data:`QP_SOLVER`."""
    if QP_SOLVER == "ipopt":
        return _solve_qp_ipopt(k, s, g, G, tr, rho, inset=inset, elastic=elastic, H=H)
    return _solve_qp_clarabel(k, s, g, G, tr, rho, inset=inset, elastic=elastic, H=H)


#: Per thread: the QP matrices of each problem shape ``(nk, nc, ns)`` (:func:`_qp_structure`), refilled per call.
_QP_LOCAL = threading.local()
#: Shapes kept per thread before the memo is cleared (a run sees a handful: one per constraint count).
QP_STRUCTURES_MAX = 64


class _QPStructure:
    """The CSC matrices ``P`` (upper triangle of the ``(nk, nk)`` block) and ``A`` (rows ``[G, -I]``, ``[0, -I]``,
    ``[I, 0]``, ``[-I, 0]``) of one QP shape, built once with ``scipy.sparse``; a call writes its values into their
    ``data`` arrays in place (Clarabel copies the matrices when a solver is built). The entries and their order are
    those :func:`_solve_qp_clarabel_reference` builds at every call."""

    def __init__(self, nk, nc, ns):
        import scipy.sparse as sp  # noqa: PLC0415

        nx = nk + ns
        iu = np.triu_indices(nk)
        order = np.lexsort((iu[0], iu[1]))
        self.pr, self.pc = iu[0][order], iu[1][order]
        self.P = sp.csc_matrix((np.zeros(len(self.pr)), self.pr,
                                np.concatenate([[0], np.cumsum(np.bincount(self.pc, minlength=nx))])), shape=(nx, nx))
        m = nc + ns + 2 * nk
        r_d = np.concatenate([np.tile(np.arange(nc), (nk, 1)), (nc + ns + np.arange(nk))[:, None],
                              (nc + ns + nk + np.arange(nk))[:, None]], axis=1)
        v_d = np.concatenate([np.zeros((nk, nc)), np.ones((nk, 1)), -np.ones((nk, 1))], axis=1)
        rows, vals, counts = [r_d.ravel()], [v_d.ravel()], [np.full(nk, nc + 2)]
        if ns:
            rows.append(np.stack([np.arange(ns), nc + np.arange(ns)], axis=1).ravel())
            vals.append(-np.ones(2 * ns))
            counts.append(np.full(ns, 2))
        self.A = sp.csc_matrix((np.concatenate(vals), np.concatenate(rows),
                                np.concatenate([[0], np.cumsum(np.concatenate(counts))])), shape=(m, nx))
        if self.P.data.size != len(self.pr) or self.A.data.size != nk * (nc + 2) + 2 * ns:
            raise RuntimeError("QP structure: scipy.sparse changed the number of stored entries")
        # the G block of A's data, column d_j: entries j * (nc + 2) .. j * (nc + 2) + nc
        self.gview = self.A.data[:nk * (nc + 2)].reshape(nk, nc + 2)[:, :nc]
        import clarabel  # noqa: PLC0415

        self.cones = [clarabel.NonnegativeConeT(m)]


def _qp_settings():
    st = getattr(_QP_LOCAL, "settings", None)
    if st is None:
        import clarabel  # noqa: PLC0415

        st = clarabel.DefaultSettings()
        st.verbose = False
        st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = 1e-10
        st.max_iter = 200
        st.max_threads = CLARABEL_THREADS   # one thread: no Rust thread pool (fork-safe; synthesis._solvers)
        _QP_LOCAL.settings = st
    return st


def _qp_structure(nk, nc, ns):
    memo = getattr(_QP_LOCAL, "shapes", None)
    if memo is None or len(memo) >= QP_STRUCTURES_MAX:
        memo = _QP_LOCAL.shapes = {}
    key = (nk, nc, ns)
    q = memo.get(key)
    if q is None:
        q = memo[key] = _QPStructure(nk, nc, ns)
    return q


def _solve_qp_clarabel(k, s, g, G, tr, rho, inset=1e-6, elastic=True, H=None):
    """:func:`_solve_qp_ipopt`'s problem with Clarabel: variables ``x = [d, sl]`` (``sl`` only when elastic),
    ``min x^T P x / 2 + q^T x`` s.t. ``A x + z = b``, ``z >= 0``. A restoration problem that Clarabel finds
    infeasible is solved again elastic with ``rho = 1e4`` (its least-violation step; IPOPT returned the
    point where its own restoration stopped). The matrices' sparsity is built once per shape
    (:class:`_QPStructure`); the same matrices as :func:`_solve_qp_clarabel_reference`, so the same iterates."""
    k, s, g = np.asarray(k, float), np.asarray(s, float), np.asarray(g, float)
    nk, nc = len(k), len(g)
    G = np.asarray(G, float).reshape(nc, nk)
    tr = np.asarray(tr, float)
    if tr.shape != (nk,):
        tr = np.broadcast_to(tr, (nk,))
    ns = nc if (elastic and nc) else 0
    Pd, q = _qp_objective(k, s, ns, rho, elastic, H)
    qs = _qp_structure(nk, nc, ns)
    qs.P.data[:] = Pd[qs.pr, qs.pc]
    qs.gview[:] = G.T
    b = np.concatenate([-inset - g, np.zeros(ns), tr, tr])
    ans = _clarabel_step(qs.P, q, qs.A, b, qs.cones, _qp_settings(), nk, nc)
    if ans is not None:
        return ans
    if not elastic and nc:
        d, _ = _solve_qp_clarabel(np.zeros(nk), s, g, G, tr, 1e4, inset=inset, elastic=True, H=np.diag(2 / s ** 2))
        return d, (np.zeros(nc) if d is not None else None)
    return None, None


def _qp_objective(k, s, ns, rho, elastic, H):
    """The QP's objective in ``x = [d, sl]``: the ``(nk, nk)`` block ``Pd`` of ``P`` and ``q``. Elastic:
    ``J(k + d)`` (or, with ``H``, its model ``grad J . d + d^T H d / 2``) ``+ rho sum(sl)``; else the step norm
    ``d^T diag(2/s^2) d / 2``."""
    nk = len(k)
    q = np.zeros(nk + ns)
    if elastic and H is not None:
        Pd = np.asarray(H, float)
        q[:nk] = 2 * k / s ** 2
    elif elastic:
        Pd = np.diag(2 * (1 + 1e-6) / s ** 2)
        q[:nk] = 2 * k / s ** 2
    else:
        Pd = np.diag(2 / s ** 2)
    q[nk:] = rho
    return Pd, q


def _clarabel_step(P, q, A, b, cones, settings, nk, nc):
    """One Clarabel solve of a built QP: ``(step, |multipliers of the nc linearised constraints|)`` when it is
    solved (or almost) with a finite answer, else None (the caller decides on a restoration)."""
    import clarabel  # noqa: PLC0415

    try:
        sol = clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()
    except Exception:  # noqa: BLE001
        return None
    if "Solved" in str(sol.status):  # Solved or AlmostSolved
        x, z = np.array(sol.x), np.array(sol.z)
        if np.all(np.isfinite(x)):
            return x[:nk], np.abs(z[:nc]) if nc else np.zeros(0)
    return None


def _solve_qp_clarabel_reference(k, s, g, G, tr, rho, inset=1e-6, elastic=True, H=None):
    """The reference of :func:`_solve_qp_clarabel` (the matrices built with ``scipy.sparse`` at every call; the
    fast path is tested bit for bit against it). :func:`_solve_qp_ipopt`'s problem with Clarabel: variables ``x = [d, sl]`` (``sl`` only when elastic),
    ``min x^T P x / 2 + q^T x`` s.t. ``A x + z = b``, ``z >= 0``. A restoration problem that Clarabel finds
    infeasible is solved again elastic with ``rho = 1e4`` (its least-violation step; IPOPT returned the
    point where its own restoration stopped)."""
    import clarabel  # noqa: PLC0415
    import scipy.sparse as sp  # noqa: PLC0415

    k, s, g = np.asarray(k, float), np.asarray(s, float), np.asarray(g, float)
    nk, nc = len(k), len(g)
    G = np.asarray(G, float).reshape(nc, nk)
    tr = np.broadcast_to(np.asarray(tr, float), (nk,))
    ns = nc if (elastic and nc) else 0
    nx = nk + ns
    Pd, q = _qp_objective(k, s, ns, rho, elastic, H)
    # P: the upper triangle of the (nk, nk) block, column by column (CSC)
    iu = np.triu_indices(nk)
    order = np.lexsort((iu[0], iu[1]))
    pr, pc = iu[0][order], iu[1][order]
    P = sp.csc_matrix((Pd[pr, pc], pr, np.concatenate([[0], np.cumsum(np.bincount(pc, minlength=nx))])), shape=(nx, nx))
    # rows: [G, -I] (linearised constraints), [0, -I] (sl >= 0), [I, 0] and [-I, 0] (trust region)
    m = nc + ns + 2 * nk
    r_d = np.concatenate([np.tile(np.arange(nc), (nk, 1)), (nc + ns + np.arange(nk))[:, None],
                          (nc + ns + nk + np.arange(nk))[:, None]], axis=1)
    v_d = np.concatenate([G.T, np.ones((nk, 1)), -np.ones((nk, 1))], axis=1)
    rows = [r_d.ravel()]
    vals = [v_d.ravel()]
    counts = [np.full(nk, nc + 2)]
    if ns:
        rows.append(np.stack([np.arange(ns), nc + np.arange(ns)], axis=1).ravel())
        vals.append(-np.ones(2 * ns))
        counts.append(np.full(ns, 2))
    Am = sp.csc_matrix((np.concatenate(vals), np.concatenate(rows), np.concatenate([[0], np.cumsum(np.concatenate(counts))])),
                       shape=(m, nx))
    b = np.concatenate([-inset - g, np.zeros(ns), tr, tr])
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = 1e-10
    st.max_iter = 200
    st.max_threads = CLARABEL_THREADS
    ans = _clarabel_step(P, q, Am, b, [clarabel.NonnegativeConeT(len(b))], st, nk, nc)
    if ans is not None:
        return ans
    if not elastic and nc:
        d, _ = _solve_qp_clarabel_reference(np.zeros(nk), s, g, G, tr, 1e4, inset=inset, elastic=True, H=np.diag(2 / s ** 2))
        return d, (np.zeros(nc) if d is not None else None)
    return None, None


def _solve_qp_ipopt(k, s, g, G, tr, rho, inset=1e-6, elastic=True, H=None):
    """One QP with IPOPT (casadi.Opti); returns (step, multipliers of the linearised constraints).

    elastic: ``min J(k + d)`` (or, with ``H``, its model ``grad J . d + d^T H d / 2``) ``+ rho sum(sl)``
    with ``g + G d <= sl - inset``, ``sl >= 0``; otherwise the restoration problem
    ``min |d / s|^2`` with ``g + G d <= -inset``. Always ``|d| <= tr``.
    """
    import casadi as ca  # noqa: PLC0415

    nk, nc = len(k), len(g)
    opti = ca.Opti()
    d = opti.variable(nk)
    if elastic and H is not None:
        gradJ = 2 * k / s ** 2
        obj = ca.dot(ca.DM(gradJ), d) + 0.5 * ca.bilin(ca.DM(H), d, d)
    elif elastic:
        obj = ca.sumsqr((k + d) / s) + 1e-6 * ca.sumsqr(d / s)
    else:  # restoration: the least step into the linearised region
        obj = ca.sumsqr(d / s)
    con = None
    if nc and elastic:
        sl = opti.variable(nc)
        obj = obj + rho * ca.sum1(sl)
        con = ca.DM(g) + ca.DM(G) @ d <= sl - inset
        opti.subject_to(con)
        opti.subject_to(sl >= 0)
    elif nc:
        con = ca.DM(g) + ca.DM(G) @ d <= -inset
        opti.subject_to(con)
    opti.subject_to(opti.bounded(-tr, d, tr))
    opti.minimize(obj)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10,
                                                 "max_iter": 200})
    try:
        sol = opti.solve()
        lam = np.abs(np.array(sol.value(opti.dual(con))).ravel()) if con is not None else np.zeros(0)
        return np.array(sol.value(d)).ravel(), lam
    except RuntimeError:
        try:
            return np.array(opti.debug.value(d)).ravel(), np.zeros(nc)
        except Exception:  # noqa: BLE001
            return None, None


def _bfgs(H, step, y):
    """Powell-damped BFGS update of a Lagrangian Hessian approximation (stays positive definite)."""
    Hs = H @ step
    sHs = float(step @ Hs)
    if sHs <= 1e-300:
        return H
    sy = float(step @ y)
    if sy < 0.2 * sHs:
        th = 0.8 * sHs / (sHs - sy)
        y = th * y + (1 - th) * Hs
        sy = float(step @ y)
    return H + np.outer(y, y) / sy - np.outer(Hs, Hs) / sHs


def _merit(constraints, k, s, rho):
    """Exact merit ``J + rho sum max(0, g)`` of gains ``k``; ``constraints(k) -> (names, g, G)``."""
    names, g, G = constraints(k)
    J = float(np.sum((k / s) ** 2))
    viol = float(np.sum(np.maximum(g, 0.0)))
    return J + rho * viol, J, viol, (names, g, G)


class _LoopConstraints:
    """The constraint function of one loop for :func:`_sqp`: ``self(k) -> (names, g <= 0, Jacobian)``, the mode
    groups carried by continuity along the path (:class:`_Groups`); ``fresh(k)``: the same with the groups named
    from scratch (the SQP's end point is checked with it)."""

    def __init__(self, loop, targets):
        self.loop, self.targets = loop, targets
        self.groups = _Groups(loop.names)
        self.cache = {}

    def __call__(self, k):
        return _constraints(self.loop, k, self.targets, self.groups, cache=self.cache)[:3]

    def fresh(self, k):
        return _constraints(self.loop, k, self.targets, self.groups, fresh=True, cache=self.cache)[:3]

    def clone(self):
        """A constraint function in the state this one is in (its naming reference, counts and memo shared by
        value): evaluating the clone gives what evaluating this one would."""
        c = _LoopConstraints.__new__(_LoopConstraints)
        c.loop, c.targets, c.cache = self.loop, self.targets, self.cache  # cache: deterministic memo (bounds, plans)
        g = c.groups = _Groups(self.groups.names)
        g.ref, g.since, g.counts = self.groups.ref, self.groups.since, dict(self.groups.counts)
        return c


def _loop_constraints(loop, targets):
    """The constraint function of one loop for :func:`_sqp` (names, values g <= 0, Jacobian)."""
    return _LoopConstraints(loop, targets)


#: SQP end points re-checked with groups named from scratch: restarts of the SQP when the carried names differ.
FRESH_RESTARTS = 2


def _sqp_iterations(constraints, k, s, rho, max_iter, tol, soc, H, tr, hist, it, m, J, viol, lin, better):
    """The trust-region iterations of :func:`_sqp` from iteration ``it`` on; returns the state at the stop."""
    status = "max_iter"
    while it < max_iter:
        it += 1
        names, g, G = lin
        d, lam = _solve_qp(k, s, g, G, tr, rho, H=H)
        if d is None:
            status = "failed"
            break
        k_new = k + d
        try:
            m_new, J_new, viol_new, lin_new = _merit(constraints, k_new, s, rho)
        except (ValueError, np.linalg.LinAlgError, RuntimeError):
            m_new = math.inf
        hist.append({"iter": it, "J": J, "violation": viol, "step": float(np.max(np.abs(d / s))),
                     "trust": float(np.max(tr / s))})
        if soc and not better(m_new, m) and math.isfinite(m_new):
            # second-order correction (against the Maratos effect): project the trial point back
            # into its own linearised region with the least step, then test the merit again
            _, g2, G2 = lin_new
            dc, _ = _solve_qp(k_new, s, g2, G2, np.maximum(10 * s, 1.0), rho, inset=1e-6, elastic=False)
            if dc is not None:
                try:
                    m_c, J_c, viol_c, lin_c = _merit(constraints, k_new + dc, s, rho)
                    if better(m_c, m):
                        d, k_new, m_new, J_new, viol_new, lin_new = d + dc, k_new + dc, m_c, J_c, viol_c, lin_c
                except (ValueError, np.linalg.LinAlgError, RuntimeError):
                    pass
        if better(m_new, m):
            small = np.max(np.abs(d / s)) < tol or abs(m - m_new) < 1e-10 * max(1.0, abs(m))
            if H is not None and lin_new[0] == names and lam is not None and len(lam) == len(g):
                y = (2 * (k_new - k) / s ** 2) + (lin_new[2] - G).T @ lam
                H = _bfgs(H, k_new - k, y)
            k, m, J, viol, lin = k_new, m_new, J_new, viol_new, lin_new
            tr = np.minimum(tr * 2.0, 10 * s)
            if small and viol <= 1e-12:
                status = "converged"
                break
        else:
            tr = tr * 0.3
            if np.max(tr / s) < tol:
                status = "trust_collapsed" if viol <= 1e-12 else "stalled"
                break
    return it, status, k, m, J, viol, lin, tr, H


def _sqp(constraints, k0, s, *, rho, max_iter, tr0, tol, soc=True, bfgs=True, first=None):
    """SQP with a trust region on ``min J(k)`` s.t. ``constraints(k)[1] <= 0`` (see the module doc).

    ``constraints(k) -> (names, g, G)``: one loop (:func:`_loop_constraints`) or several models'
    stacked (:mod:`fbwhq.synthesis.structured_multi`). ``first``: ``constraints(k0)`` when already computed
    (``constraints`` then in the state that evaluation left, :func:`_start_evaluations`).
    Returns (k, status, iterations, history, violation).
    """
    k = np.array(k0, float)
    tr = np.maximum(tr0 * s, 1e-3)
    hist = []
    m, J, viol, lin = _merit(constraints if first is None else (lambda _k: first), k, s, rho)
    H = np.diag(2.0 / s ** 2) if bfgs else None
    status = "max_iter"
    it = 0
    better = lambda a, b: a <= b - 1e-12 * max(1.0, abs(b))  # noqa: E731
    fresh = getattr(constraints, "fresh", None)
    restarts = 0
    while True:
        it, status, k, m, J, viol, lin, tr, H = _sqp_iterations(constraints, k, s, rho, max_iter, tol, soc, H, tr,
                                                                 hist, it, m, J, viol, lin, better)
        if fresh is None or restarts >= FRESH_RESTARTS:
            break
        # the carried names against names from scratch at the end point: go on from there if they differ
        lin_f = fresh(k)
        if lin_f[0] == lin[0] and np.array_equal(lin_f[1], lin[1]):
            break
        restarts += 1
        m, J, viol, lin = _merit(lambda _k: lin_f, k, s, rho)
        hist.append({"iter": "renamed", "J": J, "violation": viol})
        if it >= max_iter:
            break
        tr = np.maximum(tr, np.maximum(tr0 * s, 1e-3) * 0.1)
    # restoration: least steps into the linearised region until every constraint holds
    for _ in range(8):
        names, g, G = lin
        if viol <= 1e-12:
            break
        d, _ = _solve_qp(k, s, g, G, np.maximum(10 * s, 1.0), rho, inset=1e-5, elastic=False)
        if d is None:
            break
        k = k + d
        m, J, viol, lin = _merit(constraints, k, s, rho)
        hist.append({"iter": "restore", "J": J, "violation": viol, "step": float(np.max(np.abs(d / s)))})
    if status == "stalled" and viol <= 1e-12:
        status = "trust_collapsed"
    return k, status, it, hist, viol


#: The starts' ranking evaluations reused as the first evaluation of each SQP run from them (a clone of the
#: constraint function in the state the ranking left): the same values, one evaluation with names from scratch
#: less per run. False: every run evaluates its start again (the reference path, tests/test_sqp_perf.py).
REUSE_START_EVALUATIONS = True


def _start_evaluations(new_path, starts, s, rho):
    """The starts ranked by merit at their gains: ``([(merit, key)] sorted, {key: (path, (names, g, G))})``;
    ``new_path()`` gives a fresh constraint function. A start whose evaluation raises is left out."""
    ranked, evaluated = [], {}
    for key, k0 in starts.items():
        path = new_path()
        try:
            m, _, _, lin = _merit(path, k0, s, rho)
        except (ValueError, np.linalg.LinAlgError, RuntimeError):
            continue
        ranked.append((m, key))
        evaluated[key] = (path, lin)
    ranked.sort()
    return ranked, evaluated


def _start_path(evaluated, key, new_path):
    """(constraint function, first evaluation) for one SQP run from start ``key``: a clone of the ranking's path
    and its evaluation (:data:`REUSE_START_EVALUATIONS`), else a fresh path and None."""
    if REUSE_START_EVALUATIONS and key in evaluated:
        path, lin = evaluated[key]
        return path.clone(), lin
    return new_path(), None


def structured_design(A, B, states, targets: DesignTargets, *, inputs, architecture: Architecture | None = None,
                      speed: float | None = None, actuator_bandwidth: float = 20.0, washout_tau: float = 1.0,
                      initial: dict | None = None, input_max: float = math.radians(20),
                      signal_max: dict | None = None, rho: float = 100.0, max_iter: int = 80,
                      trust: float = 1.0, tol: float = 1e-5, all_starts: bool = True,
                      variants=((True, True), (False, False)), n_random: int = 0,
                      seed: int = 0, prefer_signs: bool = True) -> StructuredResult:
    """Least-effort measured-output gains meeting the mode targets, with actuators and washout.

    Parameters
    ----------
    A, B : ndarray
        Airframe model over ``states`` (canonical); a LinearModel may be passed as A.
    states : sequence of str
    targets : DesignTargets
    inputs : sequence of str
        Names of the columns of B.
    architecture : Architecture, optional
        Default :func:`default_architecture`.
    speed : float
        True airspeed for alpha, beta, nz [m/s] (from the model's condition if a LinearModel).
    actuator_bandwidth : float
        First-order actuator pole [rad/s].
    washout_tau : float
        Yaw-rate washout time constant [s].
    initial : dict name -> ndarray (m, n), optional
        Full-state gains ``u = -K x`` to start from (projected by least squares). Default: the
        answers of :func:`place_modes` and :func:`lqr_design`, computed once per airframe and targets
        (:func:`_start_gain`: the washout, actuator and effort scale do not enter them).
    input_max, signal_max :
        Bryson scales of the effort ``J = sum (k_i y_max,i / u_max)^2``.
    rho : float
        Penalty on constraint slack (elastic QP and merit) [-].
    variants : tuple of (soc, bfgs)
        SQP variants run from every start: second-order correction on/off, BFGS Lagrangian
        Hessian on/off (the exact Hessian of J only).
    n_random, seed : int
        Extra starts ``k_i ~ N(0, (s_i / 2)^2)`` from a seeded generator (deterministic).
    all_starts : bool
        Run the SQP from every start and keep the least effort answer that meets the targets
        (the problem is not convex: different starts end in different local minima); False
        stops at the first start that meets them.
    prefer_signs : bool
        Rank answers meeting the targets by sign consistency (:func:`gain_sign_check`) before effort, and
        when the best answer has a gain of the physically wrong sign, restart (a continuation) from it with
        the wrong-sign gains set to zero: a sign-consistent answer meeting the targets replaces it (e.g.
        case 1d: an alpha gain of the destabilising sign, leaning on a large theta gain).

    Returns
    -------
    StructuredResult
    """
    if hasattr(A, "A") and hasattr(A, "states"):
        states = A.states if states is None else states
        speed = speed or A.condition.speed
        A = A.A
    A = np.asarray(A, float)
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    states = list(states)
    inputs = list(inputs)
    speed = speed or 90.0
    arch = architecture or default_architecture(B, states, inputs, speed, actuator_bandwidth=actuator_bandwidth,
                                                washout_tau=washout_tau)
    loop = _Loop(A, B, states, inputs, arch)
    d = math.radians
    smax = {"q": d(5), "alpha": d(5), "nz": 0.2, "theta": d(5), "beta": d(5), "r": d(5), "r_washout": d(5),
            "p": d(10), "phi": d(10), "u": 5.0}
    smax.update(signal_max or {})
    s = np.array([input_max / smax[sig] for _, sig, _ in arch.gains])
    notes = []
    if initial is None:
        initial = {}
        try:
            initial["place"] = _start_gain("place", A, B, states, targets, inputs, speed)
        except Exception as err:  # noqa: BLE001
            notes.append(f"place start unavailable: {err}")
        try:
            initial["lqr"] = _start_gain("lqr", A, B, states, targets, inputs, speed)
        except Exception as err:  # noqa: BLE001
            notes.append(f"lqr start unavailable: {err}")
    starts = {"zero": np.zeros(len(arch.gains))}
    for key, K in initial.items():
        starts[key] = project_gains(loop, K, inputs)
    rng = np.random.default_rng(seed)
    for j in range(n_random):  # scattered starts: the problem has several local minima
        starts[f"random{j}"] = rng.normal(0.0, 0.5, len(arch.gains)) * s
    ranked, evaluated = _start_evaluations(lambda: _loop_constraints(loop, targets), starts, s, rho)
    best = None
    tried = []
    runs = [(key, v) for _, key in ranked for v in variants]
    def signs_ok(k):
        if not prefer_signs:
            return True
        return gain_sign_check(arch, dict(zip(arch.names, map(float, k))), B, states, inputs)["consistent"]

    def attempt(key, k0, soc, bfgs):
        nonlocal best
        cons, first = _start_path(evaluated, key, lambda: _loop_constraints(loop, targets))
        k, status, it, hist, viol = _sqp(cons, k0, s, rho=rho, max_iter=max_iter, tr0=trust, tol=tol, soc=soc,
                                         bfgs=bfgs, first=first)
        key = f"{key} ({'SOC' if soc else 'no SOC'}, {'BFGS' if bfgs else 'exact-J Hessian'})"
        A_cl = loop.A_cl(k)
        ok, v = satisfied(A_cl, loop.names, targets)
        sg = signs_ok(k)
        cand = (not ok, not (ok and sg), float(np.sum((k / s) ** 2)), key, k, status, it, hist, (ok, list(v)))
        if best is None or cand[:3] < best[:3]:
            best = cand
        tried.append({"start": key, "ok": ok, "signs_consistent": sg, "J": cand[2], "status": status,
                      "iterations": it})
        if not ok:
            notes.append(f"start {key!r}: {status} after {it} iterations, targets not met")
        return ok

    for key, (soc, bfgs) in runs:
        if attempt(key, starts[key], soc, bfgs) and not all_starts:
            break
    if prefer_signs and best is not None and not best[0] and best[1]:
        # continuation: restart from the best answer with its wrong-sign gains removed
        chk = gain_sign_check(arch, dict(zip(arch.names, map(float, best[4]))), B, states, inputs)
        k0 = np.array([0.0 if nm in chk["inconsistent"] else v for nm, v in zip(arch.names, best[4])])
        for soc, bfgs in variants:
            attempt(f"sign-corrected ({', '.join(chk['inconsistent'])} set to 0)", k0, soc, bfgs)
        if best[1]:
            notes.append("no sign-consistent answer met the targets: kept one with gains of the physically "
                         f"unexpected sign ({', '.join(chk['inconsistent'])})")
        else:
            notes.append(f"sign-inconsistent local optimum rejected ({', '.join(chk['inconsistent'])} of the "
                         f"unexpected sign); kept {best[3]}")
    _, _, J, key, k, status, it, hist, (ok, viol) = best
    A_cl = loop.A_cl(k)  # ok, viol: satisfied(A_cl, loop.names, targets) as computed in attempt() for this k
    mok, _ = satisfied(A_cl, loop.names, targets, use_margin=True, tol=1e-6)
    modes, mnotes = closed_loop_modes(A_cl, loop.names, return_notes=True)
    return StructuredResult(
        gains={name: float(x) for name, x in zip(arch.names, k)}, architecture=arch, A_cl=A_cl,
        state_names=list(loop.names), eigenvalues=np.linalg.eigvals(A_cl), modes=modes, ok=ok, violations=viol,
        margin_ok=mok, effort={"J": float(J), "sum_sq": float(np.sum(k ** 2))}, status=status, iterations=it,
        start=key, history=hist, notes=notes + mnotes, starts=tried)


def run(plant, targets: DesignTargets, limits: dict | None = None, **options):
    """Registry entry ``structured``: :func:`structured_design` on one LinearModel, actuator bandwidth
    and effort scale from its input limits; returns a :class:`fbwhq.synthesis.contract.SynthesisResult`."""
    from .contract import DEFAULT_BANDWIDTH, DEFAULT_DEFLECTION, input_limits, result_from  # noqa: PLC0415

    limits = input_limits(plant) if limits is None else limits
    options.setdefault("actuator_bandwidth", limits.get("bandwidth") or DEFAULT_BANDWIDTH)
    options.setdefault("input_max", min(limits.get("deflection_by_input", {}).values(), default=DEFAULT_DEFLECTION))
    r = structured_design(plant.A, plant.B, list(plant.states), targets, inputs=list(plant.inputs),
                          speed=plant.condition.speed, **options)
    loop = _Loop(np.asarray(plant.A, float), np.asarray(plant.B, float), list(plant.states), list(plant.inputs),
                 r.architecture)
    ctl = _controller_of(loop, [r.gains[n] for n in r.architecture.names], r.gains)
    # the SQP's own stop reason in the contract's words; a loop missing its targets is "failed"
    status = {"converged": "optimal"}.get(r.status, "feasible") if r.ok else "failed"
    return result_from("structured", plant, ctl, targets, status=status, solver_status=r.status,
                       violations=list(r.violations), notes=list(r.notes), effort=dict(r.effort), details=r)
