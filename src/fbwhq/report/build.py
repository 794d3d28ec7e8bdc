"""Handling-qualities reports: a self-contained HTML folder with Markdown beside it.

:func:`build_report` analyses and grades each target and writes ``index.html`` and one page per
case (``<case>.html``), the same content as Markdown (``index.md``, ``<case>.md``) and the plots
as PNG files, all in one folder with relative links: no external assets, no scripts, inline CSS.
The folder can be opened from disk, copied, zipped or served as it is.

* **Deterministic**: the same inputs give the same bytes (no time stamps, fixed PNG metadata,
  fixed ordering), so a report can be kept under version control and diffed.
* **Atomic**: the report is built in a temporary folder beside ``out_dir`` and moved into place
  only when complete; a failed run (an error, Ctrl-C, SIGTERM) leaves the previous report as it
  was and no temporary folder; folders left by a killed run (``.NAME.tmp-*``) are removed by the
  next run.
* **Never deletes what it did not write**: every report carries a manifest,
  ``.fbwhq-report.json``, listing the files it wrote with their SHA-256. An existing ``out_dir``
  is replaced only if it is empty or holds exactly the files of its manifest, unchanged; any
  other file (a note added, a file edited, a sub-folder, a folder without a manifest even if its
  index.html looks like a report) makes the build refuse before any work, unless ``force=True``:
  then the report's files are written into ``out_dir`` one by one and every other file is kept.
  A symbolic link ``out_dir`` is kept and the folder it points to is written.

See ``docs/report.md``.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import math
import os
import re
import sys
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np

from .._io import atomic_write, check_out_dir, short
from .._version import __version__
from ..errors import FbwhqError
from . import pages
from .pages import _Case  # noqa: F401  (the per-case result the pages read)
from .render import GENERATOR, _render_html, _render_md

__all__ = ["build_report"]


# --------------------------------------------------------------------------- progress

class _Progress:
    """A one-line text bar on stderr (only on a terminal), or a callback ``progress(done, total, label)``."""

    def __init__(self, total: int, quiet: bool, progress):
        self.total, self.done = total, 0
        self.callback: Callable | None = progress if callable(progress) else None
        if quiet or progress is False:
            self.bar = False
        elif progress is True:
            self.bar = True
        else:
            self.bar = self.callback is None and total > 1 and _isatty(sys.stderr)
        if quiet:
            self.callback = None

    def step(self, label: str) -> None:
        self.done += 1
        if self.callback is not None:
            self.callback(self.done, self.total, label)
        if self.bar:
            width = 30
            n = int(round(width * self.done / max(self.total, 1)))
            sys.stderr.write(f"\rreport [{'#' * n}{'.' * (width - n)}] {self.done}/{self.total} {label:<24.24}")
            if self.done >= self.total:
                sys.stderr.write("\n")
            sys.stderr.flush()

    def fail(self) -> None:
        if self.bar and self.done < self.total:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


# --------------------------------------------------------------------------- atomic replacement

_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically with Linux renameat2(RENAME_EXCHANGE); False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    AT_FDCWD = -100
    rc = fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    return rc == 0


#: The manifest of a report folder: the files the report wrote, with their SHA-256.
MANIFEST = ".fbwhq-report.json"
#: Marker file inside a folder being built: the pid of the building process.
BUILDING = ".fbwhq-building"


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _read_manifest(folder: Path) -> dict | None:
    """``{name: sha256}`` of the report in ``folder``, or None without a readable manifest."""
    f = folder / MANIFEST
    try:
        if not f.is_file() or f.is_symlink() or f.stat().st_size > 1 << 20:
            return None
        doc = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    files = doc.get("files") if isinstance(doc, dict) else None
    if not isinstance(files, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in files.items()):
        return None
    if any("/" in k or k in ("", ".", "..", MANIFEST) for k in files):
        return None
    return files


def _write_manifest(folder: Path) -> None:
    files = {p.name: _sha256(p) for p in sorted(folder.iterdir(), key=lambda p: p.name)
             if p.name not in (MANIFEST, BUILDING) and p.is_file()}
    atomic_write(folder / MANIFEST, json.dumps({"generator": f"{GENERATOR} {__version__}", "files": files},
                                               indent=1, sort_keys=True) + "\n")


def _foreign(folder: Path, manifest: dict | None) -> list[str]:
    """Entries of ``folder`` that its report's manifest does not account for (or that changed)."""
    out = []
    for p in sorted(folder.iterdir(), key=lambda p: p.name):
        if p.name == MANIFEST and manifest is not None:
            continue
        if manifest is None or p.name not in manifest or p.is_symlink() or not p.is_file():
            out.append(p.name + ("/" if p.is_dir() and not p.is_symlink() else ""))
            continue
        try:
            if _sha256(p) != manifest[p.name]:
                out.append(p.name + " (changed since fbwhq wrote it)")
        except OSError:
            out.append(p.name)
    return out


def _remove_report_files(folder: Path, manifest: dict) -> None:
    """Remove from ``folder`` the files of ``manifest`` (unchanged ones), the manifest, and the
    folder itself if nothing else is left: a file fbwhq did not write is never removed."""
    for name, digest in manifest.items():
        p = folder / name
        try:
            if p.is_file() and not p.is_symlink() and _sha256(p) == digest:
                p.unlink()
        except OSError:
            pass
    for name in (MANIFEST, BUILDING):
        try:
            (folder / name).unlink()
        except OSError:
            pass
    try:
        folder.rmdir()
    except OSError:
        pass


def _remove_build_dir(folder: Path) -> None:
    """Remove a temporary build folder: only files this build made (regular files, no sub-folder)."""
    try:
        entries = list(folder.iterdir())
    except OSError:
        return
    for p in entries:
        try:
            if p.is_symlink() or p.is_file():
                p.unlink()
        except OSError:
            pass
    try:
        folder.rmdir()
    except OSError:
        pass


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except (OSError, OverflowError, ValueError):
        return False
    return True


_REPORT_SUFFIXES = (".html", ".md", ".png", ".json")


