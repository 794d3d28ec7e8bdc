"""Pole placement to the nearest point of each mode's target region (python-control).

For every named open-loop mode that has a target:

1. **controllability** - the PBH test on each root ``lambda``: the smallest singular value of
   ``[A - lambda I, B]`` relative to ``||[A, B]||_2``, on the balanced pair (a diagonal change of
   state units, ``scipy.linalg.matrix_balance``). Below ``pbh_tol`` the root is
   uncontrollable (it cannot be moved; the mode is kept and, if it violates its target, reported),
   below ``weak_tol`` weakly controllable (moved, with a warning that the gain will be large).
   The modal measure ``|l^H B| / (||l|| ||B||)`` (``l`` the left eigenvector) is reported too.
2. **target roots** - if the roots are inside the region tightened by the margin they are kept
   (no feedback acts on them). Otherwise they go to the point of the region nearest to them
   (least movement, as a proxy for least gain), measured as the sum of squared root movements:

   * a two-root mode (phugoid, short period, Dutch roll, roll-spiral) may be placed as a complex
     pair ``x +/- i y`` or as two real roots ``r1 < r2``, whichever is nearer: the complex
     candidates are the exact nearest points of a region bounded by rays (damping), circles
     (natural frequency) and a vertical line (decay rate), found by enumerating projections on
     each boundary and the pairwise intersections; the real-pair option is a two-variable
     SLSQP problem. So a split short period comes back as a pair when the region asks for
     ``zeta < 1``, and stays split when the region allows it;
   * a one-root mode (roll, spiral) goes to ``min(lambda, real bound)``; a coupled roll-spiral
     oscillation with ``roll`` and ``spiral`` targets is split into two real roots.
3. **placement** - only the moved roots are placed: with the ordered real Schur form
   ``A = Q [[T11, T12], [0, T22]] Q^T`` with the kept roots in ``T11``, the feedback
   ``K = K2 Q2^T`` (``K2 = control.place(T22, Q2^T B, targets)``) leaves ``T11`` untouched, so the
   kept roots stay exactly where they are and their modes get no gain.
4. **verification** - closed-loop eigenvalues by ``numpy.linalg.eigvals(A - B K)``, matched to the
   requested poles, and :func:`fbwhq.synthesis.targets.satisfied` (stated and margin regions).
"""

from __future__ import annotations

import copy
import math
import threading
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.optimize

from ..analysis import modes_of
from .targets import (DesignTargets, EffectiveBounds, content_key as _targets_key, memo_lookup, mode_violations,
                      satisfied)

__all__ = ["PlaceResult", "place_modes", "mode_controllability", "nearest_pair", "pbh", "run"]

#: complex candidates keep a damping ratio below this (so a placed "pair" is really complex)
ZETA_COMPLEX_MAX = 0.999


@dataclass(frozen=True, eq=False)
class PlaceResult:
    """Result of :func:`place_modes`.

    Attributes
    ----------
    K : ndarray (m, n)
        State feedback ``u = -K x`` [input unit per state unit].
    poles : ndarray
        The requested closed-loop poles (kept and moved) [1/s].
    eigenvalues : ndarray
        ``numpy.linalg.eigvals(A - B K)`` [1/s].
    pole_error : float
        Largest distance between a requested pole and the nearest closed-loop eigenvalue [1/s].
    ok, violations : bool, list of str
        Targets met in the stated region (:func:`satisfied`).
    margin_ok, margin_violations
        Same in the region tightened by the margins.
    records : dict
        Per mode: open-loop roots, controllability, action and reason, target roots.
    """

    K: np.ndarray
    poles: np.ndarray
    eigenvalues: np.ndarray
    pole_error: float
    ok: bool
    violations: list
    margin_ok: bool
    margin_violations: list
    records: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    @property
    def gain_norm(self) -> float:
        return float(np.linalg.norm(self.K))


# --------------------------------------------------------------------------- controllability

def pbh(A: np.ndarray, B: np.ndarray, lam: complex) -> float:
    """PBH measure of one root: ``sigma_min([A - lam I, B]) / ||[A, B]||_2`` [-] (0: uncontrollable)."""
    n = A.shape[0]
    M = np.hstack([A - lam * np.eye(n), B.astype(complex)])
    s = np.linalg.svd(M, compute_uv=False)
    scale = max(np.linalg.norm(np.hstack([A, B]), 2), 1e-300)
    return float(s[-1] / scale)


