"""Handling-qualities criteria specifications: loading and validation.

A specification is a TOML file listing criteria (one bound on one quantity of one mode, for a
Level and a set of aircraft Classes and Flight Phase Categories), each with its source. The
format is documented in ``docs/criteria-format.md``. Bundled specifications live next to this
module and are addressed by file stem (``load_spec("mil-f-8785c")``); any other file by path.
"""

from __future__ import annotations

import math
import os
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from .._io import MAX_INPUT_BYTES, parse_toml, read_bytes_bounded
from ..core.criteria import (  # the vocabulary lives in core; this module is the loader
    Boundary,
    CAP_CONVENTIONS,
    CATEGORIES,
    CLASSES,
    FLIGHT_PHASES,
    MODES,
    QUANTITIES,
    Condition,
    Criterion,
    Increment,
    Spec,
    SpecError,
)

__all__ = [
    "SpecError",
    "Spec",
    "Criterion",
    "Increment",
    "Condition",
    "load_spec",
    "list_specs",
    "MODES",
    "QUANTITIES",
    "CLASSES",
    "CATEGORIES",
    "FLIGHT_PHASES",
    "CAP_CONVENTIONS",
    "expand_classes",
]

SCHEMA_VERSION = 1

_TOP_KEYS = {
    "schema_version", "id", "title", "document", "version", "cap_convention", "cap_bounds",
    "based_on", "note", "units", "criterion", "boundary",
}
_REQUIRED_TOP = ("schema_version", "id", "title", "document", "version", "criterion")
_CRIT_KEYS = {
    "id", "mode", "quantity", "level", "min", "max", "strict", "classes", "categories",
    "flight_phases", "source", "note", "increment", "unless",
}
_INCREMENT_KEYS = {"quantity", "threshold", "coefficient", "source", "note"}
_UNLESS_KEYS = {"quantity", "min", "max", "strict", "source", "note"}


def expand_classes(names: Any, where: str = "classes") -> tuple[str, ...]:
    """Expand class names, "II" meaning both II-L and II-C (MIL-F-8785C 1.3.1, p. 2).

    Parameters
    ----------
    names : sequence of str
        Class names among I, II, II-L, II-C, III, IV [-].
    where : str
        Context for the error message [-].

    Returns
    -------
    tuple of str
        Distinct names from ``CLASSES``, in canonical order [-].

    Raises
    ------
    SpecError
        On an unknown name or a non-list.
    """
    if not isinstance(names, (list, tuple)) or not names:
        raise SpecError(f"{where}: classes = {names!r}; expected a non-empty list of "
                        f"{', '.join(CLASSES)} or II")
    out: set[str] = set()
    for n in names:
        if n == "II":
            out.update(("II-L", "II-C"))
        elif n in CLASSES:
            out.add(n)
        else:
            raise SpecError(f"{where}: classes contains {n!r}; expected one of "
                            f"{', '.join(CLASSES)} or II (= II-L and II-C)")
    return tuple(c for c in CLASSES if c in out)


def _is_num(x: Any) -> bool:
    if isinstance(x, int) and not isinstance(x, bool):
        return abs(x) < 2**1023  # a 400-digit integer is no float (and no bound)
    return isinstance(x, float) and math.isfinite(x)


def _num_or_none(d: Mapping[str, Any], key: str, where: str) -> float | None:
    if key not in d:
        return None
    v = d[key]
    if not _is_num(v):
        raise SpecError(f"{where}: {key} = {v!r}; expected a finite number")
    return float(v)


def _str(d: Mapping[str, Any], key: str, where: str, required: bool = True) -> str:
    if key not in d:
        if required:
            raise SpecError(f"{where}: missing {key!r}; expected a non-empty string")
        return ""
    v = d[key]
    if not isinstance(v, str) or (required and not v.strip()):
        raise SpecError(f"{where}: {key} = {v!r}; expected a non-empty string")
    return v


def _bool(d: Mapping[str, Any], key: str, where: str) -> bool:
    v = d.get(key, False)
    if not isinstance(v, bool):
        raise SpecError(f"{where}: {key} = {v!r}; expected true or false")
    return v


def _unknown(d: Mapping[str, Any], allowed: set[str], where: str) -> None:
    bad = sorted(set(d) - allowed)
    if bad:
        raise SpecError(f"{where}: unknown key(s) {', '.join(map(repr, bad))}; expected only "
                        f"{', '.join(sorted(allowed))}")