def _clean_leftovers(out_dir: Path) -> list[str]:
    """Remove ``.NAME.tmp-*`` / ``.NAME.old-*`` folders beside ``out_dir`` left by a run that was
    killed: only folders whose builder process is gone (or, from older versions without a pid
    marker, that hold nothing but report files) and that hold no sub-folder."""
    removed = []
    try:
        siblings = list(out_dir.parent.iterdir())
    except OSError:
        return removed
    for p in siblings:
        if not (p.name.startswith(f".{out_dir.name}.tmp-") or p.name.startswith(f".{out_dir.name}.old-")):
            continue
        try:
            if p.is_symlink():
                if not p.exists():     # a dangling link left by an interrupted run
                    p.unlink()
                    removed.append(p.name)
                continue
            if not p.is_dir():
                continue
            entries = list(p.iterdir())
            if any(e.is_dir() and not e.is_symlink() for e in entries):
                continue
            marker = p / BUILDING
            if marker.is_file():
                try:
                    pid = int(marker.read_text(encoding="ascii").strip() or "0")
                except (OSError, ValueError):
                    pid = 0
                if pid and _pid_alive(pid):
                    continue
            elif not all(e.name.endswith(_REPORT_SUFFIXES) or e.name == MANIFEST for e in entries):
                continue
            _remove_build_dir(p)
            if not p.exists():
                removed.append(p.name)
        except OSError:
            continue
    return removed


def _replace_dir(new: Path, target: Path, old_manifest: dict | None) -> None:
    """Put the complete folder ``new`` at ``target``, replacing an earlier report there (whose
    files are all listed in ``old_manifest``, checked by :func:`_check_replaceable`)."""
    if not target.exists():
        os.rename(new, target)
        return
    if _exchange(new, target):          # target is now the new report, `new` holds the old one
        _remove_report_files(new, old_manifest or {})
        return
    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
    os.rmdir(old)
    os.rename(target, old)
    try:
        os.rename(new, target)
    except BaseException:
        os.rename(old, target)
        raise
    _remove_report_files(old, old_manifest or {})


def _merge_into(new: Path, target: Path, old_manifest: dict | None) -> None:
    """``force``: move the report's files into the existing ``target`` one by one (each atomic),
    remove the earlier report's files the new one no longer has (unchanged ones only) and keep
    every other file."""
    names = sorted(p.name for p in new.iterdir() if p.name not in (MANIFEST, BUILDING))
    for name in names:
        dest = target / name
        if dest.is_dir() and not dest.is_symlink():
            raise FbwhqError(f"{dest}: is a folder, and the report has a file of that name; move it away")
    for name in names:
        os.replace(new / name, target / name)
    for name, digest in (old_manifest or {}).items():
        p = target / name
        if name not in names and p.is_file() and not p.is_symlink():
            try:
                if _sha256(p) == digest:
                    p.unlink()
            except OSError:
                pass
    _write_manifest_for(target, names)
    _remove_build_dir(new)


def _write_manifest_for(folder: Path, names) -> None:
    files = {n: _sha256(folder / n) for n in sorted(names)}
    atomic_write(folder / MANIFEST, json.dumps({"generator": f"{GENERATOR} {__version__}", "files": files},
                                               indent=1, sort_keys=True) + "\n")


def _check_replaceable(out_dir: Path, force: bool = False) -> tuple[str, dict | None]:
    """How ``out_dir`` is written: ``("new", None)`` (absent or empty), ``("replace", manifest)``
    (an earlier report, every file in its manifest, unchanged) or ``("merge", manifest)`` (other
    files present and ``force``); anything else is refused with an FbwhqError naming the files."""
    if not out_dir.exists():
        return "new", None
    if not out_dir.is_dir():
        raise FbwhqError(f"{out_dir}: exists and is not a folder; give a folder for the report")
    entries = list(out_dir.iterdir())
    if not entries:
        return "new", None
    manifest = _read_manifest(out_dir)
    foreign = _foreign(out_dir, manifest)
    if not foreign:
        return "replace", manifest
    if force:
        return "merge", manifest
    shown = ", ".join(short(x, 60) for x in foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
    what = ("holds files that fbwhq did not write" if manifest is not None
            else f"exists and is not an fbwhq report (no {MANIFEST} manifest)")
    raise FbwhqError(f"{out_dir}: {what} ({shown}); refusing to replace it: give a new or empty folder, "
                     "or force it (force=True writes the report's files into it and keeps the others)")


def _slug(s: str) -> str:
    s = re.sub(r"[^A-Za-z0-9_.-]+", "-", s).strip("-.") or "case"
    return s[:60]


def _design_function():
    """``fbwhq.design.design`` if this version has it, else (None, reason)."""
    try:
        import importlib  # noqa: PLC0415

        design_mod = importlib.import_module("fbwhq.design")  # the module (fbwhq.design is also the verb)
    except ModuleNotFoundError as err:
        if err.name in ("fbwhq.design", "fbwhq.report.design"):
            return None, "design not available in this version"
        return None, f"design not available in this version ({err})"
    except ImportError as err:
        return None, f"design not available in this version ({err})"
    fn = getattr(design_mod, "design", None)
    if not callable(fn):
        return None, "design not available in this version"
    return fn, ""


def build_report(targets, out_dir, *, spec="mil-f-8785c", design: bool = False, quiet: bool = False,
                 progress=None, variant: str | None = None, force: bool = False, page_cache: bool = False,
                 workers: int | None = None, robust: bool = False) -> Path:
    """Write the handling-qualities report of some cases to the folder ``out_dir``.

    Parameters
    ----------
    targets : str, path or sequence of them
        Bundled case ids (``"1a"``) or model-file paths, in the order listed on the index.
    out_dir : path
        Report folder. Replaced as a whole when the new report is complete, if it is empty or an
        earlier fbwhq report; any other existing folder is refused (FbwhqError).
    spec : str or Spec
        Criteria specification (bundled name, path, or loaded Spec).
    design : bool
        Also run ``fbwhq.design.design(model, target="level1", method="auto")`` per case and show
        the closed loop; pages say "design not available in this version" where it does not exist.
    robust : bool
        With ``design``: ``design(..., robust=True)``, the robust design that ``fbwhq design CASE`` runs by default
        (the command line's ``fbwhq report --design`` passes True; ``--no-robust`` False). Default False: the
        nominal design, as ``fbwhq.design.design``'s own default. The page says which.
    quiet : bool
        No progress output.
    progress : None, bool or callable
        None: a text bar on stderr for batches when stderr is a terminal; True/False: force on/off;
        a callable ``progress(done, total, label)`` is called after each step instead.
    variant : str, optional
        Model variant for every target (``published`` / ``corrected``; default: each file's default).
        A bundled case without it uses its default; a variant no target has is refused.
    force : bool
        Write into an existing folder that holds files fbwhq did not write (they are kept; files of
        the same name as the report's are overwritten). Default: refuse such a folder.
    page_cache : bool
        Keep each case's rendered files (pages, figures) and the index's figures in the page cache
        (:func:`fbwhq.report.campaign.page_cache_dir`), keyed by the SHA-256 of what they are drawn
        from, and copy them from there when the key is already stored (``fbwhq report`` does). Off by
        default for the library call: a caller that changes the drawing code at run time (a test
        patching a function) would otherwise get files drawn by the unchanged code.
    workers : int, optional
        Processes for the designs and the pages. None (default): designs on every core, pages drawn
        in this process (a caller patching the drawing code sees its patch). ``n`` >= 2: one schedule on
        one pool of ``n`` processes: the designs first (the longest by the run times kept beside the design
        cache first, else in case order), each case's figures and pages as
        soon as its design is known, the index figures as one more job; a free worker takes the next
        design, else the drawing with the most figures (numpy's and scipy's BLAS on one thread per
        process meanwhile: the processes fill the cores). The files are written in a fixed order and are
        the same bytes for any ``n`` (1: everything in this process). ``fbwhq report`` uses every core.

    Returns
    -------
    Path
        ``out_dir``.

    Raises
    ------
    FbwhqError
        A target cannot be loaded, the spec is invalid, or ``out_dir`` cannot be replaced. Nothing is
        written then.
    """
    from ..criteria import load_spec  # noqa: PLC0415

    if isinstance(targets, (str, os.PathLike)):
        targets = [targets]
    targets = [os.fspath(t) for t in targets]
    if not targets:
        raise FbwhqError("no targets: give at least one case id or model file")
    out_dir = Path(out_dir)
    if out_dir.is_symlink() and out_dir.exists():
        out_dir = out_dir.resolve()         # keep the link, write the folder it points to
    out_dir = Path(os.path.abspath(out_dir))
    if out_dir.parent != out_dir and not out_dir.parent.exists() and not os.path.lexists(out_dir):
        try:
            out_dir.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise FbwhqError(f"{out_dir}: cannot create its folder ({err.strerror or err})") from None
    out_dir = check_out_dir(out_dir, what="report folder")
    _clean_leftovers(out_dir)
    mode, old_manifest = _check_replaceable(out_dir, force)
    _check_variant(targets, variant)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise FbwhqError(f"workers = {short(workers, 40)}: expected None or a whole number of processes >= 1")
    spec_obj = load_spec(spec) if isinstance(spec, (str, os.PathLike)) else spec
    bar = _Progress(len(targets) + 1, quiet, progress)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)
        (tmp / BUILDING).write_text(str(os.getpid()), encoding="ascii")
        _build(targets, tmp, spec_obj, design, bar, variant, page_cache, workers, robust)
        (tmp / BUILDING).unlink()
        _write_manifest(tmp)
        if mode == "merge":
            _merge_into(tmp, out_dir, old_manifest)
        else:
            if mode == "replace":   # re-check just before the swap: nothing foreign appeared meanwhile
                mode2, old_manifest = _check_replaceable(out_dir, False)
            _replace_dir(tmp, out_dir, old_manifest)
    except BaseException:
        bar.fail()
        _remove_build_dir(tmp)
        raise
    return out_dir


