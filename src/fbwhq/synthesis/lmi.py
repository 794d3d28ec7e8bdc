"""Minimum-gain state feedback placing all closed-loop eigenvalues in an LMI region (cvxpy + Clarabel).

LMI regions (Chilali & Gahinet 1996, "H-infinity design with pole placement constraints: an LMI
approach", IEEE TAC 41(3)): a region ``D = {lambda : L + lambda M + conj(lambda) M^T < 0}`` holds
every eigenvalue of ``A_cl`` iff there is ``P > 0`` with ``L (x) P + M (x) (A_cl P) + M^T (x) (A_cl P)^T < 0``.
With ``A_cl = A - B K`` and the change of variables ``Y = K P`` each such condition is linear in
``(P, Y)``; with ``W = A P - B Y``:

* vertical strip ``Re(lambda) < -alpha``:        ``W + W^T + 2 alpha P < 0``;
* (optional) ``Re(lambda) > -beta``:             ``-W - W^T - 2 beta P < 0``;
* disk ``|lambda| < r`` (centre 0):               ``[[-r P, W], [W^T, -r P]] < 0``;
* damping cone ``zeta > zeta_min = cos(theta)``: ``[[sin(theta)(W + W^T), cos(theta)(W - W^T)],
  [cos(theta)(W^T - W), sin(theta)(W + W^T)]] < 0``.

Strict inequalities are imposed as ``<= -eps I``. Gain norm: ``[[mu I, Y], [Y^T, P]] >= 0`` and
``P >= I`` give ``K^T K = P^-1 Y^T Y P^-1 <= mu P^-1 <= mu I``, so ``||K||_2 <= sqrt(mu)``; the
program minimises ``mu`` (a bound on the spectral norm of K in the scaled coordinates below; it is
not the Frobenius norm). A second, centring step keeps ``mu <= (1 + centre) mu*`` and maximises the
margin ``t`` of the region LMIs (``<= -t I``): the minimum-``mu`` answer puts eigenvalues on the
boundary of the region, where the LMIs are singular and the interior-point solver ends
"inaccurate"; 10 % more gain bound buys a strictly interior, well-conditioned answer. The states are scaled first (``x = T x_s``, default the balancing of the
first model, ``scipy.linalg.matrix_balance``) and the inputs by ``input_scale``, so that the bound
does not mix m/s and rad; ``K = S_u K_s T^-1``.

**Multi-model**: one ``(P, Y)`` for every ``(A_i, B_i)`` of a list - a common Lyapunov matrix, a
sufficient (conservative) condition for one K to place all models in the region.

Solver statuses are mapped to ``optimal``, ``optimal_inaccurate`` (a warning), ``infeasible``
(cvxpy's ``infeasible`` and ``infeasible_inaccurate``; the message names the region asked for and
whether the region itself is empty) and ``error`` (everything else, and solver exceptions).
The answer is ALWAYS re-verified: ``numpy.linalg.eigvals(A_i - B_i K)`` of every model checked
against the region; ``verified`` is False (with a warning) if any eigenvalue is outside.

cvxpy is imported inside the functions only.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ._solvers import clarabel_cvxpy_options
from .targets import DesignTargets, satisfied

__all__ = ["LMIRegion", "LMIResult", "lmi_design", "regions_from_targets", "in_region", "combined_region", "run"]


@dataclass(frozen=True)
class LMIRegion:
    """Intersection of LMI regions for all closed-loop eigenvalues (None = not used).

    alpha : minimum decay rate, ``Re(lambda) <= -alpha`` [1/s]
    beta : maximum decay rate, ``Re(lambda) >= -beta`` [1/s]
    zeta_min : damping cone, ``-Re(lambda) >= zeta_min |lambda|`` [-]
    radius : disk ``|lambda| <= radius`` about the origin (largest frequency actuators allow) [rad/s]
    """

    alpha: float | None = None
    beta: float | None = None
    zeta_min: float | None = None
    radius: float | None = None

    def describe(self) -> str:
        parts = []
        if self.alpha is not None:
            parts.append(f"Re(lambda) <= {-self.alpha:.4g}")
        if self.beta is not None:
            parts.append(f"Re(lambda) >= {-self.beta:.4g}")
        if self.zeta_min is not None:
            parts.append(f"zeta >= {self.zeta_min:.4g}")
        if self.radius is not None:
            parts.append(f"|lambda| <= {self.radius:.4g}")
        return "{" + ", ".join(parts) + "}" if parts else "{whole plane}"

    def empty_reason(self) -> str | None:
        """Why the region has no point at all, or None."""
        a = self.alpha or 0.0
        if self.beta is not None and self.beta <= a:
            return f"beta {self.beta:.4g} <= alpha {a:.4g}"
        if self.radius is not None and self.radius <= a:
            return f"disk radius {self.radius:.4g} <= alpha {a:.4g}: the strip lies outside the disk"
        if self.zeta_min is not None and self.zeta_min > 1:
            return f"zeta_min {self.zeta_min:.4g} > 1"
        return None

    def to_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if v is not None}


def in_region(eigs, region: LMIRegion, rtol: float = 1e-7) -> list[str]:
    """Eigenvalues outside the region (empty list: all inside), with a relative tolerance."""
    out = []
    for z in np.asarray(eigs, complex):
        t = rtol * max(1.0, abs(z))
        if region.alpha is not None and z.real > -region.alpha + t:
            out.append(f"{z:.4g}: Re > {-region.alpha:.4g}")
        if region.beta is not None and z.real < -region.beta - t:
            out.append(f"{z:.4g}: Re < {-region.beta:.4g}")
        if region.radius is not None and abs(z) > region.radius + t:
            out.append(f"{z:.4g}: |lambda| > {region.radius:.4g}")
        if region.zeta_min is not None and -z.real < region.zeta_min * abs(z) - t:
            out.append(f"{z:.4g}: zeta {(-z.real / abs(z) if abs(z) else 1):.4g} < {region.zeta_min:.4g}")
    return out


def regions_from_targets(targets: DesignTargets, radius_max: float | None = None) -> tuple[LMIRegion, list[str]]:
    """A convex region whose every point meets every mode's target (with margins) - conservative.

    One region holds all eigenvalues, so each bound is the tightest over the modes:
    ``alpha = max(zeta_omega_min, -real_max, omega_n_min)`` (``|lambda| >= -Re(lambda) >= alpha``
    implies ``omega_n >= omega_n_min``), ``zeta_min`` the largest one, the radius the smallest of
    ``radius_max``, every ``omega_n_max`` and, for ``zeta_max >= 1``, ``alpha (zeta_max +
    sqrt(zeta_max^2 - 1))^2`` (the widest split pair in ``[-r, -alpha]`` with ``zeta <= zeta_max``).
    A ``zeta_max < 1`` is not convex and is not represented (a note says so; it is checked after).
    Returns the region and the notes.
    """
    notes = []
    alpha, zeta, radius = 0.0, None, radius_max
    zmax = []
    for name in targets.modes:
        b = targets.effective(name, True)
        for v in (b.zeta_omega_min, None if b.real_max is None else -b.real_max, b.omega_n_min):
            if v is not None:
                alpha = max(alpha, v)
        if b.zeta_min is not None and name not in ("roll", "spiral"):
            zeta = b.zeta_min if zeta is None else max(zeta, b.zeta_min)
        if b.omega_n_max is not None:
            radius = b.omega_n_max if radius is None else min(radius, b.omega_n_max)
        if b.zeta_max is not None:
            zmax.append((name, b.zeta_max))
    for name, zm in zmax:
        if zm >= 1:
            r = alpha * (zm + math.sqrt(zm * zm - 1)) ** 2 if alpha > 0 else None
            if r is not None:
                radius = r if radius is None else min(radius, r)
        else:
            notes.append(f"{name}: zeta_max {zm:.3g} < 1 is not an LMI region; checked after the design only")
    if alpha == 0.0:
        alpha = 1e-6
    notes.append("one region for all eigenvalues: every mode is held to the tightest bound of any mode "
                 "(conservative; phugoid and spiral are made as fast as the fastest requirement)")
    return LMIRegion(alpha=alpha, zeta_min=zeta, radius=radius), notes


@dataclass(frozen=True, eq=False)
class LMIResult:
    """Result of :func:`lmi_design`.

    status : "optimal" | "optimal_inaccurate" | "infeasible" | "error"
    solver_status : the raw cvxpy status (or the exception text)
    K : ndarray (m, n) or None
    verified : every eigenvalue of every model inside the region (numpy check)
    eigenvalues : list of ndarray, one per model
    region : the LMIRegion asked for
    gain_bound : sqrt(mu), bound on ||K_s||_2 in the scaled coordinates
    targets_ok, violations : per model, when targets were given (stated region)
    """

    status: str
    solver_status: str
    K: np.ndarray | None
    verified: bool
    eigenvalues: list
    region: LMIRegion
    message: str = ""
    gain_bound: float | None = None
    K_norm: float | None = None
    outside: list = field(default_factory=list)
    targets_ok: list = field(default_factory=list)
    violations: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.status in ("optimal", "optimal_inaccurate") and self.verified and all(self.targets_ok or [True])


def _solve(prob, solver, verbose):
    """Solve, silencing cvxpy's own "may be inaccurate" warning (lmi_design warns with context)."""
    opts = clarabel_cvxpy_options(solver)   # one thread: no Rust thread pool (fork-safe)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Solution may be inaccurate")
        prob.solve(solver=solver, verbose=verbose, **opts)