def _bounds(d: Mapping[str, Any], where: str) -> tuple[float | None, float | None]:
    lo, hi = _num_or_none(d, "min", where), _num_or_none(d, "max", where)
    if lo is None and hi is None:
        raise SpecError(f"{where}: neither 'min' nor 'max' given; expected at least one bound")
    if lo is not None and hi is not None and lo > hi:
        raise SpecError(f"{where}: min = {lo!r} > max = {hi!r}; expected min <= max")
    return lo, hi


def _criterion(i: int, raw: Any, fname: str) -> Criterion:
    where = f"{fname}: criterion[{i}]"
    if not isinstance(raw, dict):
        raise SpecError(f"{where}: {raw!r}; expected a table ([[criterion]])")
    if isinstance(raw.get("id"), str):
        where += f" (id={raw['id']!r})"
    _unknown(raw, _CRIT_KEYS, where)
    cid = _str(raw, "id", where, required=False) or f"#{i}"
    mode = raw.get("mode")
    if not isinstance(mode, str) or mode not in MODES:  # a list/table is refused, not hashed
        raise SpecError(f"{where}: mode = {mode!r}; expected one of {', '.join(MODES)}")
    q = raw.get("quantity")
    if not isinstance(q, str) or q not in MODES[mode]:
        raise SpecError(f"{where}: quantity = {q!r} for mode {mode!r}; expected one of "
                        f"{', '.join(sorted(MODES[mode]))}")
    level = raw.get("level")
    if not isinstance(level, int) or isinstance(level, bool) or level not in (1, 2, 3):
        raise SpecError(f"{where}: level = {level!r}; expected 1, 2 or 3")
    lo, hi = _bounds(raw, where)
    source = _str(raw, "source", where)
    classes = expand_classes(raw["classes"], where) if "classes" in raw else CLASSES
    cats = raw.get("categories", list(CATEGORIES))
    if (not isinstance(cats, list) or not cats
            or any(c not in CATEGORIES for c in cats)):
        raise SpecError(f"{where}: categories = {cats!r}; expected a non-empty list of "
                        f"{', '.join(CATEGORIES)}")
    phases = raw.get("flight_phases")
    if phases is not None:
        if (not isinstance(phases, list) or not phases
                or any(not isinstance(p, str) or p not in FLIGHT_PHASES for p in phases)):
            raise SpecError(f"{where}: flight_phases = {phases!r}; expected a non-empty list "
                            f"of {', '.join(FLIGHT_PHASES)}")
        wrong = [p for p in phases if FLIGHT_PHASES[p] not in cats]
        if wrong:
            raise SpecError(f"{where}: flight_phases {wrong!r} are not in categories {cats!r}")
        phases = tuple(phases)
    inc = None
    if "increment" in raw:
        r = raw["increment"]
        w = f"{where}.increment"
        if not isinstance(r, dict):
            raise SpecError(f"{w}: {r!r}; expected a table")
        _unknown(r, _INCREMENT_KEYS, w)
        if not isinstance(r.get("quantity"), str) or r.get("quantity") not in QUANTITIES:
            raise SpecError(f"{w}: quantity = {r.get('quantity')!r}; expected one of "
                            f"{', '.join(QUANTITIES)}")
        if lo is None:
            raise SpecError(f"{w}: the criterion has no 'min' to increase; expected a min")
        thr, coef = _num_or_none(r, "threshold", w), _num_or_none(r, "coefficient", w)
        if thr is None or coef is None:
            raise SpecError(f"{w}: 'threshold' and 'coefficient' are required numbers")
        inc = Increment(r["quantity"], thr, coef, _str(r, "source", w, required=False))
    unless = None
    if "unless" in raw:
        r = raw["unless"]
        w = f"{where}.unless"
        if not isinstance(r, dict):
            raise SpecError(f"{w}: {r!r}; expected a table")
        _unknown(r, _UNLESS_KEYS, w)
        if not isinstance(r.get("quantity"), str) or r.get("quantity") not in MODES[mode]:
            raise SpecError(f"{w}: quantity = {r.get('quantity')!r} for mode {mode!r}; "
                            f"expected one of {', '.join(sorted(MODES[mode]))}")
        ulo, uhi = _bounds(r, w)
        unless = Condition(r["quantity"], ulo, uhi, _bool(r, "strict", w),
                           _str(r, "source", w, required=False))
    return Criterion(
        mode=mode, quantity=q, level=level, min=lo, max=hi, source=source,
        strict=_bool(raw, "strict", where), classes=classes,
        categories=tuple(c for c in CATEGORIES if c in cats), flight_phases=phases,
        note=_str(raw, "note", where, required=False), id=cid, increment=inc, unless=unless,
    )