def _check_variant(targets, variant) -> None:
    """A variant asked for must exist in at least one bundled target (files are checked on load)."""
    if variant is None:
        return
    if not isinstance(variant, str) or not variant.strip():
        raise FbwhqError(f"variant = {short(variant, 40)}: expected a variant name (published, corrected)")
    from ..model import list_cases  # noqa: PLC0415

    bundled = {c["id"]: c for c in list_cases()}
    ids = [t for t in targets if t in bundled and not os.path.lexists(t)]
    if ids and len(ids) == len(targets):
        known = sorted({v for t in ids for v in bundled[t]["variants"]})
        if variant not in known:
            raise FbwhqError(f"variant = {short(variant, 40)}: no such variant in {short(ids, 60)}; "
                             f"expected one of {known}")


class _LazyPlots:
    """:mod:`fbwhq.plots` imported on first use: a report whose files all come from the page cache
    never imports matplotlib."""

    def __getattr__(self, name):
        from .. import plots  # noqa: PLC0415  (matplotlib only when a figure is drawn)

        return getattr(plots, name)


def _page_doc(c: _Case, spec_doc: str, design: bool, design_state) -> dict:
    """What one case's page and figures are drawn from (hashed by :func:`campaign.page_key`)."""
    from .campaign import _model_doc  # noqa: PLC0415

    return {"kind": "case", "target": c.target, "slug": c.slug, "model": _model_doc(c.model),
            "variant": getattr(c.model, "variant", None),
            "partner": _model_doc(c.partner), "partner_href": c.partner_href, "cg_image": c.cg_image,
            "spec": spec_doc, "design": bool(design), "design_state": design_state}


def _design_state(c: _Case, design_fn, reason: str):
    """(state for the page key, or None when the result cannot be cached; apply(c) for a hit):
    the stored design result, its error, or the reason there is none."""
    if design_fn is None:
        def apply(case):
            case.design_note = reason
        return ["none", reason], apply
    try:
        from ..seed.cases import cg_partner  # noqa: PLC0415

        res = design_fn(c.model, target="level1", method="auto", cg_partner=cg_partner(c.model))
        d = res.to_dict() if hasattr(res, "to_dict") else dict(res)
    except Exception as err:  # noqa: BLE001  (as _run_design reports it)
        note = f"design failed: {type(err).__name__}: {err}"

        def apply(case):
            case.design_note = note
        return ["error", note], apply
    if getattr(res, "synthesis", None) is not None:   # a live result: its loop plots are drawn from the object
        return None, None

    def apply(case):
        case.design = d
    return ["result", d], apply


def _listing(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir() if p.is_file()}


#: ``build_report(workers=n)``, n >= 2: designs, pages and index figures as one schedule on one pool
#: (:func:`_build_pool`). False: the two phases of session 4 (all designs, then the pages), kept as the
#: reference the tests compare with.
_ONE_POOL = True
#: The last one-pool build's task timeline (:attr:`fbwhq.report.campaign._Schedule.timeline`), for the benchmark.
_LAST_TIMELINE: list = []


def _make_cases(targets, models, spec, bundled) -> list[_Case]:
    """One :class:`_Case` per target: its page name (unique, case-insensitively), analysis and grades."""
    from ..analysis import analyse  # noqa: PLC0415
    from ..grading import grade  # noqa: PLC0415

    cases: list[_Case] = []
    used: set[str] = {"index"}
    for t, m in zip(targets, models):
        base = _slug(t if t in bundled else (m.id if m.id != "model" else Path(t).stem))
        slug, k = base, 2
        while slug.lower() in used:
            slug, k = f"{base}-{k}", k + 1
        used.add(slug.lower())
        a = analyse(m)
        c = _Case(target=t, slug=slug, model=m, analysis=a)
        try:
            c.assessment = grade(m, spec, analysis=a)
        except FbwhqError as err:
            c.grade_error = str(err)
        cases.append(c)
    return cases


