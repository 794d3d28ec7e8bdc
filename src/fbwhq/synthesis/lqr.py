"""LQR (python-control) with a least-effort search of mode-wise Bryson weights.

Weights. Bryson's rule scales each state and input by its largest acceptable value,
``Q_ii = 1 / x_i,max^2``, ``R_jj = 1 / u_j,max^2``. The state weight is a sum of one diagonal
block per mode, over the states that mode lives in,

    ``Q(rho) = sum_mode rho_mode Q_mode``,  ``Q_mode = diag(1 / x_max^2 on MODE_STATES[mode])``,

(phugoid: u, theta; short period: w, q; Dutch roll: v, r; roll: p; spiral: phi, r; roll-spiral:
p, phi), so one scalar ``rho`` per mode says how hard that mode is pushed.

Search (coordinate-wise, in log10 rho):

1. every ``rho`` starts at ``rho_min``; while the targets (with margin) are not met, the ``rho`` of
   every violated mode is multiplied by ``grow`` (at most ``max_grow`` rounds);
2. then, mode by mode, ``rho`` is bisected down (``bisect_steps`` steps in log10 between
   ``rho_floor`` and its value) to the smallest value that keeps all targets met; a second pass
   repeats it since the modes interact.

The result is the least-effort weight set found by this search, a local answer (not a global
minimum of ``||K||``). Effort is reported as ``||K||_F`` and, per airframe mode, the peak
actuator demand ``max_t |u_j(t)|`` for a "unit" initial condition along that mode (the real part
of its eigenvector scaled so that its largest Bryson-normalised component ``|x_i| / x_i,max`` is
one), simulated on the closed loop with the matrix exponential.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..analysis import modes_of
from .targets import DesignTargets, satisfied

__all__ = ["LQRResult", "lqr_design", "MODE_STATES", "default_state_max", "peak_demand", "run"]

MODE_STATES = {
    "phugoid": ("u", "theta"),
    "short_period": ("w", "q"),
    "dutch_roll": ("v", "r"),
    "roll": ("p",),
    "spiral": ("phi", "r"),
    "roll_spiral": ("p", "phi"),
}


def default_state_max(states, speed: float | None = None) -> dict:
    """Largest acceptable perturbations for Bryson's rule [SI]: 5 m/s, 5 deg (w, v as V x 5 deg),
    5 deg/s pitch and yaw rate, 10 deg/s roll rate, 10 deg bank."""
    d = math.radians
    V = speed if speed else 60.0
    table = {"u": 5.0, "w": V * d(5), "q": d(5), "theta": d(5), "v": V * d(5), "p": d(10), "r": d(5), "phi": d(10)}
    return {s: table[s] for s in states}


@dataclass(frozen=True, eq=False)
class LQRResult:
    """Result of :func:`lqr_design`.

    Attributes
    ----------
    K : ndarray (m, n)
        ``u = -K x``.
    Q, R : ndarray
        The weights of the answer.
    rho : dict
        Mode multipliers of the answer.
    ok, violations : targets met in the stated region.
    margin_ok : targets met in the region with margins (what the search asked for).
    effort : dict
        ``{"K_fro": ||K||_F, "peak_demand": {mode: {input: peak |u|}}}``.
    eigenvalues : ndarray
        ``numpy.linalg.eigvals(A - B K)``.
    history : list
        ``(rho dict, met)`` for every weight set tried.
    """

    K: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    rho: dict
    ok: bool
    violations: list
    margin_ok: bool
    effort: dict
    eigenvalues: np.ndarray
    history: list = field(default_factory=list)
    notes: list = field(default_factory=list)


def peak_demand(A, B, K, states, inputs=None, state_max=None, t_end: float | None = None, n_t: int = 400) -> dict:
    """Peak ``|u_j(t)|`` of ``u = -K x`` from a unit initial condition along each closed-loop mode.

    The samples ``x_{k+1} = E x_k`` and demands ``K x_k`` are the products of the sample-by-sample
    recursion (:func:`_peak_demand_reference`), written into preallocated rows (``out=``) and reduced
    once: the same peaks to the bit (tests/test_lqr_speed.py)."""
    return _peak_demand(A, B, K, states, inputs, state_max, t_end, n_t, stored=True)


def _peak_demand_reference(A, B, K, states, inputs=None, state_max=None, t_end=None, n_t: int = 400) -> dict:
    """:func:`peak_demand` as it was: ``x = E @ x`` and a running maximum of ``|K @ x|``, for the tests."""
    return _peak_demand(A, B, K, states, inputs, state_max, t_end, n_t, stored=False)


def _peak_demand(A, B, K, states, inputs, state_max, t_end, n_t, *, stored):
    A_cl = A - B @ K
    modes = modes_of(A_cl, states)
    w, V = np.linalg.eig(A_cl)
    inputs = inputs or [f"u{j}" for j in range(B.shape[1])]
    xm = np.array([state_max[s] for s in states]) if state_max else np.ones(len(states))
    out = {}
    for name, m in modes.items():
        z = m.eigenvalues[-1]
        i = int(np.argmin(np.abs(w - z)))
        x0 = V[:, i].real if np.linalg.norm(V[:, i].real) > 1e-9 else V[:, i].imag
        x0 = x0 / np.max(np.abs(x0 / xm))
        sig = -float(np.max(m.eigenvalues.real))
        T = t_end or min(max(5.0 / max(sig, 1e-3), 1.0), 600.0)
        dt = T / n_t
        E = scipy.linalg.expm(A_cl * dt)
        if stored:
            X = np.empty((n_t + 1, len(x0)))
            U = np.empty((n_t + 1, K.shape[0]))
            X[0] = x0
            np.matmul(K, X[0], out=U[0])
            for k in range(n_t):
                np.matmul(E, X[k], out=X[k + 1])
                np.matmul(K, X[k + 1], out=U[k + 1])
            peak = np.max(np.abs(U), axis=0)
        else:
            x = x0.copy()
            peak = np.abs(K @ x)
            for _ in range(n_t):
                x = E @ x
                peak = np.maximum(peak, np.abs(K @ x))
        out[name] = {inputs[j]: float(peak[j]) for j in range(len(inputs))}
    return out


def _care_gain(A, B, Q, R):
    """``K = R^-1 B' X`` with ``X`` the stabilising solution of the continuous algebraic Riccati
    equation, by ``scipy.linalg.solve_continuous_are`` and ``numpy.linalg.solve``.

    This is the computation ``control.lqr(A, B, Q, R)`` performs when slycot is not installed
    (python-control ``mateqn.care``, method "scipy": the same two calls on the same arrays, so the
    same K to the bit); what it leaves out is python-control's per-call overhead (the attempted
    slycot import, shape and symmetry checks, and the closed-loop ``eig`` it returns and the
    search does not use), about 3 of its 4.9 ms on the 8x8 models. The search's path; the answer's K
    is computed by ``control.lqr`` (tests/test_synthesis_perf.py checks that the two agree)."""
    X = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ X)


# ----------------------------------------------------------------------------- the verdict from the roots alone

#: Roots whose eigenvalue condition number exceeds this are not judged from the roots alone (the namer's
#: eigenvector limit, ``core.modes.EIGENVECTOR_KAPPA_LIMIT``, is the same order).
_KAPPA_LIMIT = 1e4
#: Perturbation allowed between this eigen-decomposition and the namer's, per root: ``1e-10 kappa_i ||A||_F``
#: (a backward-stable eigensolver moves a simple root by about ``n eps kappa_i ||A||``, n eps = 1.8e-15 for
#: n = 8: the bound is ~5e4 times that).
_ROOT_SLACK = 1e-10
#: Root spacing (relative to the largest root) below which the atoms the namer forms could differ from
#: conjugate pairs and real singletons (its coincidence tolerance is below 3.2e-8, core.modes._atoms).
_SPACING_MIN = 1e-6


class _RootScreen:
    """A verdict of ``satisfied(A_cl, states, targets, use_margin=True, tol=tol)`` from the closed-loop roots
    alone, where they decide it; built once per weight search (the targets' bounds read once).

    :meth:`unreachable` is True only where ``satisfied`` is certainly False. ``satisfied`` is True only if
    every targeted mode is named, each with its own roots (a pair mode two roots, a single mode one; the
    namer never splits a conjugate pair, ``core.modes._atoms``), and each meets its bounds as
    :func:`.targets.mode_violations` judges them. So if no disjoint choice of roots (a conjugate pair or
    two real roots for each targeted pair mode, one root for each single mode) meets every targeted mode's
    bounds, the targets are not met, whatever the names. The roots come from ``numpy.linalg.eig``, each
    with its condition number ``kappa_i = |v_i| |row i of V^-1|``; each root may lie anywhere within
    ``_ROOT_SLACK * kappa_i * ||A_cl||_F`` of its value here (the namer's own decomposition, another LAPACK
    call, may differ from it in the last bits), and damping ratio, natural
    frequency and real part are judged as intervals over those discs. :meth:`unreachable` is False (name
    the modes) whenever a premise is in doubt: state names other than the canonical 8- or 4-state sets in
    canonical order, targets other than airframe modes, a root with ``kappa > 1e4``, roots within
    ``1e-6 max|lambda|`` of each other or (complex ones) of the real axis, slack discs not well apart."""

    def __init__(self, states, targets: DesignTargets, tol: float = 1e-9):
        from ..core.constants import (CANONICAL_STATES, LATERAL_STATES, LONGITUDINAL_STATES,  # noqa: PLC0415
                                      PAIR_MODES, SINGLE_MODES)

        names = list(targets.modes)
        self.active = bool(tuple(states) in (CANONICAL_STATES, LONGITUDINAL_STATES, LATERAL_STATES) and names
                           and all(k in PAIR_MODES or k in SINGLE_MODES for k in names))
        self.modes = []  # (name, pair?, bounds of targets.effective(name, True))
        if self.active:
            for k in names:
                e = targets.effective(k, True)
                self.modes.append((k, k in PAIR_MODES, (e.zeta_min, e.zeta_max, e.omega_n_min, e.omega_n_max,
                                                        e.zeta_omega_min, e.real_max)))
        self.tol = float(tol)

    def unreachable(self, A_cl) -> bool:
        if not self.active:
            return False
        tol, ulp = self.tol, 1e-12  # ulp: relative room for the rounding of the interval arithmetic here
        try:  # eigenvalue condition numbers kappa_i = |v_i| |row i of V^-1| (the left eigenvectors' rows)
            w, V = np.linalg.eig(A_cl)
            kap = np.linalg.norm(V, axis=0) * np.linalg.norm(np.linalg.inv(V), axis=1)
        except np.linalg.LinAlgError:
            return False
        if not (np.all(np.isfinite(w)) and np.all(kap <= _KAPPA_LIMIT)):
            return False
        n = len(w)
        re, im = w.real, w.imag
        scale = max(float(np.max(np.abs(w))), 1e-12)
        delta = _ROOT_SLACK * kap * float(np.linalg.norm(A_cl))
        if np.any((im != 0) & (np.abs(im) <= _SPACING_MIN * scale)):
            return False
        dist = np.abs(w[:, None] - w[None, :])
        np.fill_diagonal(dist, np.inf)
        if np.any(dist <= np.maximum(_SPACING_MIN * scale, 100.0 * (delta[:, None] + delta[None, :]))):
            return False
        # plain floats from here (a few roots: numpy's per-call overhead would dominate)
        wl, dl = w.tolist(), delta.tolist()
        pairs = []  # (i, j, oscillatory?) for conjugate pairs (i: Im > 0) and pairs of two real roots
        real = []
        for i, z in enumerate(wl):
            if z.imag > 0:
                if i + 1 >= n or wl[i + 1] != z.conjugate():
                    return False  # LAPACK gives a real matrix's conjugate pairs as exact neighbours: else, name
                pairs.append((i, i + 1, True))
            elif z.imag == 0:
                real.append(i)
        if len(real) + 2 * len(pairs) != n:
            return False
        pairs += [(real[x], real[y], False) for x in range(len(real)) for y in range(x + 1, len(real))]
        pp = []  # per pair: (i, j, governing real part low end, free?, zeta interval, omega_n interval)
        for i, j, osc in pairs:
            d = max(dl[i], dl[j])
            if osc:  # oscillatory for certain (|Im| >> the namer's 1e-7 max|lambda| threshold): sigma, |lambda|
                sig, r = wl[i].real, abs(wl[i])
                gov = sig - d - ulp * abs(sig)
                if r - d <= 0:
                    pp.append((i, j, gov, True, None, None))
                    continue
                zc = -sig / r
                dz = 2 * d / (r - d) + ulp * (1 + abs(zc))
                pp.append((i, j, gov, False, (zc - dz, zc + dz), (r - d - ulp * r, r + d + ulp * r)))
                continue
            # two real roots: |l1|, |l2| intervals; omega_n = sqrt(l1 l2), |zeta| = (sqrt t + 1/sqrt t)/2, t = l1/l2
            a_, c_ = wl[i].real, wl[j].real
            gov = max(a_, c_)
            gov = gov - d - ulp * abs(gov)
            la0, la1 = abs(a_) - dl[i], abs(a_) + dl[i]
            lc0, lc1 = abs(c_) - dl[j], abs(c_) + dl[j]
            if la0 <= 0 or lc0 <= 0:  # a root may cross zero: any zeta, omega_n (or none)
                pp.append((i, j, gov, True, None, None))
            elif (a_ > 0) != (c_ > 0):  # l1 l2 < 0: zeta and omega_n undefined for certain
                pp.append((i, j, gov, False, None, None))
            else:
                t0, t1 = la0 / lc1, la1 / lc0
                g0, g1 = 0.5 * (math.sqrt(t0) + 1 / math.sqrt(t0)), 0.5 * (math.sqrt(t1) + 1 / math.sqrt(t1))
                g_lo = (1.0 if t0 <= 1 <= t1 else min(g0, g1)) * (1 - ulp)
                g_hi = max(g0, g1) * (1 + ulp)
                zeta = (g_lo, g_hi) if a_ < 0 else (-g_hi, -g_lo)
                wn = (math.sqrt(la0 * lc0) * (1 - ulp), math.sqrt(la1 * lc1) * (1 + ulp))
                pp.append((i, j, gov, False, zeta, wn))
        singles = [((i,), z.real - dl[i] - ulp * abs(z.real)) for i, z in enumerate(wl)]
        cand = []
        for _, pair, (zmin, zmax, wmin, wmax, zwmin, rmax) in self.modes:
            ok = []
            for c in (pp if pair else singles):
                gov = c[2] if pair else c[1]
                if (zwmin is not None and not -gov >= zwmin - tol) or (rmax is not None and not gov <= rmax + tol):
                    continue
                if pair and not c[3]:
                    zeta, wn = c[4], c[5]  # None: undefined, a bound on it is violated
                    if ((zmin is not None and (zeta is None or not zeta[1] >= zmin - tol))
                            or (zmax is not None and (zeta is None or not zeta[0] <= zmax + tol))
                            or (wmin is not None and (wn is None or not wn[1] >= wmin - tol))
                            or (wmax is not None and (wn is None or not wn[0] <= wmax + tol))):
                        continue
                ok.append(c[:2] if pair else c[0])
            cand.append(ok)
        if any(not c for c in cand):
            return True
        cand.sort(key=len)

        def place(t, used):
            return t == len(cand) or any(place(t + 1, used | set(c)) for c in cand[t] if not used.intersection(c))

        return not place(0, frozenset())


def _targets_unreachable(A_cl, states, targets: DesignTargets, *, tol: float = 1e-9) -> bool:
    """:meth:`_RootScreen.unreachable` of one closed loop (True only where ``satisfied(A_cl, states, targets,
    use_margin=True, tol=tol)`` is certainly False)."""
    return _RootScreen(states, targets, tol).unreachable(np.asarray(A_cl, float))


def lqr_design(A, B, states, targets: DesignTargets, *, inputs=None, state_max: dict | None = None,
               input_max: dict | float = math.radians(20), speed: float | None = None,
               rho_min: float = 1e-3, rho_floor: float = 1e-6, grow: float = 4.0, max_grow: int = 30,
               bisect_steps: int = 8, demand: bool = True) -> LQRResult:
    """Least-effort LQR weights meeting the mode targets.

    Parameters
    ----------
    A, B : ndarray
        Open-loop model over ``states`` (canonical order). A LinearModel may be passed as A.
    states : sequence of str
    targets : DesignTargets
    inputs : sequence of str, optional
        Input names (for the report).
    state_max : dict, optional
        Bryson's largest acceptable state values [SI]; default :func:`default_state_max`.
    input_max : float or dict
        Largest acceptable input [rad]; default 20 deg for every input.
    speed : float, optional
        True airspeed for the default w and v scales [m/s].

    Returns
    -------
    LQRResult
        ``ok`` False with the violations when no weight set up to ``grow**max_grow`` met them.

    Notes
    -----
    Each weight set is solved once: the bisection and the final solve revisit sets already
    tried (the same multipliers, compared exactly), and those reuse the stored gain and verdict
    (``history`` still lists every visit). Inside the search the Riccati gain comes from
    :func:`_care_gain` (scipy's CARE, as ``control.lqr`` computes it); the returned K from ``control.lqr``. The bisection reads only whether a weight
    set meets the targets: there a verdict the closed-loop roots decide (:class:`_RootScreen`: no
    assignment of roots to the targeted modes meets their bounds) is taken without naming the modes, and
    the violations are named only if the set is visited again where they are read. Reference (every
    visit re-solved by ``control.lqr`` and checked by ``satisfied``): :func:`_lqr_design_reference`;
    tests/test_lqr_speed.py and tests/test_synthesis_perf.py compare the two.
    """
    return _lqr_design(A, B, states, targets, inputs=inputs, state_max=state_max, input_max=input_max,
                       speed=speed, rho_min=rho_min, rho_floor=rho_floor, grow=grow, max_grow=max_grow,
                       bisect_steps=bisect_steps, demand=demand, fast=True)


def _lqr_design_reference(A, B, states, targets: DesignTargets, **options) -> LQRResult:
    """The search as it was before the fast path: ``control.lqr`` and ``satisfied`` for every
    visit of every weight set (kept as the reference for tests/test_synthesis_perf.py)."""
    return _lqr_design(A, B, states, targets, fast=False, **options)


def _lqr_design(A, B, states, targets: DesignTargets, *, inputs=None, state_max: dict | None = None,
                input_max: dict | float = math.radians(20), speed: float | None = None,
                rho_min: float = 1e-3, rho_floor: float = 1e-6, grow: float = 4.0, max_grow: int = 30,
                bisect_steps: int = 8, demand: bool = True, fast: bool = True) -> LQRResult:
    import control  # noqa: PLC0415

    if hasattr(A, "A") and hasattr(A, "states"):
        states = A.states if states is None else states
        speed = speed or A.condition.speed
        A = A.A
    A = np.asarray(A, float)
    n = A.shape[0]
    B = np.asarray(B, float).reshape(n, -1)
    states = list(states)
    m_in = B.shape[1]
    inputs = list(inputs) if inputs else [f"u{j}" for j in range(m_in)]
    state_max = state_max or default_state_max(states, speed)
    umax = np.array([input_max[i] if isinstance(input_max, dict) else input_max for i in inputs], float)
    R = np.diag(1.0 / umax ** 2)
    weighted = [k for k in MODE_STATES if any(s in states for s in MODE_STATES[k])]
    blocks, diags = {}, {}
    for k in weighted:
        d = np.array([1.0 / state_max[s] ** 2 if s in MODE_STATES[k] else 0.0 for s in states])
        blocks[k] = np.diag(d)
        diags[k] = d
    # a mode with a target gets a free multiplier; roll/spiral targets also drive roll_spiral
    free = [k for k in weighted if k in targets.modes or (k == "roll_spiral" and
                                                          ("roll" in targets.modes or "spiral" in targets.modes))]
    rho = {k: rho_min for k in weighted}
    history = []
    notes = []

    solved = {}  # exact multipliers -> (K, Q, ok, violations or None) of the fast path
    screen = _RootScreen(states, targets, 1e-9)

    def solve(r, final=False, verdict_only=False):
        """K, Q, ok, violations of one weight set. ``verdict_only`` (the bisection reads only ``ok``): a
        verdict decided from the roots alone (:func:`_targets_unreachable`) leaves the violations None."""
        key = tuple(r[k] for k in weighted)
        if fast and key in solved and not final:
            K, Q, ok, viol = solved[key]
            if viol is None and not verdict_only:
                ok_, viol = satisfied(A - B @ K, states, targets, use_margin=True, tol=1e-9)
                solved[key] = (K, Q, ok_, tuple(viol))
            history.append((dict(r), ok))
            return K, Q, ok, None if viol is None else list(viol)
        if fast:  # the same sums, element by element, on the diagonals only (the off-diagonal terms are zeros)
            Q = np.diag(sum(r[k] * diags[k] for k in weighted))
        else:
            Q = sum(r[k] * blocks[k] for k in weighted)
        if fast and not final:
            K = _care_gain(A, B, Q, R)
        else:
            K, _, _ = control.lqr(A, B, Q, R)
            K = np.asarray(K, float)
        if fast and final and key in solved and np.array_equal(K, solved[key][0]) and solved[key][3] is not None:
            ok, viol = solved[key][2], list(solved[key][3])
        elif fast and verdict_only and screen.unreachable(A - B @ K):
            ok, viol = False, None
        else:
            ok, viol = satisfied(A - B @ K, states, targets, use_margin=True, tol=1e-9)
        if fast:
            solved[key] = (K, Q, ok, None if viol is None else tuple(viol))
        history.append((dict(r), ok))
        return K, Q, ok, viol

    K, Q, ok, viol = solve(rho)
    rounds = 0
    while not ok and rounds < max_grow:
        bad = {v.split(":")[0] for v in viol}
        hit = [k for k in free if k in bad or (k == "roll_spiral" and bad & {"roll", "spiral", "roll_spiral"})
               or (k == "spiral" and "roll" in bad and "roll" not in weighted)]
        if not hit:  # violation in a mode without a multiplier (augmented, naming): push all
            hit = free
        for k in hit:
            rho[k] *= grow
        K, Q, ok, viol = solve(rho)
        rounds += 1
    if not ok:
        notes.append(f"no weight set met the targets after {rounds} growth rounds")
        if fast:  # the answer's K from control.lqr (the reference took it from the last solve)
            K = np.asarray(control.lqr(A, B, Q, R)[0], float)
    else:
        for _ in range(2):
            for k in free:
                hi, lo = math.log10(rho[k]), math.log10(rho_floor)
                r_try = dict(rho)
                r_try[k] = rho_floor
                if solve(r_try, verdict_only=True)[2]:
                    rho[k] = rho_floor
                    continue
                for _ in range(bisect_steps):
                    mid = 0.5 * (hi + lo)
                    r_try[k] = 10 ** mid
                    if solve(r_try, verdict_only=True)[2]:
                        hi = mid
                    else:
                        lo = mid
                rho[k] = 10 ** hi
        K, Q, ok_m, _ = solve(rho, final=True)
    A_cl = A - B @ K
    ok_s, viol_s = satisfied(A_cl, states, targets)
    if not (fast and ok):  # with fast and ok, solve(rho, final=True) made this very call
        ok_m, _ = satisfied(A_cl, states, targets, use_margin=True)
    effort = {"K_fro": float(np.linalg.norm(K))}
    if demand:
        effort["peak_demand"] = peak_demand(A, B, K, states, inputs, state_max)
    return LQRResult(K=K, Q=Q, R=R, rho=dict(rho), ok=ok_s, violations=viol_s, margin_ok=ok_m, effort=effort,
                     eigenvalues=np.linalg.eigvals(A_cl), history=history, notes=notes)


def run(plant, targets: DesignTargets, limits: dict | None = None, **options):
    """Registry entry ``lqr``: :func:`lqr_design` on one LinearModel, Bryson input scales from its
    deflection limits (20 deg where none); returns a :class:`fbwhq.synthesis.contract.SynthesisResult`
    (status "optimal": the Riccati answer is optimal for the weights found)."""
    from .contract import DEFAULT_DEFLECTION, input_limits, result_from, state_feedback  # noqa: PLC0415

    limits = input_limits(plant) if limits is None else limits
    options.setdefault("input_max", limits.get("deflection_by_input") or DEFAULT_DEFLECTION)
    r = lqr_design(plant.A, plant.B, list(plant.states), targets, inputs=list(plant.inputs),
                   speed=plant.condition.speed, **options)
    ctl = state_feedback(r.K, plant.states, plant.inputs)
    return result_from("lqr", plant, ctl, targets, status="optimal", solver_status="riccati solved",
                       violations=list(r.violations), notes=list(r.notes), effort=dict(r.effort), details=r)