def balance(A, B):
    """Diagonal state scaling ``T`` (``scipy.linalg.matrix_balance``): ``A_b = T^-1 A T``, ``B_b = T^-1 B``."""
    Ab, (sc, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return Ab, B / sc[:, None], sc


def mode_controllability(A, B, states, *, pbh_tol: float = 1e-8, weak_tol: float = 1e-3) -> dict:
    """PBH controllability of each named open-loop mode.

    The PBH measure is computed on the balanced pair (``scipy.linalg.matrix_balance``: a diagonal
    change of state units), so that m/s and rad do not decide it; the modal measure uses the left
    eigenvectors of the balanced matrix too.

    Returns mode name -> ``{"pbh": min over the mode's roots, "modal": min |l^H B|/(|l||B|),
    "status": "controllable" | "weak" | "uncontrollable"}``.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    modes = modes_of(A, states)
    A, B, _ = balance(A, B)
    w, vl = scipy.linalg.eig(A, left=True, right=False)
    nb = max(np.linalg.norm(B, 2), 1e-300)
    out = {}
    for name, m in modes.items():
        p = min(pbh(A, B, z) for z in m.eigenvalues)
        modal = []
        for z in m.eigenvalues:
            i = int(np.argmin(np.abs(w - z)))
            l = vl[:, i]
            modal.append(float(np.linalg.norm(l.conj() @ B) / (np.linalg.norm(l) * nb)))
        status = "uncontrollable" if p < pbh_tol else ("weak" if p < weak_tol else "controllable")
        out[name] = {"pbh": p, "modal": min(modal), "status": status}
    return out


# --------------------------------------------------------------------------- nearest points

def _complex_constraints(b: EffectiveBounds):
    """Constraint functions g(x, y) <= 0 of the region for a complex pair x +/- i y (y > 0)."""
    g = []
    zm = b.zeta_min
    if zm is not None and zm > 0:
        g.append(("zeta_min", lambda x, y, c=zm: c * math.hypot(x, y) + x))
    elif zm is not None:
        g.append(("zeta_min", lambda x, y: x))
    zM = min(b.zeta_max if b.zeta_max is not None else 1.0, ZETA_COMPLEX_MAX)
    g.append(("zeta_max" if b.zeta_max is not None and b.zeta_max < ZETA_COMPLEX_MAX else "complex",
              lambda x, y, c=zM: -x - c * math.hypot(x, y)))
    if b.omega_n_min is not None:
        g.append(("omega_n_min", lambda x, y, c=b.omega_n_min: c - math.hypot(x, y)))
    if b.omega_n_max is not None:
        g.append(("omega_n_max", lambda x, y, c=b.omega_n_max: math.hypot(x, y) - c))
    d = b.decay_min
    if d is not None:
        g.append(("decay", lambda x, y, c=d: x + c))
    return g


def _nearest_complex(c: complex, b: EffectiveBounds):
    """Nearest point x + i y (y > 0) to ``c`` of the complex-pair region, or None if empty."""
    x0, y0 = float(c.real), abs(float(c.imag))
    rays, circles, lines = [], [], []
    if b.zeta_min is not None:
        rays.append(min(b.zeta_min, 1.0))
    zM = min(b.zeta_max if b.zeta_max is not None else 1.0, ZETA_COMPLEX_MAX)
    rays.append(zM)
    for r in (b.omega_n_min, b.omega_n_max):
        if r is not None and r > 0:
            circles.append(r)
    if b.decay_min is not None:
        lines.append(b.decay_min)
    dirs = [np.array([-z, math.sqrt(max(1 - z * z, 0.0))]) for z in rays]
    pt = np.array([x0, y0])
    cands = [pt]
    for u in dirs:
        cands.append(max(pt @ u, 0.0) * u)
        for r in circles:
            cands.append(r * u)
        for d in lines:
            if u[0] < 0:
                cands.append((d / -u[0]) * u)
    for r in circles:
        nrm = np.linalg.norm(pt)
        cands.append(r * pt / nrm if nrm > 0 else np.array([-r * 0.7071, r * 0.7071]))
        for d in lines:
            if r > abs(d):
                cands.append(np.array([-d, math.sqrt(r * r - d * d)]))
    for d in lines:
        cands.append(np.array([-d, y0]))
    g = _complex_constraints(b)
    best = None
    for p in cands:
        x, y = float(p[0]), float(p[1])
        if y <= 1e-9 * max(1.0, abs(x)):
            continue
        scale = max(1.0, math.hypot(x, y))
        if all(fn(x, y) <= 1e-10 * scale for _, fn in g):
            dist = (x - x0) ** 2 + (y - y0) ** 2
            if best is None or dist < best[0] - 1e-15:
                best = (dist, complex(x, y))
    if best is None:
        return None
    z = best[1]
    active = [k for k, fn in g if abs(fn(z.real, z.imag)) <= 1e-8 * max(1.0, abs(z))]
    return z, active


def _real_pair_ok(r1, r2, b: EffectiveBounds, tol=1e-9):
    return not mode_violations("pair", [r1, r2], b, tol)


def _nearest_real_pair(lams, b: EffectiveBounds):
    """Nearest two real roots (r1 < r2) inside the region to the roots ``lams`` (SLSQP), or None."""
    lams = np.asarray(lams, complex)
    if abs(lams[0].imag) > 0:
        x, y = float(lams[0].real), abs(float(lams[0].imag))

        def cost(r):
            return (r[0] - x) ** 2 + (r[1] - x) ** 2 + 2 * y * y
        start0 = [x - y, x + y]
    else:
        l1, l2 = sorted(float(z.real) for z in lams)

        def cost(r):
            return (r[0] - l1) ** 2 + (r[1] - l2) ** 2
        start0 = [l1, l2]
    d = b.decay_min
    need_neg = any(v is not None for v in (b.zeta_min, b.zeta_max, b.omega_n_min, b.omega_n_max))
    top = -d if d is not None else (0.0 if need_neg else None)
    scale = max(1e-3, float(np.max(np.abs(lams))))
    sep = 1e-3 * scale
    cons = [{"type": "ineq", "fun": lambda r: r[1] - r[0] - sep}]
    if top is not None:
        cons.append({"type": "ineq", "fun": lambda r: (top - sep * (0 if d is not None else 1)) - r[1]})
    if need_neg:
        if b.omega_n_min is not None:
            cons.append({"type": "ineq", "fun": lambda r: r[0] * r[1] - b.omega_n_min ** 2})
        if b.omega_n_max is not None:
            cons.append({"type": "ineq", "fun": lambda r: b.omega_n_max ** 2 - r[0] * r[1]})
        if b.zeta_max is not None:
            cons.append({"type": "ineq", "fun": lambda r: 2 * b.zeta_max * math.sqrt(max(r[0] * r[1], 0.0)) + r[0] + r[1]})
        if b.zeta_min is not None and b.zeta_min > 1:
            cons.append({"type": "ineq", "fun": lambda r: -(r[0] + r[1]) - 2 * b.zeta_min * math.sqrt(max(r[0] * r[1], 0.0))})
    starts = [start0]
    if top is not None:
        base = min(top, start0[1]) - sep
        starts += [[base - 2 * sep, base], [min(start0[0], base - 2 * sep), base]]
    wn = b.omega_n_min or b.omega_n_max
    if wn:
        starts.append([-1.5 * wn, -wn / 1.5])
    best = None
    for s in starts:
        res = scipy.optimize.minimize(cost, np.array(s, float), method="SLSQP", constraints=cons,
                                      options={"ftol": 1e-14, "maxiter": 300})
        r1, r2 = sorted(res.x)
        if r2 - r1 >= 0.5 * sep and _real_pair_ok(r1, r2, b):
            c = cost([r1, r2])
            if best is None or c < best[0]:
                best = (c, (r1, r2))
    return None if best is None else best[1]


def nearest_pair(lams, b: EffectiveBounds) -> dict:
    """Target roots for a two-root mode: complex pair or two reals, whichever moves the roots least.

    Returns ``{"roots": [...], "form": "complex" | "real", "cost": sum |dlambda|^2, "active": [...]}``
    or ``{"roots": None, ...}`` when the region is empty.

    For an oscillatory pair ``x +/- i y`` every real pair costs at least ``2 y^2`` (its cost is
    ``(r1 - x)^2 + (r2 - x)^2 + 2 y^2``, and in floating point a sum of non-negative terms added to
    ``2 y^2`` is not below it: rounding is monotone). So when the complex candidate costs no more than
    ``2 y^2`` it is the answer (the choice below takes the first of equal costs, the complex one) and the
    real-pair SLSQP search (:func:`_nearest_real_pair`, about 4 SLSQP runs) is not made: the same answer
    to the bit. :func:`_nearest_pair_reference` always makes both (tests/test_place_speed.py).
    """
    return _nearest_pair(lams, b, skip=True)


def _nearest_pair_reference(lams, b: EffectiveBounds) -> dict:
    """:func:`nearest_pair` with both candidates always computed (the path before the ``2 y^2`` bound)."""
    return _nearest_pair(lams, b, skip=False)


def _nearest_pair(lams, b: EffectiveBounds, *, skip: bool) -> dict:
    lams = np.asarray(lams, complex)
    oscill = abs(lams[0].imag) > 1e-12 * max(1.0, abs(lams[0]))
    if oscill:
        c = complex(lams[0].real, abs(lams[0].imag))
        offset = 0.0
    else:
        l1, l2 = sorted(float(z.real) for z in lams)
        c = complex(0.5 * (l1 + l2), 0.0)
        offset = 0.5 * (l2 - l1) ** 2
    options = []
    zc = _nearest_complex(c, b)
    if zc is not None:
        z, active = zc
        options.append({"roots": [z, z.conjugate()], "form": "complex",
                        "cost": 2 * abs(z - c) ** 2 + offset, "active": active})
    if skip and oscill and options and options[0]["cost"] <= 2 * c.imag ** 2:
        rr = None  # no real pair can cost less (see nearest_pair)
    else:
        rr = _nearest_real_pair(lams, b)
    if rr is not None:
        r1, r2 = rr
        if oscill:
            cost = (r1 - c.real) ** 2 + (r2 - c.real) ** 2 + 2 * c.imag ** 2
        else:
            cost = (r1 - l1) ** 2 + (r2 - l2) ** 2
        options.append({"roots": [complex(r1), complex(r2)], "form": "real", "cost": float(cost), "active": []})
    if not options:
        return {"roots": None, "form": None, "cost": math.inf, "active": []}
    return min(options, key=lambda o: o["cost"])


# --------------------------------------------------------------------------- placement

def _partial_place(A, B, keep, moved_targets):
    """K placing ``moved_targets`` and leaving the eigenvalues ``keep`` of A untouched."""
    n = A.shape[0]
    keep = np.asarray(keep, complex)
    k = len(keep)
    if k == n:
        return np.zeros((B.shape[1], n))
    if k == 0:
        return _place_reduced(A, B, moved_targets)
    w = np.linalg.eigvals(A)
    # the eigenvalues of A that are kept: nearest match for each requested keep value
    kept_idx = set()
    for z in keep:
        d = np.abs(w - z)
        d[list(kept_idx)] = np.inf
        kept_idx.add(int(np.argmin(d)))
    kept_vals = w[sorted(kept_idx)]

    def is_kept(re, im):
        z = complex(re, im)
        dk = np.min(np.abs(kept_vals - z))
        others = np.delete(w, sorted(kept_idx))
        do = np.min(np.abs(others - z)) if others.size else np.inf
        return bool(dk < do)

    T, Q, sdim = scipy.linalg.schur(A, output="real", sort=is_kept)
    if sdim != k:
        raise RuntimeError(f"ordered Schur form kept {sdim} roots, expected {k} (kept and moved roots too close)")
    Q2 = Q[:, k:]
    T22 = T[k:, k:]
    B2 = Q2.T @ B
    return _place_reduced(T22, B2, moved_targets) @ Q2.T


def _place_reduced(A, B, poles, rtol: float = 1e-8):
    """control.place on the numerically significant input directions of B only.

    An input that (nearly) does not act on the subsystem (``B`` column ~1e-12 of the others) would
    otherwise get a huge gain from the robust (YT) algorithm; its singular direction is dropped.
    """
    import control  # noqa: PLC0415

    U, s, Vt = np.linalg.svd(B, full_matrices=False)
    r = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0
    if r == 0:
        raise RuntimeError("no input acts on the modes to be moved")
    Br = U[:, :r] * s[:r]
    Kr = np.asarray(control.place(A, Br, poles), float)
    return Vt[:r].T @ Kr


def _match_error(poles, eigs):
    eigs = list(np.asarray(eigs, complex))
    err = 0.0
    for p in sorted(np.asarray(poles, complex), key=lambda z: (z.real, z.imag)):
        d = [abs(p - e) for e in eigs]
        j = int(np.argmin(d))
        err = max(err, d[j])
        eigs.pop(j)
    return err


# place_modes answers by the exact content of their inputs. The design runs place_modes twice on the same
# airframe and targets (the structured method's start gain, then the place method itself): the same inputs
# give the same deterministic computation, so a hit returns a deep copy of the stored answer (the same
# bits); a miss (any byte different) computes it. Bounded (least recently used); the bookkeeping, not the
# computation, under one lock. _place_modes is the computation (the reference the tests compare with).
_PLACE_CACHE: dict = {}
_PLACE_LOCK = threading.Lock()
PLACE_CACHE_SIZE = 32


def place_modes(A, B, states, targets: DesignTargets, *, pbh_tol: float = 1e-8,
                weak_tol: float = 1e-3) -> PlaceResult:
    """State feedback moving each mode to the nearest point of its target region.

    Parameters
    ----------
    A : ndarray (n, n) or LinearModel
        Open-loop state matrix over ``states`` (canonical order) [1/s]; a LinearModel gives A and
        states (then ``states`` may be None).
    B : ndarray (n, m)
        Input matrix [state unit / s / input unit].
    states : sequence of str
    targets : DesignTargets
    pbh_tol, weak_tol : float
        Relative PBH thresholds for "uncontrollable" and "weakly controllable" [-].

    Returns
    -------
    PlaceResult
        Never raises for an unreachable target: the record of the mode says why.

    Notes
    -----
    Answers are kept by the exact content of the inputs (``A``, ``B`` bytes, states, every field of the
    targets, the tolerances; 32 entries, least recently used first out): a repeated call returns a deep
    copy of the stored answer. The computation is :func:`_place_modes`.
    """
    if hasattr(A, "A") and hasattr(A, "states"):
        states = A.states if states is None else states
        A = A.A
    A = np.asarray(A, float)
    n = A.shape[0]
    B = np.asarray(B, float).reshape(n, -1)
    states = list(states)
    key = (A.shape, A.tobytes(), B.shape, B.tobytes(), tuple(states), _targets_key(targets), float(pbh_tol),
           float(weak_tol))
    r = memo_lookup(_PLACE_CACHE, _PLACE_LOCK, key, PLACE_CACHE_SIZE,
                    lambda: _place_modes(A, B, states, targets, pbh_tol=pbh_tol, weak_tol=weak_tol))
    return copy.deepcopy(r)


def _place_modes(A, B, states, targets: DesignTargets, *, pbh_tol: float = 1e-8, weak_tol: float = 1e-3,
                 nearest=None) -> PlaceResult:
    """:func:`place_modes` computed (no memo); ``nearest`` the two-root target function (default
    :func:`nearest_pair`; the tests pass :func:`_nearest_pair_reference`)."""
    nearest = nearest_pair if nearest is None else nearest
    A = np.asarray(A, float)
    n = A.shape[0]
    B = np.asarray(B, float).reshape(n, -1)
    states = list(states)
    modes = modes_of(A, states)
    ctrb = mode_controllability(A, B, states, pbh_tol=pbh_tol, weak_tol=weak_tol)
    records: dict[str, dict] = {}
    notes: list[str] = []
    keep: list[complex] = []
    moved: list[complex] = []

    # roll and spiral targets with a coupled roll-spiral oscillation open loop: split it
    pseudo = {}
    if "roll_spiral" in modes and ("roll" in targets.modes or "spiral" in targets.modes) \
            and "roll_spiral" not in targets.modes:
        pseudo["roll_spiral"] = "split"

    for name, m in modes.items():
        lam = np.asarray(m.eigenvalues, complex)
        rec = {"open_loop": [complex(z) for z in lam], "controllability": ctrb[name]}
        b = targets.effective(name, True)
        if name in pseudo:
            rec, targets_roots = _split_roll_spiral(lam, targets, rec)
        elif b is None:
            rec.update(action="kept", reason="no target for this mode")
            targets_roots = None
        elif not mode_violations(name, lam, b):
            rec.update(action="kept", reason="already inside the target region with margin")
            targets_roots = None
        elif len(lam) == 1:
            ub = b.decay_min
            if ub is None:
                rec.update(action="kept", reason="one-root mode: only real bounds apply and none is given")
                targets_roots = None
            else:
                targets_roots = [complex(min(lam[0].real, -ub))]
                rec.update(action="moved", reason=f"real root to the bound Re = {-ub:.4g} 1/s (nearest point)",
                           form="real")
        else:
            sol = nearest(lam, b)
            if sol["roots"] is None:
                rec.update(action="kept", reason="target region (with margin) is empty", unreachable=True)
                targets_roots = None
            else:
                targets_roots = sol["roots"]
                rec.update(action="moved", form=sol["form"], movement=math.sqrt(sol["cost"]),
                           active=sol["active"],
                           reason=f"nearest point of the region as a {sol['form']} "
                                  f"{'pair' if sol['form'] == 'complex' else 'root pair'}"
                                  + (f" on the boundary {', '.join(sol['active'])}" if sol["active"] else ""))
        if targets_roots is not None and ctrb[name]["status"] == "uncontrollable":
            rec.update(action="kept", reason="uncontrollable (PBH): cannot be moved", unreachable=True,
                       wanted=[complex(z) for z in targets_roots])
            targets_roots = None
            notes.append(f"{name}: uncontrollable (PBH {ctrb[name]['pbh']:.2e} < {pbh_tol:g}); target not reachable")
        elif targets_roots is not None and ctrb[name]["status"] == "weak":
            notes.append(f"{name}: weakly controllable (PBH {ctrb[name]['pbh']:.2e}); expect a large gain")
        if targets_roots is None:
            keep.extend(lam)
            rec["target"] = [complex(z) for z in lam]
        else:
            moved.extend(targets_roots)
            rec["target"] = [complex(z) for z in targets_roots]
        records[name] = rec

    if moved:
        Ab, Bb, sc = balance(A, B)  # place in balanced coordinates x = T x_b: K = K_b T^-1
        K = _partial_place(Ab, Bb, keep, np.array(moved, complex)) / sc[None, :]
    else:
        K = np.zeros((B.shape[1], n))
    eigs = np.linalg.eigvals(A - B @ K)
    poles = np.array(keep + moved, complex)
    err = _match_error(poles, eigs)
    ok, viol = satisfied(A - B @ K, states, targets)
    mok, mviol = satisfied(A - B @ K, states, targets, use_margin=True, tol=1e-6)
    if err > 1e-6 * max(1.0, float(np.max(np.abs(poles)))):
        notes.append(f"placement error {err:.3g} 1/s between requested and numpy closed-loop eigenvalues")
    return PlaceResult(K=K, poles=poles, eigenvalues=eigs, pole_error=float(err), ok=ok, violations=viol,
                       margin_ok=mok, margin_violations=mviol, records=records, notes=notes)


def _split_roll_spiral(lam, targets: DesignTargets, rec):
    """Two real roots for a roll-spiral oscillation when the targets name roll and spiral."""
    x = float(lam[0].real)
    br, bs = targets.effective("roll", True), targets.effective("spiral", True)
    ur = -br.decay_min if br is not None and br.decay_min is not None else x
    us = -bs.decay_min if bs is not None and bs.decay_min is not None else x
    rr, rs = min(x, ur), min(x, us)
    if rr >= rs:  # the roll root must be the faster one
        rr = rs - max(0.05 * abs(rs), 1e-2)
    rec.update(action="moved", form="real", reason="coupled roll-spiral oscillation split into a roll and a "
               "spiral root, each at the nearest real point of its region")
    return rec, [complex(rr), complex(rs)]


def run(plant, targets: DesignTargets, limits: dict | None = None, **options):
    """Registry entry ``place``: :func:`place_modes` on one LinearModel; returns a
    :class:`fbwhq.synthesis.contract.SynthesisResult` (status "feasible": placement has no optimum)."""
    from .contract import result_from, state_feedback  # noqa: PLC0415

    r = place_modes(plant.A, plant.B, list(plant.states), targets, **options)
    ctl = state_feedback(r.K, plant.states, plant.inputs)
    return result_from("place", plant, ctl, targets, status="feasible", solver_status="placed",
                       violations=list(r.violations), notes=list(r.notes),
                       effort={"K_fro": float(np.linalg.norm(r.K)), "pole_error": float(r.pole_error)}, details=r)