def _case_pair(c: _Case, cases: list[_Case], pair_cache: dict, bundled: dict, seed_ids) -> dict | None:
    """A bundled case's c.g. partner, its pair's figure name and the link to the partner's page (set on ``c``);
    returns the pair's shared entry (made by the pair's first case, kept in ``pair_cache``), or None."""
    from ..model import load_model  # noqa: PLC0415
    from ..seed.cases import partner_id  # noqa: PLC0415

    m = c.model
    pid = partner_id(c.target, seed_ids) if c.target in bundled else None
    if not pid:
        return None
    pv = m.variant if m.variant in bundled[pid]["variants"] else None
    partner = load_model(pid, variant=pv)
    key = tuple(sorted((c.target, pid))) + (m.variant,)
    if key not in pair_cache:
        pts = None   # computed by the first case of the pair that is drawn (not on page-cache hits)
        lo_m, hi_m = sorted((m, partner), key=lambda x: x.condition.cg)
        x1, x2 = lo_m.condition.cg, hi_m.condition.cg
        d = x2 - x1
        cg_range = (round(x1 - 1.5 * d, 6), round(x2 + 1.5 * d, 6))
        name = f"cg-{_slug(lo_m.id)}-{_slug(hi_m.id)}.png"
        pair_cache[key] = {"name": name, "pts": pts, "models": (m, partner), "cg": (lo_m, hi_m, cg_range)}
    c.partner = partner
    c.cg_image = pair_cache[key]["name"]
    c.partner_href = next((f"{o.slug}.html" for o in cases if o.target == pid), "")
    return pair_cache[key]


def _build(targets: list[str], folder: Path, spec, design: bool, bar: _Progress, variant,
           page_cache: bool = False, workers: int | None = None, robust: bool = False) -> None:
    plots = _LazyPlots()  # matplotlib only when a figure is drawn (not on page-cache hits)
    from ..model import list_cases, load_model  # noqa: PLC0415

    bundled = {c["id"]: c for c in list_cases()}
    seed_ids = [c["id"] for c in bundled.values() if c["kind"] == "cases"]
    design_fn, design_reason = _design_function() if design else (None, "")
    if design_fn is not None and robust:  # the robust design, as `fbwhq design CASE` (one place: every call below)
        import functools  # noqa: PLC0415

        design_fn = functools.partial(design_fn, robust=True)

    # load every target first: a bad target fails the build before anything is drawn
    models = []
    for t in targets:
        v = variant if (variant is None or t not in bundled or variant in bundled[t]["variants"]) else None
        models.append(load_model(t, variant=v))
    if workers is not None and workers > 1 and _ONE_POOL:   # designs and drawing on one pool (issue 16)
        return _build_pool(targets, models, folder, spec, design, bar, page_cache, workers, robust, design_fn,
                           design_reason, bundled, seed_ids)
    cases = _make_cases(targets, models, spec, bundled)

    if design_fn is not None:  # every case designed up front, on all cores, cached (fbwhq.report.campaign)
        from .campaign import prefetch_designs  # noqa: PLC0415

        design_fn = prefetch_designs(design_fn, [c.model for c in cases], progress=bar.bar, workers=workers,
                                     robust=robust)
    from .campaign import _spec_doc, page_key, read_pages, store_pages  # noqa: PLC0415

    spec_doc = _spec_doc(spec) if page_cache else ""   # the loaded Spec's repr (its content)
    case_keys: list = []
    pair_cache: dict[tuple, dict] = {}
    parallel = workers is not None and workers > 1   # the cases' pages drawn on worker processes
    jobs: list = []
    cg_assigned: set[str] = set()
    for c in cases:
        m = c.model
        pair = _case_pair(c, cases, pair_cache, bundled, seed_ids)
        pkey = None
        if page_cache:
            state, apply = _design_state(c, design_fn, design_reason) if design else (["off"], None)
            if state is not None:
                pkey = page_key(_page_doc(c, spec_doc, design, state))
                hit = read_pages(pkey, folder)
                if hit is not None:
                    if apply is not None:
                        apply(c)
                    case_keys.append(pkey)
                    bar.step(m.id)
                    continue
        case_keys.append(pkey)
        if parallel:
            state = (_design_state(c, design_fn, design_reason)[0] if design else ["off"])
            if state is not None:   # drawn by a worker (a live design result is drawn here, below)
                draw_cg = pair is not None and not (folder / c.cg_image).exists() and c.cg_image not in cg_assigned
                if draw_cg:
                    cg_assigned.add(c.cg_image)
                jobs.append((c, pkey, pair, state, draw_cg))
                continue
        before = _listing(folder) if pkey else set()
        if pair is not None and pair["pts"] is None:   # as the pair's first case computes them
            pm, pp = pair["models"]
            pair["pts"] = _pair_points(pm, pp)
        _draw_case(c, spec, design, design_fn, design_reason, folder, plots, pair,
                   draw_cg=pair is not None and not (folder / c.cg_image).exists())
        if pkey:
            store_pages(pkey, folder, _stored_names(c, folder, _listing(folder) - before))
        bar.step(m.id)

    ikey = page_key({"kind": "index", "spec": spec_doc, "cases": case_keys}) if page_cache and all(case_keys) else None
    hit = read_pages(ikey, folder) if ikey else None
    index_cached = hit is not None and isinstance(hit[0], list)
    index_done = False
    if jobs:   # the cases' pages on the workers, longest first; the index figures here meanwhile
        def index_now():
            if index_cached:
                return None
            before = _listing(folder)
            return _index_figures(cases, spec, folder, plots), _listing(folder) - before

        drawn_index, by_case = _draw_parallel(jobs, spec, design, workers, bar, index_now)
        index_done = drawn_index is not None
        for (c, pkey, pair, state, draw_cg), (files, fields) in zip(jobs, by_case):
            for name in sorted(files):
                with open(folder / name, "wb") as fh:
                    fh.write(files[name])
            for k, v in fields.items():
                setattr(c, k, v)
        for (c, pkey, pair, state, draw_cg), (files, fields) in zip(jobs, by_case):
            if pkey:
                store_pages(pkey, folder, _stored_names(c, folder, set(files)))
    if index_cached:
        figures = [(str(cap), str(name)) for cap, name in hit[0]]
    elif index_done:
        figures, index_names = drawn_index
        if ikey:
            store_pages(ikey, folder, index_names, extra=[list(f) for f in figures])
    else:
        before = _listing(folder)
        figures = _index_figures(cases, spec, folder, plots)
        if ikey:
            store_pages(ikey, folder, _listing(folder) - before, extra=[list(f) for f in figures])
    index = pages._index_page(cases, spec, design, design_reason if design_fn is None else "", figures)
    _write(folder / "index.html", _render_html("fbwhq handling-qualities report", index, generator=True))
    _write(folder / "index.md", _render_md(index))
    bar.step("index")