def _map_status(st: str) -> str:
    if st == "optimal":
        return "optimal"
    if st == "optimal_inaccurate":
        return "optimal_inaccurate"
    if st in ("infeasible", "infeasible_inaccurate"):
        return "infeasible"
    return "error"


def lmi_design(models, region: LMIRegion | None = None, *, targets: DesignTargets | None = None,
               states=None, radius_max: float | None = None, state_scale="balance", input_scale=None,
               eps: float = 1e-6, centre: float = 0.1, solver: str = "CLARABEL",
               allow_roll_spiral: bool = False, verbose: bool = False) -> LMIResult:
    """One state feedback ``u = -K x`` placing the eigenvalues of every model in an LMI region.

    Parameters
    ----------
    models : (A, B) or list of (A, B)
        Open-loop models over the same states and inputs (canonical order).
    region : LMIRegion, optional
        The region. Default: :func:`regions_from_targets` of ``targets``.
    targets : DesignTargets, optional
        Also check each closed loop against them (needs ``states``).
    allow_roll_spiral : bool
        Passed to :func:`satisfied`: the one convex region cannot keep the roll and spiral roots
        real, and the minimum-gain answer usually couples them into an oscillation.
    states : sequence of str, optional
        State names, for the target check.
    radius_max : float, optional
        Disk radius when the region is made from the targets (actuator bandwidth) [rad/s].
    state_scale : "balance", None or array (n,)
        ``x = diag(T) x_s``; "balance" scales by ``matrix_balance`` of the first A, None is no
        scaling. Best: the largest acceptable perturbations (Bryson, e.g.
        :func:`fbwhq.synthesis.lqr.default_state_max`); on case 1a this gives "optimal" where
        balancing ends "optimal_inaccurate", and a 4x smaller ``||K||_F``.
    input_scale : array (m,), optional
        ``u = diag(S_u) u_s`` (e.g. the largest acceptable deflections) [rad].
    eps : float
        Strictness of the region LMIs (``<= -eps I``) [-].
    centre : float
        Second (centring) step: with ``mu <= (1 + centre) mu*`` maximise the margin ``t`` of the
        region LMIs (``<= -t I``), so the eigenvalues sit strictly inside the region rather than on
        its boundary (better conditioned, re-verifies robustly). 0 skips it.

    Returns
    -------
    LMIResult
        Never raises for an infeasible or failed solve: ``status`` and ``message`` say what happened.
    """
    import cvxpy as cp  # noqa: PLC0415

    if isinstance(models, tuple) and len(models) == 2 and getattr(models[0], "ndim", None) == 2:
        models = [models]
    mats = [(np.asarray(A, float), np.asarray(B, float).reshape(np.shape(A)[0], -1)) for A, B in models]
    n, m = mats[0][1].shape
    notes: list[str] = []
    if region is None:
        if targets is None:
            raise ValueError("lmi_design: give a region or targets")
        region, rnotes = regions_from_targets(targets, radius_max)
        notes += rnotes
    if isinstance(state_scale, str) and state_scale == "balance":
        _, (T, _) = scipy.linalg.matrix_balance(mats[0][0], permute=False, separate=True)
    elif state_scale is None:
        T = np.ones(n)
    else:
        T = np.asarray(state_scale, float)
    Su = np.ones(m) if input_scale is None else np.asarray(input_scale, float)
    scaled = [((A * T[None, :]) / T[:, None], (B * Su[None, :]) / T[:, None]) for A, B in mats]

    asked = (f"region {region.describe()} for {len(mats)} model(s) with a common Lyapunov matrix")
    why = region.empty_reason()
    if why:
        return LMIResult(status="infeasible", solver_status="not solved: empty region", K=None, verified=False,
                         eigenvalues=[], region=region, notes=notes,
                         message=f"infeasible: the {asked} is empty ({why}); nothing was solved")

    def build(mu_cap=None):
        P = cp.Variable((n, n), symmetric=True)
        Y = cp.Variable((m, n))
        mu = cp.Variable()
        t = cp.Variable()
        I = np.eye(n)
        cons = [P >> I, cp.bmat([[mu * np.eye(m), Y], [Y.T, P]]) >> 0]
        slack = eps if mu_cap is None else t

        def neg(X, k):
            return 0.5 * (X + X.T) << -slack * np.eye(k)

        for A, B in scaled:
            W = A @ P - B @ Y
            if region.alpha is not None:
                cons.append(neg(W + W.T + 2 * region.alpha * P, n))
            if region.beta is not None:
                cons.append(neg(-W - W.T - 2 * region.beta * P, n))
            if region.radius is not None:
                cons.append(neg(cp.bmat([[-region.radius * P, W], [W.T, -region.radius * P]]), 2 * n))
            if region.zeta_min is not None:
                th = math.acos(min(max(region.zeta_min, 0.0), 1.0))
                sn, cs = math.sin(th), math.cos(th)
                cons.append(neg(cp.bmat([[sn * (W + W.T), cs * (W - W.T)], [cs * (W.T - W), sn * (W + W.T)]]), 2 * n))
        if mu_cap is None:
            prob = cp.Problem(cp.Minimize(mu), cons)
        else:
            prob = cp.Problem(cp.Maximize(t), cons + [mu <= mu_cap, t >= eps, t <= 1.0])
        return prob, P, Y, mu

    try:
        prob, P, Y, mu = build()
        _solve(prob, solver, verbose)
        raw = str(prob.status)
    except (cp.error.SolverError, ValueError, ArithmeticError) as err:
        return LMIResult(status="error", solver_status=f"exception: {err}", K=None, verified=False,
                         eigenvalues=[], region=region, message=f"solver failed on {asked}: {err}", notes=notes)
    if _map_status(raw) in ("optimal", "optimal_inaccurate") and centre > 0 and mu.value is not None:
        mu_star = float(mu.value)
        try:
            prob2, P2, Y2, mu2 = build(mu_cap=(1.0 + centre) * mu_star)
            _solve(prob2, solver, verbose)
            raw2 = str(prob2.status)
        except (cp.error.SolverError, ValueError, ArithmeticError) as err:
            raw2 = f"exception: {err}"
        if _map_status(raw2) == "optimal" or (_map_status(raw2) == "optimal_inaccurate" and raw != "optimal"):
            notes.append(f"centred: largest margin of the region LMIs with mu <= {1 + centre:g} x {mu_star:.4g} "
                         f"(status {raw2})")
            prob, P, Y, mu, raw = prob2, P2, Y2, mu2, raw2
        else:
            notes.append(f"centring step returned {raw2}; the minimum-mu answer is kept")
    status = _map_status(raw)
    if status == "infeasible":
        msg = (f"infeasible: no state feedback places every eigenvalue of every model in the {asked} "
               "(an uncontrollable mode outside it, or models too different for one Lyapunov matrix)")
        if raw != "infeasible":
            notes.append(f"solver status {raw}")
        return LMIResult(status=status, solver_status=raw, K=None, verified=False, eigenvalues=[], region=region,
                         message=msg, notes=notes)
    if status == "error" or Y.value is None or P.value is None:
        return LMIResult(status="error", solver_status=raw, K=None, verified=False, eigenvalues=[], region=region,
                         message=f"solver returned {raw} on {asked}", notes=notes)
    if status == "optimal_inaccurate":
        warnings.warn(f"lmi_design: solver status optimal_inaccurate on {asked}; the answer is re-verified",
                      RuntimeWarning, stacklevel=2)
    Ks = Y.value @ np.linalg.inv(P.value)
    K = (Su[:, None] * Ks) / T[None, :]
    eigs = [np.linalg.eigvals(A - B @ K) for A, B in mats]
    outside = [[f"model {i}: {s}" for s in in_region(e, region)] for i, e in enumerate(eigs)]
    outside = [s for o in outside for s in o]
    verified = not outside
    if not verified:
        warnings.warn(f"lmi_design: re-verification failed, {len(outside)} eigenvalue(s) outside {region.describe()}",
                      RuntimeWarning, stacklevel=2)
    tok, viol = [], []
    if targets is not None and states is not None:
        for A, B in mats:
            ok, v = satisfied(A - B @ K, states, targets, allow_roll_spiral=allow_roll_spiral)
            tok.append(ok)
            viol.append(v)
    msg = f"{status}: ||K_s||_2 <= {math.sqrt(max(mu.value, 0.0)):.4g} in the {asked}; " \
          f"numpy re-verification {'passed' if verified else 'FAILED'}"
    return LMIResult(status=status, solver_status=raw, K=K, verified=verified, eigenvalues=eigs, region=region,
                     message=msg, gain_bound=math.sqrt(max(mu.value, 0.0)), K_norm=float(np.linalg.norm(K)),
                     outside=outside, targets_ok=tok, violations=viol, notes=notes)