def parse_spec(data: Mapping[str, Any], fname: str = "<spec>") -> Spec:
    """Validate a parsed TOML document and build a :class:`Spec`.

    Parameters
    ----------
    data : Mapping
        Result of ``tomllib.load`` [-].
    fname : str
        Name used in error messages [-].

    Returns
    -------
    Spec
        The validated specification [-].

    Raises
    ------
    SpecError
        On any violation of the format (message names file, entry, value, expectation).
    """
    _unknown(data, _TOP_KEYS, fname)
    _check_registered_vocabulary(data, fname)
    for k in _REQUIRED_TOP:
        if k not in data:
            raise SpecError(f"{fname}: missing top-level key {k!r}")
    sv = data["schema_version"]
    if sv != SCHEMA_VERSION or isinstance(sv, bool):
        raise SpecError(f"{fname}: schema_version = {sv!r}; expected {SCHEMA_VERSION}")
    conv = data.get("cap_convention", CAP_CONVENTIONS[0])
    if conv not in CAP_CONVENTIONS:
        raise SpecError(f"{fname}: cap_convention = {conv!r}; expected one of "
                        f"{', '.join(CAP_CONVENTIONS)}")
    units = data.get("units", {})
    if not isinstance(units, dict) or any(
            k not in QUANTITIES or not isinstance(v, str) for k, v in units.items()):
        raise SpecError(f"{fname}: units = {units!r}; expected a table of quantity = \"unit\" "
                        f"with quantities among {', '.join(QUANTITIES)}")
    raw = data["criterion"]
    if not isinstance(raw, list) or not raw:
        raise SpecError(f"{fname}: criterion = {raw!r}; expected a non-empty array of tables "
                        "([[criterion]])")
    crits = tuple(_criterion(i, r, fname) for i, r in enumerate(raw))
    seen: set[str] = set()
    for c in crits:
        if c.id in seen:
            raise SpecError(f"{fname}: criterion id {c.id!r} is used twice; expected unique ids")
        seen.add(c.id)
    return Spec(
        id=_str(data, "id", fname), title=_str(data, "title", fname),
        document=_str(data, "document", fname), version=_str(data, "version", fname),
        criteria=crits, cap_convention=conv,
        cap_bounds=_str(data, "cap_bounds", fname, required=False),
        based_on=_str(data, "based_on", fname, required=False),
        note=_str(data, "note", fname, required=False), units=dict(units), path=fname,
        boundaries=_boundaries(data, fname, seen),
    )


# ---------------------------------------------------------------- equivalent-system vocabulary and [[boundary]]
# (helper "cmdpath", issue 12: kept apart from the criterion validation above)

#: Graded modes whose quantities are registered by a layer-4 module at import (the loader cannot
#: import it): mode -> the module to import first.
REGISTERED_BY = {m: "fbwhq.equivalent" for m in (
    "equivalent_pitch", "equivalent_cap", "equivalent_roll", "equivalent_dutch_roll", "pitch_bandwidth",
    "pitch_dropback")}
_BOUNDARY_KEYS = {"id", "mode", "x", "y", "level", "classes", "categories", "points", "source", "note"}


def _check_registered_vocabulary(data: Mapping[str, Any], fname: str) -> None:
    """A spec naming an equivalent-system mode before its quantities are registered: say which
    module registers them (instead of 'unknown mode')."""
    entries = [e for key in ("criterion", "boundary") if isinstance(data.get(key), list) for e in data[key]]
    for e in entries:  # (a criterion/boundary that is not a list of tables is refused later, by parse_spec)
        if isinstance(e, dict) and isinstance(e.get("mode"), str) and e["mode"] in REGISTERED_BY and e["mode"] not in MODES:
            raise SpecError(f"{fname}: mode {e['mode']!r} (entry {e.get('id', '?')!r}) is an equivalent-system "
                            f"mode whose quantities are registered by {REGISTERED_BY[e['mode']]}; "
                            f"import {REGISTERED_BY[e['mode']]} before loading this spec")