def _build_pool(targets, models, folder: Path, spec, design: bool, bar: _Progress, page_cache: bool, workers: int,
                robust: bool, design_fn, design_reason: str, bundled: dict, seed_ids) -> None:
    """:func:`_build` as one schedule on one pool of ``workers`` processes (issue 16).

    The designs not in the design cache are started first (the longest by the run times recorded beside
    the design cache first, :func:`fbwhq.report.campaign.design_order`; else in case order), before this process analyses
    and grades the cases; a case's page is looked up in the page cache, or queued for drawing, as soon as
    its design is known; the index figures are one more drawing job. A free worker takes the next design
    if one is left, else the drawing job with the most figures. A drawn page's files are written when it
    comes back (while the workers draw on), its page-cache entry with them, or at the end where the entry
    waits for its pair's c.g. figure (drawn with the partner's page): the same bytes, manifest and
    page-cache entries as :func:`_build`.
    """
    import shutil  # noqa: PLC0415

    from ..executors import blas_threads  # noqa: PLC0415
    from .campaign import (_Schedule, _design_one, _future_result, _plan, _spec_doc, _stand_in,  # noqa: PLC0415
                           design_order, page_key, read_pages, store_pages, write_run_times)
    from .campaign import _write as _write_design  # noqa: PLC0415

    n = len(models)
    stage = tempfile.mkdtemp(prefix="fbwhq-pages-")
    sched = _Schedule(workers)
    _LAST_TIMELINE[:] = []
    sb = _ScheduleBar(bar, sched)
    try:
        with sched, blas_threads(1):   # this process's BLAS too: one busy process per core
            results: list = [None] * n
            known = [design_fn is None] * n
            if design_fn is not None:   # as prefetch_designs -> design_all asks for them
                partners, dfolder, dkeys, results, todo = _plan(models, None, target="level1", method="auto",
                                                                margin=None, spec=None, robust=robust, cache=True,
                                                                cache_folder=None)
                for i in range(n):
                    known[i] = results[i] is not None
                sb.designs_total = len(todo)

                def design_done(i):
                    def on_done(fut):
                        r = _future_result(fut)
                        results[i] = r
                        known[i] = True
                        if isinstance(r, dict):
                            _write_design(dfolder, dkeys[i], models[i].id, r)
                        sb.design_done()
                        ready(i)
                    return on_done

                for rank, i in enumerate(design_order(models, todo, robust, dfolder)):   # longest expected first
                    sched.add("design", models[i].id, _design_one,
                              (models[i], partners[i], "level1", "auto", None, None, bool(robust)),
                              rank=(0, rank), on_done=design_done(i))
                sched.pump()   # the workers start (and import the solvers) while this process grades

            cases = _make_cases(targets, models, spec, bundled)
            pair_cache: dict = {}
            pairs = [_case_pair(c, cases, pair_cache, bundled, seed_ids) for c in cases]
            spec_doc = _spec_doc(spec) if page_cache else ""
            case_keys: list = [None] * n
            settled = [False] * n
            jobs: dict = {}        # case index -> (c, pkey, pair, state, draw_cg)
            drawn: dict = {}       # case index -> (files, fields)
            cg_assigned: set = set()
            index: dict = {"queued": False, "result": None}

            stored: set = set()    # case indices whose page-cache entry is written

            def put_page(i):   # a drawn page's files into the folder, its fields onto its case
                files, fields = drawn[i]
                for name in sorted(files):
                    with open(folder / name, "wb") as fh:
                        fh.write(files[name])
                for k, v in fields.items():
                    setattr(cases[i], k, v)

            def store_page(i):   # its page-cache entry (with the pair's c.g. figure: see _stored_names)
                c, pkey = jobs[i][0], jobs[i][1]
                if pkey:
                    store_pages(pkey, folder, _stored_names(c, folder, set(drawn[i][0])))
                stored.add(i)

            def page_done(i):
                def on_done(fut):
                    drawn[i] = fut.result()   # a drawing that failed fails the build (the workers are stopped)
                    # written now, while the workers draw the next pages (not in the run's last seconds);
                    # the entry waits where the pair's c.g. figure is still to come from the partner's page
                    put_page(i)
                    c = cases[i]
                    if not c.cg_image or (folder / c.cg_image).exists():
                        store_page(i)
                    sb.page_done(cases[i].model.id)
                return on_done

            def index_done(fut):
                index["result"] = fut.result()
                sb.draw()

            def queue_index():
                if not index["queued"]:
                    index["queued"] = True
                    sched.add("index", "index", _index_job, ([c.assessment for c in cases], spec, stage),
                              rank=(1, -_index_cost(cases), n), on_done=index_done, cost=_index_cost(cases))

            def ready(i):   # case i's design is known: its page from the cache, or a drawing job
                c = cases[i]
                if design:
                    fn = None if design_fn is None else _stand_in(design_fn, {id(c.model): results[i]}, robust)
                    state, apply = _design_state(c, fn, design_reason)
                else:
                    state, apply = ["off"], None
                pkey = None
                if page_cache:
                    pkey = page_key(_page_doc(c, spec_doc, design, state))
                    hit = read_pages(pkey, folder)
                    if hit is not None:
                        if apply is not None:
                            apply(c)
                        case_keys[i], settled[i] = pkey, True
                        sb.page_done(c.model.id)
                        return
                case_keys[i], settled[i] = pkey, True
                pair = pairs[i]
                draw_cg = pair is not None and not (folder / c.cg_image).exists() and c.cg_image not in cg_assigned
                if draw_cg:
                    cg_assigned.add(c.cg_image)
                jobs[i] = (c, pkey, pair, state, draw_cg)
                sched.add("page", c.model.id, _draw_job, (c, spec, design, pair, state, draw_cg, stage),
                          rank=(1, -_job_cost(jobs[i]), i), on_done=page_done(i), cost=_job_cost(jobs[i]))
                queue_index()   # a page drawn: the index key misses (its figures drawn meanwhile)

            if not page_cache:
                queue_index()
            for i in range(n):
                if known[i]:
                    ready(i)
            sched.pump()
            sb.draw()
            while sched.active:
                sched.wait()
                sb.draw()
            # every page is known now; the index from its cache entry if nothing was drawn and it is stored
            ikey = page_key({"kind": "index", "spec": spec_doc, "cases": case_keys}) if page_cache and all(case_keys) else None
            hit = read_pages(ikey, folder) if ikey else None
            index_cached = hit is not None and isinstance(hit[0], list)
            if not index_cached and index["result"] is None:
                queue_index()
                while sched.active:
                    sched.wait()
        _LAST_TIMELINE[:] = sched.timeline
        if design_fn is not None:   # each design's wall time (its worker's clock), to order the next campaign
            ids = {models[i].id: i for i in todo} if len({m.id for m in models}) == n else {}
            write_run_times(dfolder, models, {ids[t["label"]]: t["end"] - t["start"] for t in sched.timeline
                                              if t["kind"] == "design" and t["label"] in ids}, robust)
        for i in sorted(set(drawn) - stored):   # the entries that waited for their pair's c.g. figure
            store_page(i)
        if index_cached:
            figures = [(str(cap), str(name)) for cap, name in hit[0]]
        else:
            figures, files = index["result"]
            for name in sorted(files):
                with open(folder / name, "wb") as fh:
                    fh.write(files[name])
            if ikey:
                store_pages(ikey, folder, set(files), extra=[list(f) for f in figures])
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    index_page = pages._index_page(cases, spec, design, design_reason if design_fn is None else "", figures)
    _write(folder / "index.html", _render_html("fbwhq handling-qualities report", index_page, generator=True))
    _write(folder / "index.md", _render_md(index_page))
    sb.page_done("index")


