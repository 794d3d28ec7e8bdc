"""Design many cases at once: on all cores, cached by the content of their inputs, with progress.

:func:`design_all` runs ``fbwhq.design.design(model, target, method, cg_partner=...)`` for a list
of models and returns each result as the JSON dict of ``DesignResult.to_dict()`` (or the error):

* **parallel**: the cases not in the cache are designed in a local process pool, one case per task,
  on ``workers`` processes (default: every core, ``os.cpu_count()``);
* **cached**: each result is stored under the SHA-256 of everything it depends on: the model and
  its c.g. partner (their model-file dicts: matrices, states, inputs, condition, limits), the
  spec's content, the target, method and margin, the fbwhq version and the hash of the package's own files
  (:func:`code_hash`: every source and data file under ``fbwhq/``, so a changed algorithm never gets an
  earlier design back from the cache). The folder is
  ``cache_dir()``: the one given (``--cache DIR``, :func:`use_cache`), else ``$FBWHQ_CACHE_DIR``,
  else ``$XDG_CACHE_HOME/fbwhq/designs`` (``~/.cache/fbwhq/designs``). Entries are written
  atomically (temporary file + ``os.replace``); an entry that cannot be read, or whose recorded
  key differs, is ignored and rewritten. Failed designs are not cached;
* **progress**: a one-line bar on stderr naming the cases being designed, with done/total and an
  ETA (from the mean time per case so far and the number of workers), shown only on a terminal or
  when asked (``progress=True``); a callable ``progress(done, total, label)`` is called instead.

:func:`prefetch_designs` wraps this for :func:`fbwhq.report.build.build_report`: it designs every
case up front and returns a function with the signature of ``fbwhq.design.design`` that hands
back the stored results, so that the report's per-case code is unchanged.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import hashlib
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Callable

from .._io import atomic_write
from .._io import elapsed_notice  # noqa: F401  (moved to fbwhq._io, issue 16: `fbwhq design` imports no report code)
from .._version import __version__

__all__ = ["design_all", "prefetch_designs", "design_key", "code_hash", "cache_dir", "use_cache", "CACHE_FORMAT",
           "PAGE_FORMAT", "page_cache_dir", "page_key", "read_pages", "store_pages"]

#: Bumped when the stored layout changes (part of every key).
CACHE_FORMAT = 1
_override: list = []


def cache_dir(explicit=None) -> Path:
    """The design cache folder: ``explicit``, else the one set by :func:`use_cache`, else
    ``$FBWHQ_CACHE_DIR``, else ``$XDG_CACHE_HOME/fbwhq/designs`` (default ``~/.cache``)."""
    if explicit is not None:
        return Path(explicit)
    if _override:
        return Path(_override[-1])
    env = os.environ.get("FBWHQ_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "fbwhq" / "designs"


@contextlib.contextmanager
def use_cache(folder):
    """Within the block, :func:`cache_dir` is ``folder`` (None: no change)."""
    if folder is None:
        yield
        return
    _override.append(os.fspath(folder))
    try:
        yield
    finally:
        _override.pop()


def _canonical(x):
    """JSON-ready copy for hashing and storing: numpy to Python, tuples to lists, floats exact."""
    if isinstance(x, dict):
        return {str(k): _canonical(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_canonical(v) for v in x]
    if hasattr(x, "tolist") and not isinstance(x, (str, bytes)):
        return _canonical(x.tolist())
    if isinstance(x, complex):
        return [x.real, x.imag]
    return x


class _NotPlain(Exception):
    """A value :func:`_json_copy` leaves to its reference (a subclass of str, int or float, or a type JSON refuses)."""


_PLAIN = (str, int, bool)


def _json_copy(x):
    """``json.loads(json.dumps(_canonical(x)))`` in one pass (issue 16: the design JSON of a campaign worker, about
    400 KB, was copied three times): the same containers (dicts with ``str(key)`` keys, lists for lists and tuples),
    numpy values through ``tolist()`` and complex numbers as ``[real, imag]``, as :func:`_canonical` makes them, and
    every leaf one that the JSON round trip gives back as it is (exactly a ``str``, ``int``, ``float`` -- NaN and
    the infinities included, written ``NaN`` / ``Infinity`` and read back -- ``bool`` or ``None``). Anything else
    (a subclass of those, which JSON turns into its base type, or a type it refuses) raises :class:`_NotPlain`, and
    :func:`_json_round_trip` takes the reference path. Tested against it (tests/test_campaign_json_copy.py)."""
    t = type(x)
    if t is float:
        # the JSON reader gives every NaN / infinity as its one constant object (json.decoder.NaN, PosInf, NegInf)
        if x != x:
            return json.decoder.NaN
        if math.isinf(x):
            return json.decoder.PosInf if x > 0 else json.decoder.NegInf
        return x
    if t in _PLAIN or x is None:
        return x
    if isinstance(x, dict):
        return {(k if type(k) is str else str(k)): _json_copy(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_copy(v) for v in x]
    if hasattr(x, "tolist") and not isinstance(x, (str, bytes)):
        return _json_copy(x.tolist())
    if isinstance(x, complex):
        return [_json_copy(x.real), _json_copy(x.imag)]
    raise _NotPlain(t.__name__)


def _json_round_trip_reference(x):
    """What a cache hit gives back: the JSON text of :func:`_canonical` read again."""
    return json.loads(json.dumps(_canonical(x)))


def _json_round_trip(x):
    """:func:`_json_round_trip_reference` of ``x`` (the same value, bit for bit), by :func:`_json_copy` where it
    applies; a value it leaves goes the reference way (which raises where JSON refuses it, as before)."""
    try:
        return _json_copy(x)
    except _NotPlain:
        return _json_round_trip_reference(x)


def _model_doc(model) -> dict | None:
    if model is None:
        return None
    from ..model import model_to_dict  # noqa: PLC0415

    return _canonical(model_to_dict(model))


def _spec_doc(spec) -> str:
    from ..criteria import load_spec  # noqa: PLC0415

    spec_obj = load_spec(spec) if isinstance(spec, (str, os.PathLike)) else spec
    return repr(spec_obj)


_CODE_HASH: list = []


def code_hash() -> str:
    """SHA-256 (hex) of the installed fbwhq package's files (``*.py`` sources and ``*.toml`` / ``*.md`` data under
    ``fbwhq/``, ``__pycache__`` excluded): relative path and bytes of each, in sorted order; computed once per
    process (about 30 ms)."""
    if not _CODE_HASH:
        root = Path(__file__).resolve().parent.parent
        h = hashlib.sha256()
        for p in sorted(root.rglob("*")):
            if p.is_file() and "__pycache__" not in p.parts and p.suffix in (".py", ".toml", ".md", ".json"):
                h.update(p.relative_to(root).as_posix().encode("utf-8") + b"\0")
                h.update(p.read_bytes())
        _CODE_HASH.append(h.hexdigest())
    return _CODE_HASH[0]


def design_key(model, partner=None, *, target="level1", method="auto", margin=None, spec="mil-f-8785c",
               robust=False, _spec_text=None) -> str:
    """SHA-256 (hex) of every input of one design (see the module docstring); ``_spec_text``: the spec's
    :func:`_spec_doc` when the caller has it already (a campaign loads the spec once)."""
    from ..design.result import DEFAULT_MARGIN  # noqa: PLC0415

    doc = {"format": CACHE_FORMAT, "version": __version__, "code": code_hash(), "model": _model_doc(model),
           "cg_partner": _model_doc(partner), "spec": _spec_doc(spec) if _spec_text is None else _spec_text,
           "target": target, "method": method,
           "margin": DEFAULT_MARGIN if margin is None else float(margin), "robust": bool(robust)}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _read(folder: Path, key: str):
    path = folder / f"{key}.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None  # missing or corrupted: designed again and rewritten
    if not isinstance(doc, dict) or doc.get("key") != key or not isinstance(doc.get("result"), dict):
        return None
    return doc["result"]


def _write(folder: Path, key: str, case: str, result: dict) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        text = json.dumps({"key": key, "case": case, "version": __version__, "result": result})
        atomic_write(folder / f"{key}.json", text, error=OSError)
    except OSError:
        pass  # a read-only or full cache folder costs the cache, not the design


def _design_one(model, partner, target, method, margin, spec, robust=False):
    """One design in a worker: the JSON dict, or ("error", type name, message)."""
    try:
        from ..design import design  # noqa: PLC0415

        kw = {} if margin is None else {"margin": margin}
        if spec is not None:
            kw["spec"] = spec
        res = design(model, target=target, method=method, cg_partner=partner, robust=bool(robust), **kw)
        d = res.to_dict() if hasattr(res, "to_dict") else dict(res)
        return _json_round_trip(d)  # exactly what a cache hit gives back
    except Exception as err:  # noqa: BLE001  (reported per case, like the report does)
        return ("error", type(err).__name__, str(err))


class _Bar:
    """One line on stderr: ``design [####....] 3/18  working on 2e, 3a  ETA 1m05s``."""

    def __init__(self, total: int, show, workers: int):
        self.total, self.done, self.workers = total, 0, max(1, workers)
        self.callback: Callable | None = show if callable(show) else None
        if show is None:
            try:
                show = bool(sys.stderr.isatty())
            except (AttributeError, ValueError):
                show = False
        self.show = bool(show) and self.callback is None and total > 0
        self.t0 = time.monotonic()
        self.designed = 0
        self.busy: list[str] = []

    def _eta(self) -> str:
        if not self.designed:
            return "ETA --"
        per = (time.monotonic() - self.t0) / self.designed  # wall time per designed case (workers overlap)
        left = (self.total - self.done) * per
        m, s = divmod(int(math.ceil(left)), 60)
        return f"ETA {m}m{s:02d}s" if m else f"ETA {s}s"

    def draw(self) -> None:
        if not self.show:
            return
        width = 24
        n = int(round(width * self.done / max(self.total, 1)))
        names = ", ".join(self.busy[:3]) + (", ..." if len(self.busy) > 3 else "")
        sys.stderr.write(f"\rdesign [{'#' * n}{'.' * (width - n)}] {self.done}/{self.total}  "
                         f"{('working on ' + names) if names else 'done':<34.34}  {self._eta():<12}")
        sys.stderr.flush()

    def step(self, label: str, designed: bool) -> None:
        self.done += 1
        self.designed += int(designed)
        if label in self.busy:
            self.busy.remove(label)
        if self.callback is not None:
            self.callback(self.done, self.total, label)
        self.draw()

    def close(self) -> None:
        if self.show:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _plan(models, partners, *, target, method, margin, spec, robust, cache, cache_folder):
    """The campaign's design keys and cache hits: ``(partners, folder, keys, out, todo)`` (``out[i]`` the
    stored result or None, ``todo`` the indices to design, in input order)."""
    models = list(models)
    if partners is None:
        from ..seed.cases import cg_partner  # noqa: PLC0415

        partners = [cg_partner(m) for m in models]
    partners = list(partners)
    folder = cache_dir(cache_folder)
    spec_key = "mil-f-8785c" if spec is None else spec
    spec_text = _spec_doc(spec_key)   # loaded once for all the keys
    keys = [design_key(m, p, target=target, method=method, margin=margin, spec=spec_key, robust=robust,
                       _spec_text=spec_text)
            for m, p in zip(models, partners)]
    out: list = [None] * len(models)
    todo = []
    for i, k in enumerate(keys):
        hit = _read(folder, k) if cache else None
        if hit is not None:
            out[i] = hit
        else:
            todo.append(i)
    return partners, folder, keys, out, todo


def design_all(models, *, partners=None, target="level1", method="auto", margin=None, spec=None,
               workers=None, cache=True, cache_folder=None, progress=None, robust=False) -> list:
    """Design every model; results in input order (a JSON dict each, or ``("error", type name, message)``).

    Parameters
    ----------
    models : sequence of LinearModel
    partners : sequence of LinearModel or None, optional
        Each model's c.g. partner (default: ``fbwhq.seed.cases.cg_partner(model)``).
    target, method, margin, spec, robust :
        As for :func:`fbwhq.design.design` (None: its defaults; ``robust`` False: the nominal design, the
        library's default; the command line's ``fbwhq report --design`` passes True, as ``fbwhq design`` does).
    workers : int, optional
        Processes (default ``os.cpu_count()``); 1 designs in this process. The pool's workers run BLAS on
        one thread each and are terminated on an error or Ctrl-C (:func:`fbwhq.executors.process_pool`).
    cache : bool
        Read and write the design cache (:func:`cache_dir`, or ``cache_folder``).
    progress : None, bool or callable
        None: a bar on stderr when it is a terminal; True/False: on/off; a callable
        ``progress(done, total, label)`` instead of the bar.
    """
    models = list(models)
    partners, folder, keys, out, todo = _plan(models, partners, target=target, method=method, margin=margin,
                                              spec=spec, robust=robust, cache=cache, cache_folder=cache_folder)
    workers = int(workers or os.cpu_count() or 1)
    bar = _Bar(len(models), progress, min(workers, max(len(todo), 1)))
    for i in range(len(models)):
        if out[i] is not None:
            bar.step(models[i].id, designed=False)

    def finish(i, res):
        out[i] = res
        if cache and isinstance(res, dict):
            _write(folder, keys[i], models[i].id, res)
        bar.step(models[i].id, designed=True)

    args = (target, method, margin, spec, bool(robust))
    try:
        if workers <= 1 or len(todo) <= 1:
            for i in todo:
                bar.busy = [models[i].id]
                bar.draw()
                finish(i, _design_one(models[i], partners[i], *args))
        else:
            from ..executors import process_pool  # noqa: PLC0415

            with process_pool(min(workers, len(todo))) as ex:   # terminated on an error or Ctrl-C
                futs = {}
                for i in todo:
                    futs[ex.submit(_design_one, models[i], partners[i], *args)] = i
                bar.busy = [models[i].id for i in todo]
                bar.draw()
                for f in concurrent.futures.as_completed(futs):
                    i = futs[f]
                    finish(i, _future_result(f))
    finally:
        bar.close()
    return out


def _future_result(f):
    """A design future's result, or the error of a worker that died, as a design error."""
    try:
        return f.result()
    except Exception as err:  # noqa: BLE001  (a worker that died)
        return ("error", type(err).__name__, str(err))


class _Stored:
    """A design result handed back from the campaign: what ``to_dict()`` gave."""

    def __init__(self, d: dict):
        self._d = d

    def to_dict(self) -> dict:
        return self._d


def prefetch_designs(design_fn, models, *, progress=None, workers=None, cache=True, cache_folder=None, robust=False):
    """Design ``models`` with :func:`design_all` and return a stand-in for ``design_fn``.

    The stand-in takes the arguments of ``fbwhq.design.design`` and, for a model of the list and
    the prefetched target and method (``level1``, ``auto``), returns the stored result (an
    object with ``to_dict()``) or raises the stored error (an exception of the same type name and
    message); anything else is
    passed to ``design_fn``. ``design_fn`` None: returned as it is.
    """
    if design_fn is None:
        return None
    models = list(models)
    results = design_all(models, progress=progress, workers=workers, cache=cache, cache_folder=cache_folder,
                         robust=robust)
    return _stand_in(design_fn, {id(m): r for m, r in zip(models, results)}, robust)


def _stand_in(design_fn, by_id: dict, robust: bool):
    """The function :func:`prefetch_designs` returns: the results of ``by_id`` (``id(model)`` -> a result
    dict or an error tuple) for the prefetched target and method, ``design_fn`` for anything else."""

    def stand_in(model, target="level1", method="auto", **kw):
        r = by_id.get(id(model))
        if (r is None or target != "level1" or method != "auto" or set(kw) - {"cg_partner", "robust"}
                or bool(kw.get("robust", robust)) != bool(robust)):
            return design_fn(model, target=target, method=method, **kw)
        if isinstance(r, tuple):  # the worker's error, under its own type name (as the report prints it)
            raise type(r[1], (Exception,), {})(r[2])
        return _Stored(r)

    return stand_in


# --------------------------------------------------------------------------- report page cache (issue 16)

#: Bumped when the layout of a stored page entry changes (part of every page key).
PAGE_FORMAT = 1


def page_cache_dir(explicit=None) -> Path:
    """Where rendered report pages are kept: ``pages/`` inside :func:`cache_dir` (so ``--cache DIR``,
    ``$FBWHQ_CACHE_DIR`` and ``$XDG_CACHE_HOME`` move it with the designs)."""
    return cache_dir(explicit) / "pages"


def _matplotlib_version() -> str:
    """The installed matplotlib's version, read from its metadata (matplotlib itself is not imported)."""
    try:
        from importlib.metadata import version  # noqa: PLC0415

        return version("matplotlib")
    except Exception:  # noqa: BLE001  (not installed: pages are drawn, and fail, elsewhere)
        return "none"


def page_key(doc: dict) -> str:
    """SHA-256 (hex) of a rendered page's inputs: ``doc`` (what the caller's page is drawn from: the
    model-file dicts, the spec's content, slugs and links, the design result or its note) plus
    :data:`PAGE_FORMAT`, the fbwhq version, :func:`code_hash` and the matplotlib version."""
    full = {"format": PAGE_FORMAT, "version": __version__, "code": code_hash(),
            "matplotlib": _matplotlib_version(), "doc": _canonical(doc)}
    text = json.dumps(full, sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _entry_ok(name) -> bool:
    return isinstance(name, str) and name not in ("", ".", "..", "entry.json") and "/" not in name and "\\" not in name


def read_pages(key: str, dest: Path, *, folder=None):
    """A stored entry copied into ``dest``: returns its ``extra`` (a JSON value) and the file names, or
    None on a miss (no entry, a recorded key that differs, a file missing or whose SHA-256 differs:
    nothing is copied then). Each file is written with :func:`fbwhq._io.atomic_write`."""
    base = page_cache_dir(folder) / key
    try:
        doc = json.loads((base / "entry.json").read_text(encoding="utf-8"))
        if not isinstance(doc, dict) or doc.get("key") != key or not isinstance(doc.get("files"), dict):
            return None
        blobs = {}
        for name, digest in doc["files"].items():
            if not _entry_ok(name):
                return None
            data = (base / name).read_bytes()
            if hashlib.sha256(data).hexdigest() != digest:
                return None
            blobs[name] = data
    except (OSError, ValueError):
        return None
    for name in sorted(blobs):
        atomic_write(dest / name, blobs[name])
    return doc.get("extra"), sorted(blobs)


def store_pages(key: str, src: Path, names, extra=None, *, folder=None) -> bool:
    """Store the files ``names`` of folder ``src`` under ``key`` (each atomically, the index
    ``entry.json`` with their SHA-256 last, so a half-stored entry is a miss). A cache folder that
    cannot be written costs the cache, not the report: False then."""
    base = page_cache_dir(folder) / key
    try:
        base.mkdir(parents=True, exist_ok=True)
        files = {}
        for name in sorted(set(names)):
            if not _entry_ok(name):
                continue
            data = (Path(src) / name).read_bytes()
            atomic_write(base / name, data, error=OSError)
            files[name] = hashlib.sha256(data).hexdigest()
        atomic_write(base / "entry.json", json.dumps({"key": key, "version": __version__, "files": files,
                                                      "extra": _canonical(extra)}, sort_keys=True), error=OSError)
    except OSError:
        return False
    return True


# --------------------------------------------------------------------------- one pool for the campaign (issue 16)

#: Beside the design cache: how long each case's design took the last time it ran (tab-separated: the
#: model's id, its variant, ``robust`` or ``nominal``, seconds), so that a campaign starts the designs it
#: expects to be longest first. Only an ordering hint: a missing or unreadable file gives case order.
RUN_TIMES = "design-seconds.tsv"


def _run_time_key(model, robust: bool) -> str:
    return f"{model.id}\t{getattr(model, 'variant', None) or ''}\t{'robust' if robust else 'nominal'}"


def read_run_times(folder) -> dict:
    """``{key: seconds}`` of :data:`RUN_TIMES` in ``folder`` ({} when absent or unreadable)."""
    out = {}
    try:
        text = (Path(folder) / RUN_TIMES).read_text(encoding="utf-8")
    except (OSError, ValueError):
        return out
    for line in text.splitlines():
        parts = line.split("\t")
        if len(parts) == 4:
            try:
                out["\t".join(parts[:3])] = float(parts[3])
            except ValueError:
                continue
    return out


def design_order(models, todo, robust: bool, folder) -> list:
    """The indices ``todo`` in the order a campaign starts their designs: the longest recorded run time
    first (:data:`RUN_TIMES`), the cases without one after them, ties in the order given."""
    times = read_run_times(folder)
    return sorted(todo, key=lambda i: -times.get(_run_time_key(models[i], robust), -1.0))


def write_run_times(folder, models, seconds: dict, robust: bool) -> None:
    """Record ``seconds`` (index -> wall seconds of its design) in :data:`RUN_TIMES`, keeping the other
    entries; a folder that cannot be written costs the hint, not the campaign."""
    if not seconds:
        return
    times = read_run_times(folder)
    for i, sec in seconds.items():
        times[_run_time_key(models[i], robust)] = float(sec)
    text = "".join(f"{k}\t{v:.3f}\n" for k, v in sorted(times.items()))
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
        atomic_write(Path(folder) / RUN_TIMES, text, error=OSError)
    except OSError:
        pass


#: After a worker's first task of each kind (its first design, its first page: the imports and memos
#: those bring are then in memory), collect the garbage once and freeze what is left (``gc.freeze``):
#: the cyclic collector's full collections then walk only what later tasks allocate. A page's drawing
#: makes many cyclic objects (matplotlib figures), so full collections come often and, over the
#: half-million objects of a warm worker, took about 16 % of a page's CPU (18 pages in one process:
#: 4.5 of 32.7 CPU-s; with the heap frozen after the first page 2.3; session 9). Nothing that is
#: garbage when frozen is kept (collected first); objects frozen alive are the modules and memos a
#: worker keeps to its end anyway. Only in a worker process (never in the caller's own process).
#: False: the collector as Python sets it.
WORKER_GC_FREEZE = True
_FROZEN_AFTER: set = set()


def _settle_heap(fn) -> None:
    """In a pool worker, after its first task of function ``fn``: ``gc.collect()`` then ``gc.freeze()``
    (:data:`WORKER_GC_FREEZE`)."""
    import multiprocessing  # noqa: PLC0415

    if not WORKER_GC_FREEZE or fn in _FROZEN_AFTER or multiprocessing.parent_process() is None:
        return
    import gc  # noqa: PLC0415

    _FROZEN_AFTER.add(fn)
    gc.collect()
    gc.freeze()


def _timed(fn, *args):
    """In a worker: ``fn(*args)`` and when it ran: ``(result, start, end, cpu seconds, pid)`` (``time.monotonic``:
    one clock for every process of the machine); then :func:`_settle_heap`."""
    t0, c0 = time.monotonic(), time.process_time()
    res = fn(*args)
    _settle_heap(fn)
    return res, t0, time.monotonic(), time.process_time() - c0, os.getpid()


class _Schedule:
    """The campaign's tasks (designs, pages, index figures) on one process pool.

    At most ``workers`` tasks run at once; when one ends, the next is chosen among those added so far:
    the lowest ``rank`` first (the caller ranks designs before drawings, each longest expected first, then
    in the order of the cases). ``add`` may be called from a task's ``on_done`` (a case's page is added
    when its design returns). The pool (:func:`fbwhq.executors.process_pool`: BLAS on one thread per
    worker) is started with the first task, so a campaign that has nothing to compute starts no process;
    leaving the ``with`` block by an exception terminates the workers. ``timeline`` records each task:
    kind, label, start and end (seconds from the schedule's start, as the worker measured them), CPU
    seconds and the worker's pid.
    """

    def __init__(self, workers: int):
        self.workers = max(1, int(workers))
        self.pool = None
        self._cm = None
        self._queue: list = []
        self._seq = 0
        self.running: dict = {}
        self.timeline: list = []
        self.t0 = time.monotonic()

    def __enter__(self):
        return self

    def __exit__(self, et, ev, tb):
        if self._cm is not None:
            cm, self._cm, self.pool = self._cm, None, None
            return cm.__exit__(et, ev, tb)
        return False

    def _start(self):
        from ..executors import process_pool  # noqa: PLC0415

        self._cm = process_pool(self.workers)
        self.pool = self._cm.__enter__()

    def add(self, kind: str, label: str, fn, args: tuple, *, rank: tuple, on_done, cost: float = 1.0) -> None:
        """Queue ``fn(*args)`` (picklable); ``on_done(future)`` runs here when it has ended."""
        import heapq  # noqa: PLC0415

        self._seq += 1
        heapq.heappush(self._queue, (tuple(rank), self._seq, (kind, label, fn, args, on_done, float(cost))))

    @property
    def active(self) -> bool:
        return bool(self._queue or self.running)

    def queued(self) -> list:
        """``(kind, label, cost)`` of the tasks not started yet."""
        return [(t[0], t[1], t[5]) for _r, _s, t in self._queue]

    def pump(self) -> None:
        """Start queued tasks while a worker is free."""
        import heapq  # noqa: PLC0415

        while self._queue and len(self.running) < self.workers:
            _rank, _seq, task = heapq.heappop(self._queue)
            if self.pool is None:
                self._start()
            kind, label, fn, args, _on_done, _cost = task
            try:
                fut = self.pool.submit(_timed, fn, *args)
            except concurrent.futures.BrokenExecutor:   # a worker died: a new pool for what is left
                from ..executors import terminate_pool  # noqa: PLC0415

                terminate_pool(self.pool)
                self._start()
                fut = self.pool.submit(_timed, fn, *args)
            self.running[fut] = (task, time.monotonic())

    def wait(self) -> None:
        """Wait for a task to end, hand each ended one to its ``on_done``, start the next ones."""
        self.pump()
        if not self.running:
            return
        done, _ = concurrent.futures.wait(list(self.running), return_when=concurrent.futures.FIRST_COMPLETED)
        ended = [(fut, self.running.pop(fut)[0]) for fut in sorted(done, key=lambda f: self.running[f][1])]
        self.pump()   # the freed workers first: what on_done adds is chosen at the next end
        for fut, task in ended:
            kind, label, _fn, _args, on_done, cost = task
            if fut.exception() is None:
                _res, t0, t1, cpu, pid = fut.result()
                self.timeline.append({"kind": kind, "label": label, "start": t0 - self.t0, "end": t1 - self.t0,
                                      "cpu": cpu, "pid": pid, "cost": cost})
            on_done(_Unwrapped(fut))
        self.pump()

    def busy(self) -> list:
        """``(kind, label, seconds running)`` of the running tasks, oldest first."""
        now = time.monotonic()
        return [(t[0], t[1], now - s) for t, s in sorted(self.running.values(), key=lambda x: x[1])]


class _Unwrapped:
    """A finished future of :func:`_timed` seen as the future of the task itself."""

    def __init__(self, fut):
        self._f = fut

    def result(self):
        return self._f.result()[0]

    def exception(self):
        return self._f.exception()