def _boundary(i: int, raw: Any, fname: str) -> Boundary:
    where = f"{fname}: boundary[{i}]"
    if not isinstance(raw, dict):
        raise SpecError(f"{where}: {raw!r}; expected a table ([[boundary]])")
    if isinstance(raw.get("id"), str):
        where += f" (id={raw['id']!r})"
    _unknown(raw, _BOUNDARY_KEYS, where)
    bid = _str(raw, "id", where)
    mode = raw.get("mode")
    if not isinstance(mode, str) or mode not in MODES:
        raise SpecError(f"{where}: mode = {mode!r}; expected one of {', '.join(MODES)}")
    for k in ("x", "y"):
        if not isinstance(raw.get(k), str) or raw.get(k) not in MODES[mode]:
            raise SpecError(f"{where}: {k} = {raw.get(k)!r} for mode {mode!r}; expected one of "
                            f"{', '.join(sorted(MODES[mode]))}")
    level = raw.get("level")
    if not isinstance(level, int) or isinstance(level, bool) or level not in (1, 2, 3):
        raise SpecError(f"{where}: level = {level!r}; expected 1, 2 or 3")
    pts = raw.get("points")
    if (not isinstance(pts, list) or len(pts) < 3
            or any(not isinstance(p, list) or len(p) != 2 or not all(_is_num(v) for v in p) for p in pts)):
        raise SpecError(f"{where}: points = {pts!r}; expected a list of at least 3 [x, y] pairs of finite numbers")
    classes = expand_classes(raw["classes"], where) if "classes" in raw else CLASSES
    cats = raw.get("categories", list(CATEGORIES))
    if not isinstance(cats, list) or not cats or any(c not in CATEGORIES for c in cats):
        raise SpecError(f"{where}: categories = {cats!r}; expected a non-empty list of {', '.join(CATEGORIES)}")
    return Boundary(id=bid, mode=mode, x=raw["x"], y=raw["y"], level=level,
                    points=tuple((float(p[0]), float(p[1])) for p in pts), source=_str(raw, "source", where),
                    classes=classes, categories=tuple(c for c in CATEGORIES if c in cats),
                    note=_str(raw, "note", where, required=False))


def _boundaries(data: Mapping[str, Any], fname: str, seen: set[str]) -> tuple[Boundary, ...]:
    raw = data.get("boundary", [])
    if not isinstance(raw, list):
        raise SpecError(f"{fname}: boundary = {raw!r}; expected an array of tables ([[boundary]])")
    out = tuple(_boundary(i, r, fname) for i, r in enumerate(raw))
    for b in out:
        if b.id in seen:
            raise SpecError(f"{fname}: id {b.id!r} is used twice; expected unique ids")
        seen.add(b.id)
    return out


def list_specs() -> list[str]:
    """Names of the bundled specifications.

    Returns
    -------
    list of str
        File stems of the ``*.toml`` files in ``fbwhq.criteria``, sorted [-].
    """
    root = resources.files(__package__)
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def load_spec(name_or_path: str | os.PathLike[str]) -> Spec:
    """Load and validate a specification.

    Parameters
    ----------
    name_or_path : str or path-like
        A bundled name (see :func:`list_specs`) or the path of a TOML file [-].

    Returns
    -------
    Spec
        The validated specification [-].

    Raises
    ------
    SpecError
        If the name is unknown, the file cannot be read or parsed, or it is invalid.
    """
    s = os.fspath(name_or_path)
    looks_like_path = isinstance(name_or_path, os.PathLike) or s.endswith(".toml") or (
        os.sep in s) or ("/" in s)
    if looks_like_path:
        path = Path(s)
        fname = str(path)
        # regular files only, bounded size: a FIFO or /dev/zero is refused, never read
        text = read_bytes_bounded(path, MAX_INPUT_BYTES, error=SpecError, what="criteria spec file (TOML)")
    else:
        res = resources.files(__package__) / f"{s}.toml"
        fname = f"{s}.toml (bundled)"
        if not res.is_file():
            raise SpecError(f"{s!r}: no bundled spec of that name; expected one of "
                            f"{', '.join(list_specs())} or a path to a .toml file")
        text = res.read_bytes()
    key = (fname, bytes(text))
    hit = _PARSED.get(key)
    if hit is not None:
        return hit
    try:
        decoded = text.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SpecError(f"{fname}: malformed TOML: {e}") from e
    data = parse_toml(decoded, fname, error=SpecError)   # bounded: no RecursionError/OverflowError
    spec = parse_spec(data, fname)
    if len(_PARSED) >= _PARSED_MAX:
        _PARSED.pop(next(iter(_PARSED)))
    _PARSED[key] = spec
    return spec


#: Specs already parsed in this process, keyed on (file name, the file's bytes): a design loads its spec several
#: times (grading, targets, the command path), and parsing + validating the TOML is the cost. The file is read
#: every time, so an edited file is parsed again; a Spec is frozen (its ``units`` mapping is shared: read only).
_PARSED: dict = {}
_PARSED_MAX = 16