class _ScheduleBar:
    """The one-pool build's progress: the report's callback after each page and the index (as
    :class:`_Progress`), and on a terminal one line naming what the workers are doing, with an ETA:
    ``report [#####.....] 7/20 pages, 12/18 designs  working on design 1d, page 2e  ETA 25s``."""

    def __init__(self, bar: _Progress, sched):
        self.bar, self.sched = bar, sched
        self.pages = 0
        self.designs = 0
        self.designs_total = 0

    def design_done(self) -> None:
        self.designs += 1
        self.draw()

    def page_done(self, label: str) -> None:
        self.pages += 1
        self.bar.done = self.pages
        if self.bar.callback is not None:
            self.bar.callback(self.pages, self.bar.total, label)
        self.draw(final=self.pages >= self.bar.total)

    def eta(self) -> str:
        """Seconds left: the tasks queued, running and still to come (a page per design not back yet, the
        index), at the mean wall time per design and per figure of the tasks ended so far, over the workers."""
        tl = self.sched.timeline
        des = [t["end"] - t["start"] for t in tl if t["kind"] == "design"]
        figs = [(t["end"] - t["start"]) / max(t["cost"], 1.0) for t in tl if t["kind"] != "design"]
        if not des and not figs:
            return "ETA --"
        per_design = sum(des) / len(des) if des else 6.0 * sum(figs) / len(figs)
        per_fig = sum(figs) / len(figs) if figs else per_design / 6.0
        left = 0.0
        for kind, _label, cost in self.sched.queued():
            left += per_design if kind == "design" else per_fig * cost
        for kind, label, run in self.sched.busy():
            left += max(0.0, (per_design if kind == "design" else per_fig * 6.0) - run)
        left += (self.designs_total - self.designs) * per_fig * 6.0   # their pages, to come
        left /= max(1, self.sched.workers)
        m, s = divmod(int(math.ceil(left)), 60)
        return f"ETA {m}m{s:02d}s" if m else f"ETA {s}s"

    def draw(self, final: bool = False) -> None:
        if not self.bar.bar:
            return
        width = 24
        k = int(round(width * self.pages / max(self.bar.total, 1)))
        busy = [f"{kind} {label}" if kind != "index" else "index" for kind, label, _ in self.sched.busy()]
        names = ", ".join(busy[:3]) + (", ..." if len(busy) > 3 else "")
        des = f", {self.designs}/{self.designs_total} designs" if self.designs_total else ""
        sys.stderr.write(f"\rreport [{'#' * k}{'.' * (width - k)}] {self.pages}/{self.bar.total} pages{des}  "
                         f"{('working on ' + names) if names else ('done' if final else ''):<40.40}  "
                         f"{'' if final else self.eta():<12}")
        if final:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _index_cost(cases) -> int:
    """Figures the index draws (as :func:`_index_figures` chooses them), the cost the schedule ranks it by."""
    graded = [c.assessment for c in cases if c.assessment is not None]
    if not graded:
        return 0
    n = sum(any(m in g.grades for g in graded) for m in ("phugoid", "short_period", "cap", "dutch_roll", "roll", "spiral"))
    for cat, cls in sorted({(g.category, g.aircraft_class) for g in graded}):
        sel = [g for g in graded if g.category == cat and g.aircraft_class == cls]
        n += any("dutch_roll" in g.values for g in sel) + any("cap" in g.values for g in sel)
    return n


