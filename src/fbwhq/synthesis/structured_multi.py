"""One structured SAS gain vector for several models (c.g. range, mass range): multi-point SQP.

The architecture, the affine closed loop ``A_cl,i(k) = A0,i + sum_j k_j E_j,i`` per model, the
smooth invariant-subspace constraints and the SQP machinery (elastic QP with IPOPT, l1 merit,
second-order correction, BFGS, trust region, restoration) are those of
:mod:`fbwhq.synthesis.structured`, imported from it (``_Loop``, ``_constraints``, ``_merit``,
``_sqp``, ``project_gains``). What changes: the constraints of every model are stacked (names
prefixed ``m<i>:``) against one gain vector, so the answer places every model's modes in its
target region at once. The sensors measure ``alpha = w / V_i`` and ``beta = v / V_i`` with each
model's own speed (one architecture, ``speed`` set per model).

Starts: zero gains, the least-squares projections of each model's LQR gain (and of their mean) on
the architecture, optionally given per-point structured gains; each with the two SQP variants of
``structured_design``; the least-effort answer meeting every model's targets is kept.
Re-verification: ``numpy.linalg.eigvals`` and :func:`satisfied` of every model's augmented loop.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from .structured import (_controller_of, _Loop, _LoopConstraints, _sqp, _start_evaluations, _start_gain, _start_path,
                         default_architecture, project_gains)
from .targets import closed_loop_modes, satisfied

__all__ = ["MultiStructuredResult", "structured_multi_design", "run"]


@dataclass(frozen=True, eq=False)
class MultiStructuredResult:
    """Result of :func:`structured_multi_design`.

    gains : name -> value (one set for all models); architecture : the Architecture (speed of model 0)
    A_cl, state_names, eigenvalues, modes : per model (lists)
    ok : every model meets its targets (stated region); ok_per_model, violations per model
    margin_ok : every model meets its targets with the margin
    effort : {"J": sum (k/s)^2, "sum_sq": sum k^2}; status, iterations, start, starts as in structured_design
    """

    gains: dict
    architecture: object
    A_cl: list
    state_names: list
    eigenvalues: list
    modes: list
    ok: bool
    ok_per_model: list
    violations: list
    margin_ok: bool
    effort: dict
    status: str
    iterations: int
    start: str
    starts: list = field(default_factory=list)
    notes: list = field(default_factory=list)


class _Multi:
    """The stacked problem: one loop per model, one gain vector. ``paths()`` gives a fresh constraint function
    for one SQP path (each model's mode names carried by continuity along it, :class:`_LoopConstraints`)."""

    def __init__(self, loops, targets):
        self.loops, self.targets = loops, targets

    def paths(self):
        return _MultiPath([_LoopConstraints(lp, tg) for lp, tg in zip(self.loops, self.targets)])

    def constraints(self, k):
        return self.paths()(k)

    def satisfied(self, k):
        res = [satisfied(lp.A_cl(k), lp.names, tg) for lp, tg in zip(self.loops, self.targets)]
        return all(r[0] for r in res), res


class _MultiPath:
    """The stacked constraints of several :class:`_LoopConstraints` (names prefixed ``m<i>:``); ``fresh`` as theirs."""

    def __init__(self, parts):
        self.parts = parts

    @staticmethod
    def _stack(outs, nk):
        names, gs, Gs = [], [], []
        for i, (n, g, G) in enumerate(outs):
            names += [f"m{i}: {x}" for x in n]
            gs.append(g)
            Gs.append(G.reshape(len(g), nk))
        return names, np.concatenate(gs) if gs else np.zeros(0), np.vstack(Gs) if Gs else np.zeros((0, nk))

    def __call__(self, k):
        return self._stack([p(k) for p in self.parts], len(k))

    def fresh(self, k):
        return self._stack([p.fresh(k) for p in self.parts], len(k))

    def clone(self):
        return _MultiPath([p.clone() for p in self.parts])


def structured_multi_design(models, targets, *, states=None, inputs=None, speeds=None, architecture=None,
                            actuator_bandwidth: float = 20.0, washout_tau: float = 1.0,
                            input_max: float = math.radians(20), signal_max: dict | None = None,
                            initial: dict | None = None, lqr_starts: bool = True, rho: float = 100.0,
                            max_iter: int = 60, trust: float = 1.0, tol: float = 1e-5,
                            variants=((True, True), (False, False)), all_starts: bool = True) -> MultiStructuredResult:
    """Least-effort structured SAS gains meeting the targets of every model at once.

    Parameters
    ----------
    models : list of LinearModel, or of (A, B)
        Airframes over the same canonical states and inputs.
    targets : DesignTargets or list of DesignTargets (one per model)
    states, inputs, speeds :
        Needed for (A, B) pairs; taken from LinearModels otherwise [speeds m/s].
    architecture : Architecture, optional
        Default: :func:`default_architecture` of model 0.
    initial : dict name -> gain vector (architecture order) or {name: value}, optional
        Extra starts (e.g. per-point structured answers).
    lqr_starts : bool
        Also start from the projections of each model's LQR gain and of their mean.
    Other parameters as in :func:`fbwhq.synthesis.structured.structured_design`.
    """
    mats, spd = [], []
    for i, m in enumerate(models):
        if hasattr(m, "A") and hasattr(m, "states"):
            mats.append((np.asarray(m.A, float), np.asarray(m.B, float)))
            states = list(m.states) if states is None else states
            inputs = list(m.inputs) if inputs is None else inputs
            spd.append(float(m.condition.speed))
        else:
            mats.append((np.asarray(m[0], float), np.asarray(m[1], float)))
            spd.append(float(speeds[i]))
    states, inputs = list(states), list(inputs)
    tlist = list(targets) if isinstance(targets, (list, tuple)) else [targets] * len(mats)
    if len(tlist) != len(mats):
        raise ValueError("structured_multi_design: one DesignTargets per model")
    arch = architecture or default_architecture(mats[0][1], states, inputs, spd[0],
                                                actuator_bandwidth=actuator_bandwidth, washout_tau=washout_tau)
    loops = [_Loop(A, B, states, inputs, dataclasses.replace(arch, speed=V)) for (A, B), V in zip(mats, spd)]
    prob = _Multi(loops, tlist)
    d = math.radians
    smax = {"q": d(5), "alpha": d(5), "nz": 0.2, "theta": d(5), "beta": d(5), "r": d(5), "r_washout": d(5),
            "p": d(10), "phi": d(10), "u": 5.0}
    smax.update(signal_max or {})
    s = np.array([input_max / smax[sig] for _, sig, _ in arch.gains])
    notes = []
    starts = {"zero": np.zeros(len(arch.gains))}
    if lqr_starts:
        Ks = []
        for i, ((A, B), tg) in enumerate(zip(mats, tlist)):
            try:
                K = _start_gain("lqr", A, B, states, tg, inputs, spd[i])  # = lqr_design(..., demand=False).K
                Ks.append(K)
                starts[f"lqr m{i}"] = project_gains(loops[i], K, inputs)
            except Exception as err:  # noqa: BLE001
                notes.append(f"lqr start m{i} unavailable: {err}")
        if len(Ks) > 1:
            starts["lqr mean"] = project_gains(loops[0], np.mean(Ks, axis=0), inputs)
    for key, v in (initial or {}).items():
        starts[key] = np.array([v[n] for n in arch.names], float) if isinstance(v, dict) else np.asarray(v, float)
    ranked, evaluated = _start_evaluations(prob.paths, starts, s, rho)
    best, tried = None, []
    for _, key in ranked:
        for soc, bfgs in variants:
            path, first = _start_path(evaluated, key, prob.paths)
            k, status, it, _, viol = _sqp(path, starts[key], s, rho=rho, max_iter=max_iter, tr0=trust, tol=tol,
                                       soc=soc, bfgs=bfgs, first=first)
            label = f"{key} ({'SOC' if soc else 'no SOC'}, {'BFGS' if bfgs else 'exact-J Hessian'})"
            ok, per_run = prob.satisfied(k)
            J = float(np.sum((k / s) ** 2))
            cand = (not ok, J, label, k, status, it, per_run)
            if best is None or cand[:2] < best[:2]:
                best = cand
            tried.append({"start": label, "ok": ok, "J": J, "status": status, "iterations": it})
            if ok and not all_starts:
                break
        if best is not None and not best[0] and not all_starts:
            break
    _, J, label, k, status, it, per = best  # per: prob.satisfied(k) as computed for this k in its run
    ok = all(r[0] for r in per)
    mok = all(satisfied(lp.A_cl(k), lp.names, tg, use_margin=True, tol=1e-6)[0] for lp, tg in zip(loops, tlist))
    A_cls = [lp.A_cl(k) for lp in loops]
    return MultiStructuredResult(
        gains={n: float(x) for n, x in zip(arch.names, k)}, architecture=arch, A_cl=A_cls,
        state_names=[list(lp.names) for lp in loops], eigenvalues=[np.linalg.eigvals(A) for A in A_cls],
        modes=[closed_loop_modes(A, lp.names) for A, lp in zip(A_cls, loops)], ok=ok,
        ok_per_model=[r[0] for r in per], violations=[r[1] for r in per], margin_ok=mok,
        effort={"J": J, "sum_sq": float(np.sum(k ** 2))}, status=status, iterations=it, start=label,
        starts=tried, notes=notes)


def run(plant, targets, limits: dict | None = None, **options):
    """Registry entry ``structured_multi``: :func:`structured_multi_design` on a list of LinearModels
    (one DesignTargets each, or one for all); actuator bandwidth and effort scale from the first
    model's input limits. Returns a :class:`fbwhq.synthesis.contract.SynthesisResult` with one closed
    loop per model (the controller is the one of model 0; :func:`close_loop` rebuilds it per model)."""
    from .contract import DEFAULT_BANDWIDTH, DEFAULT_DEFLECTION, input_limits, result_from  # noqa: PLC0415

    plants = list(plant) if isinstance(plant, (list, tuple)) else [plant]
    tlist = list(targets) if isinstance(targets, (list, tuple)) else [targets] * len(plants)
    limits = input_limits(plants[0]) if limits is None else limits
    options.setdefault("actuator_bandwidth", limits.get("bandwidth") or DEFAULT_BANDWIDTH)
    options.setdefault("input_max", min(limits.get("deflection_by_input", {}).values(), default=DEFAULT_DEFLECTION))
    r = structured_multi_design(plants, tlist, **options)
    p0 = plants[0]
    loop = _Loop(np.asarray(p0.A, float), np.asarray(p0.B, float), list(p0.states), list(p0.inputs),
                 dataclasses.replace(r.architecture, speed=float(p0.condition.speed)))
    ctl = _controller_of(loop, [r.gains[n] for n in r.architecture.names], r.gains)
    status = {"converged": "optimal"}.get(r.status, "feasible") if r.ok else "failed"
    viol = [f"model {i}: {v}" for i, vs in enumerate(r.violations) for v in vs]
    return result_from("structured_multi", plants, ctl, tlist, status=status, solver_status=r.status,
                       violations=viol, notes=list(r.notes), effort=dict(r.effort), details=r)