def combined_region(targets_list, radius_max: float | None = None) -> LMIRegion:
    """The tightest of several targets' LMI regions (:func:`regions_from_targets` of each): the
    largest decay rate and damping, the smallest disk."""
    regs = [regions_from_targets(t, radius_max)[0] for t in targets_list]
    alpha = max(r.alpha for r in regs if r.alpha is not None)
    zs = [r.zeta_min for r in regs if r.zeta_min is not None]
    rs = [r.radius for r in regs if r.radius is not None]
    return LMIRegion(alpha=alpha, zeta_min=max(zs) if zs else None, radius=min(rs) if rs else None)


_STATUS = {"optimal": "optimal", "optimal_inaccurate": "optimal_inaccurate", "infeasible": "infeasible"}


def run(plant, targets, limits: dict | None = None, *, radius_max: float | None = None, **options):
    """Registry entry ``lmi``: :func:`lmi_design` on one LinearModel (region from its targets, disk
    radius the actuator bandwidth) or on several (one gain, common Lyapunov matrix, the tightest of
    their regions: :func:`combined_region`); Bryson scaling of the first model, input scales its
    deflection limits (20 deg where none). Returns a :class:`fbwhq.synthesis.contract.SynthesisResult`
    (``verified``: every eigenvalue of every model in the region, numpy)."""
    from .contract import DEFAULT_DEFLECTION, input_limits, result_from, state_feedback  # noqa: PLC0415
    from .lqr import default_state_max  # noqa: PLC0415

    plants = list(plant) if isinstance(plant, (list, tuple)) else [plant]
    tlist = list(targets) if isinstance(targets, (list, tuple)) else [targets] * len(plants)
    p0 = plants[0]
    limits = input_limits(p0) if limits is None else limits
    bw = radius_max or limits.get("bandwidth")
    states = list(p0.states)
    smax = default_state_max(states, p0.condition.speed)
    kw = dict(state_scale=np.array([smax[s] for s in states]),
              input_scale=np.array([limits.get("deflection_by_input", {}).get(i, DEFAULT_DEFLECTION)
                                    for i in p0.inputs]))
    kw.update(options)
    if len(plants) == 1:
        r = lmi_design((p0.A, p0.B), targets=tlist[0], states=states, radius_max=bw, **kw)
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            r = lmi_design([(m.A, m.B) for m in plants], region=combined_region(tlist, bw), **kw)
    ctl = None if r.K is None else state_feedback(r.K, p0.states, p0.inputs)
    viol = [v for vs in r.violations for v in vs] + list(r.outside)
    if r.message and not r.ok:
        viol.append(r.message)
    return result_from("lmi", plants, ctl, tlist, status=_STATUS.get(r.status, "failed"),
                       solver_status=r.solver_status, verified=r.verified, violations=viol,
                       notes=list(r.notes) + [f"LMI status {r.status}"],
                       effort={"K_fro": r.K_norm, "gain_bound": r.gain_bound}, details=r)