def _index_job(assessments, spec, stage: str):
    """In a worker: the index's across-case figures; returns ``([(caption, file name)], {name: bytes})``."""
    from types import SimpleNamespace  # noqa: PLC0415

    from .. import plots  # noqa: PLC0415

    folder = Path(tempfile.mkdtemp(prefix="index-", dir=stage))
    figures = _index_figures([SimpleNamespace(assessment=a) for a in assessments], spec, folder, plots)
    return figures, {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


def _pair_points(pm, pp) -> list:
    """The manoeuvre points of a c.g. pair, exact and the paper's (shown on both cases' pages)."""
    from ..manoeuvre import manoeuvre_points  # noqa: PLC0415

    return manoeuvre_points(pm, pp, method="exact") + manoeuvre_points(pm, pp, method="paper")


def _stored_names(c: _Case, folder: Path, names: set[str]) -> set[str]:
    """The files of a case's page-cache entry: what its drawing wrote, and the pair's c.g. figure."""
    names = set(names)
    if c.cg_image:
        names |= {n for n in (c.cg_image, Path(c.cg_image).with_suffix(".svg").name) if (folder / n).exists()}
    return names


def _draw_case(c: _Case, spec, design: bool, design_fn, design_reason: str, folder: Path, plots, pair,
               draw_cg: bool) -> None:
    """Draw one case's figures and write its pages into ``folder`` (``pair``: its c.g. pair's entry,
    points computed; ``draw_cg``: this case draws the pair's c.g. figure)."""
    m = c.model
    if pair is not None:
        c.points = pair["pts"]
        if draw_cg:   # drawn once per pair (or copied with the partner's page)
            lo_m, hi_m, cg_range = pair["cg"]
            plots.save_figure(plots.root_locus_cg_plot(lo_m, hi_m, c.points, cg_range), folder / c.cg_image)
    # s-plane, with the Dutch-roll level regions the case is graded against
    regions = None
    if c.assessment is not None and "dutch_roll" in c.assessment.grades:
        regions = plots.splane_regions(c.assessment.grades["dutch_roll"].bounds, "Dutch roll")
    fig = plots.splane_plot(c.analysis, regions=regions, title=f"Case {m.id}: open-loop poles")
    plots.save_figure(fig, folder / f"{c.slug}-splane.png")
    if design:
        _run_design(c, design_fn, design_reason, folder, plots)
    page = pages._case_page(c, spec, design)
    _write(folder / f"{c.slug}.html", _render_html(f"fbwhq report: case {m.id}", page))
    _write(folder / f"{c.slug}.md", _render_md(page))


#: What a worker hands back of the case it drew (beside the files): the fields the index reads.
_CASE_FIELDS = ("points", "design", "design_note", "design_lines", "equivalent_images")


def _draw_job(c: _Case, spec, design: bool, pair, state, draw_cg: bool, stage: str):
    """In a worker: draw one case into a private folder under ``stage``; returns ``({name: bytes},
    {field: value})``. ``state``: the design as :func:`_design_state` gives it (result, error, none)."""
    from .. import plots  # noqa: PLC0415

    folder = Path(tempfile.mkdtemp(prefix=f"{c.slug}-", dir=stage))
    if pair is not None and pair["pts"] is None:
        pair = dict(pair, pts=_pair_points(*pair["models"]))
    design_fn, reason = None, ""
    if design:
        kind, val = state[0], state[1]
        if kind == "result":
            from .campaign import _Stored  # noqa: PLC0415

            def design_fn(*a, **k):
                return _Stored(val)
        else:   # "none": its reason; "error": the note of the design that failed (as _run_design writes it)
            reason = val
    _draw_case(c, spec, design, design_fn, reason, folder, plots, pair, draw_cg)
    files = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    return files, {k: getattr(c, k) for k in _CASE_FIELDS}


def _job_cost(job) -> int:
    """Rough drawing cost of a job (figures it draws), to start the longest first."""
    c, _pkey, pair, state, draw_cg = job
    n = 1 + int(draw_cg) + int(pair is not None and pair["pts"] is None)
    if state and state[0] == "result":
        d = state[1]
        eq = d.get("equivalent") if isinstance(d, dict) else None
        n += 2 + int(bool(d.get("responses"))) + (2 if isinstance(eq, dict) else 0)
    return n


def _draw_parallel(jobs: list, spec, design: bool, workers: int, bar: _Progress, meanwhile):
    """Draw ``jobs`` on ``workers`` processes (longest first), run ``meanwhile()`` here while they
    work; returns (what ``meanwhile`` returned, [(files, fields)] in the order of ``jobs``)."""
    import concurrent.futures  # noqa: PLC0415
    import shutil  # noqa: PLC0415

    from ..executors import process_pool  # noqa: PLC0415

    order = sorted(range(len(jobs)), key=lambda i: -_job_cost(jobs[i]))   # stable: ties in case order
    stage = tempfile.mkdtemp(prefix="fbwhq-pages-")
    out: list = [None] * len(jobs)
    try:
        # an error, Ctrl-C or SIGTERM terminates the workers: none keeps drawing for a build that is gone
        with process_pool(min(workers, len(jobs))) as ex:
            futs = {}
            for i in order:
                c, _pkey, pair, state, draw_cg = jobs[i]
                futs[ex.submit(_draw_job, c, spec, design, pair, state, draw_cg, stage)] = i
            extra = meanwhile()
            for f in concurrent.futures.as_completed(futs):
                i = futs[f]
                out[i] = f.result()
                bar.step(jobs[i][0].model.id)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return extra, out


def _index_figures(cases: list[_Case], spec, folder: Path, plots) -> list[tuple[str, str]]:
    """Draw the index's across-case figures; (caption, file name) in page order."""
    graded = [c.assessment for c in cases if c.assessment is not None]
    out: list[tuple[str, str]] = []
    if not graded:
        return out
    for m in ("phugoid", "short_period", "cap", "dutch_roll", "roll", "spiral"):
        if not any(m in g.grades for g in graded):
            continue
        fig = plots.level_ladder_plot(graded, m)
        name = f"ladder-{m.replace('_', '-')}.png"
        plots.save_figure(fig, folder / name)
        out.append((f"{pages._MODE_LABEL[m]} across cases against the level boundaries the cases are graded "
                    "against (sources in the figure's caption).", name))
    groups = sorted({(g.category, g.aircraft_class) for g in graded})
    for cat, cls in groups:
        sel = [g for g in graded if g.category == cat and g.aircraft_class == cls]
        if any("dutch_roll" in g.values for g in sel):
            fig = plots.dutch_roll_plane_plot(sel, spec, cat, aircraft_class=cls)
            name = f"dutch-roll-{cat}-{_slug(cls)}.png"
            plots.save_figure(fig, folder / name)
            out.append((f"Dutch roll ζd–ωnd plane, class {cls}, category {cat}: level regions of "
                        f"{spec.id} and the cases.", name))
        if any("cap" in g.values for g in sel):
            fig = plots.cap_plot(sel, spec, cat, aircraft_class=cls)
            name = f"cap-{cat}-{_slug(cls)}.png"
            plots.save_figure(fig, folder / name)
            out.append((f"CAP against ζsp, class {cls}, category {cat}: level boundaries of {spec.id} "
                        "and the cases.", name))
    return out


def _write(path: Path, text: str) -> None:
    # inside the temporary build folder: the folder as a whole is what is moved into place atomically
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)


# --------------------------------------------------------------------------- design

def _run_design(c: _Case, design_fn, reason: str, folder: Path, plots) -> None:
    if design_fn is None:
        c.design_note = reason
        return
    try:
        from ..seed.cases import cg_partner  # noqa: PLC0415

        res = design_fn(c.model, target="level1", method="auto", cg_partner=cg_partner(c.model))
        d = res.to_dict() if hasattr(res, "to_dict") else dict(res)
    except Exception as err:  # noqa: BLE001  (a design that fails is reported, not fatal)
        c.design_note = f"design failed: {type(err).__name__}: {err}"
        return
    c.design = d
    c.equivalent_images = _equivalent_figures(c, d, folder, plots)
    cl_modes = (d.get("closed_loop") or {}).get("modes") or {}
    closed = {k: np.array([complex(*e) for e in m["eigenvalues"]]) for k, m in cl_modes.items()}
    if not closed and d.get("A_cl") is not None:
        closed = np.linalg.eigvals(np.asarray(d["A_cl"], dtype=float))
    if len(closed):
        fig = plots.splane_plot(c.analysis, closed, title=f"Case {c.model.id}: open-loop (×) and closed-loop (○) poles")
        plots.save_figure(fig, folder / f"{c.slug}-design-splane.png")
        c.design_lines.append(("splane", f"{c.slug}-design-splane.png"))
    if isinstance(d.get("loop_at_inputs"), dict):   # a design run here and one from the cache or a worker alike
        try:  # Bode and Nichols of each loop broken at an actuator input, margins marked (issue 17)
            plots.save_figure(plots.loop_plots(d, title=f"Case {c.model.id}: loops broken at the actuator inputs"),
                              folder / f"{c.slug}-design-loops.png")
            c.design_lines.append(("loops", f"{c.slug}-design-loops.png"))
        except Exception as err:  # noqa: BLE001  (a plot that fails is reported, not fatal)
            c.design_lines.append(("note", f"loop plots not drawn: {type(err).__name__}: {err}"))
    resp = d.get("responses")
    if resp:
        try:
            fig = _steps_figure(plots, resp)
            plots.save_figure(fig, folder / f"{c.slug}-design-steps.png")
            c.design_lines.append(("steps", f"{c.slug}-design-steps.png"))
        except (KeyError, TypeError, ValueError, IndexError) as err:
            c.design_lines.append(("note", f"step responses not drawn: {err}"))


def _steps_figure(plots, resp: dict):
    """The design's step responses, one panel per channel (open loop dashed, closed loop solid).
    The Agg canvas is attached before the layout, so that the layout and the PNG drawing share one
    renderer and its text-metrics cache (the same bytes as a layout on a throwaway renderer)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415
    from matplotlib.figure import Figure  # noqa: PLC0415

    chans = list(resp.values())
    fig = Figure(figsize=(7.0, 2.6 * len(chans)))
    FigureCanvasAgg(fig)
    axs = np.atleast_1d(fig.subplots(len(chans), 1))
    for ax, ch in zip(axs, chans):
        pair = {f"open loop{'' if ch['open']['stable'] else ' (unstable)'}": (ch["t"], ch["open"]["y"]),
                "closed loop": (ch["t"], ch["closed"]["y"])}
        plots.step_plot(pair, ax=ax, ylabel=ch["label"].split(" to ")[0] + " per rad", title=ch["label"])
    plots.fixed_tight_layout(fig, axs, len(chans), 1)   # tight_layout's places, from the texts measured once
    return fig


def _tau_limits(eq: dict) -> dict:
    """``{axis: (Level 1 largest equivalent time delay [s], the delay spec's name)}`` of a design's
    ``equivalent`` document, for the LOES fit plot's marks (pitch and roll where graded)."""
    lims = {}
    for ax, key in (("pitch", "time_delay_pitch"), ("roll", "time_delay_roll")):
        g = (eq.get("details") or {}).get(key) or {}
        l1 = ((g.get("bounds") or {}).get("1") or [{}])[0]
        if l1.get("max") is not None:
            lims[ax] = (l1["max"], eq.get("delay_spec") or "")
    return lims


def _equivalent_figures(c: _Case, d: dict, folder: Path, plots) -> dict:
    """Draw the design's LOES fit plot and its bandwidth chart (issue 12) into ``folder``; returns
    what :func:`fbwhq.report.pages.equivalent_section` shows: file names, the bandwidth sentence, notes."""
    eq = d.get("equivalent")
    out: dict = {"notes": []}
    if not isinstance(eq, dict):
        return out
    try:
        lims = _tau_limits(eq)
        fig = plots.loes_fit_plot(eq.get("fits") or {}, title=f"Case {c.model.id} design: equivalent low-order systems",
                                  tau_limits=lims)
        plots.save_figure(fig, folder / f"{c.slug}-loes.png")
        out["loes"] = f"{c.slug}-loes.png"
    except Exception as err:  # noqa: BLE001  (a plot that fails is reported, not fatal)
        out["notes"].append(f"LOES fit plot not drawn: {type(err).__name__}: {err}")
    bw = eq.get("bandwidth")
    if isinstance(bw, dict):
        cat = d.get("category") or getattr(c.model.condition, "effective_category", None)
        cls = d.get("aircraft_class") or d.get("class") or getattr(c.model.condition, "aircraft_class", None)
        try:
            from ..criteria import load_spec  # noqa: PLC0415
            from .. import equivalent  # noqa: PLC0415  (also registers the quantities mil-std-1797a names)

            spec = load_spec("mil-std-1797a")
            mine = [b for b in spec.boundaries if b.mode == "pitch_bandwidth" and b.applies_to(cls, cat)]
            if mine and bw.get("omega_bw") is not None and bw.get("tau_p") is not None:
                g = equivalent.grade_boundaries(spec, {"omega_bw_theta": bw["omega_bw"], "tau_p": bw["tau_p"]},
                                                cls, cat).get("pitch_bandwidth") or {}
                out["bandwidth_text"] = (f"On the {spec.id} chart for Category {cat}: Level {g.get('level')}"
                                         + (f" ({g['reason']})" if g.get("reason") else "")
                                         + f" (curves: {mine[0].source}; {mine[0].note}).")
            elif mine:
                out["bandwidth_text"] = f"Not graded on the {spec.id} chart: " + "; ".join(bw.get("reasons") or [])
            else:
                out["bandwidth_text"] = (f"{spec.id} carries no Category {cat} bandwidth boundary (only Category A was "
                                         "found, via Regan BandwidthCrit.m): the point is drawn on the Category A "
                                         "curves for reference only and is not graded.")
            fig = plots.bandwidth_plot(bw, spec, cat, aircraft_class=cls)
            plots.save_figure(fig, folder / f"{c.slug}-bandwidth.png")
            out["bandwidth"] = f"{c.slug}-bandwidth.png"
        except Exception as err:  # noqa: BLE001
            out["notes"].append(f"bandwidth chart not drawn: {type(err).__name__}: {err}")
    return out
