"""The campaign as one schedule (issue 16): designs, pages and index figures on one pool of processes.

Against the reference paths: the two phases of session 4 (``report_build._ONE_POOL = False``: every design
first, then the pages) and everything in this process (``workers=1``) give the same files, manifest and
page-cache entries; a design that fails is reported on its page as before; a drawing that fails fails the
build, and no worker of the pool is left running after any exception (checked by their pids).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import time
from pathlib import Path

import pytest

import fbwhq
from fbwhq.errors import FbwhqError
from fbwhq.executors import blas_threads, process_pool, single_threaded_worker, terminate_pool
from fbwhq.report import build_report, campaign
from fbwhq.report import build as report_build

FORK = multiprocessing.get_start_method() == "fork"


def _files(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def _pages(cache: Path) -> list:
    """The page cache's entries: each entry's files (bytes) and its index without the key (a key covers the
    design result, whose run times differ between two runs that design), in a fixed order."""
    out = []
    for e in sorted((cache / "pages").iterdir()):
        doc = json.loads((e / "entry.json").read_text(encoding="utf-8"))
        files = {f.name: f.read_bytes() for f in sorted(e.iterdir()) if f.name != "entry.json"}
        out.append((json.dumps({"files": doc["files"], "extra": doc["extra"]}, sort_keys=True), files))
    return sorted(out, key=lambda x: x[0])


def _timeless(x):
    """A design result without its run times (``seconds``, ``timings``, at any depth)."""
    if isinstance(x, dict):
        return {k: _timeless(v) for k, v in x.items() if k not in ("seconds", "timings")}
    if isinstance(x, list):
        return [_timeless(v) for v in x]
    return x


def _designs(cache: Path) -> dict:
    """The design cache's results by case, without their run times."""
    out = {}
    for p in cache.glob("*.json"):
        doc = json.loads(p.read_text(encoding="utf-8"))
        out[doc["case"]] = _timeless(doc["result"])
    return out


def _build(targets, out, cache, *, one_pool=True, **kw):
    report_build._ONE_POOL = one_pool
    try:
        with campaign.use_cache(cache):
            return build_report(targets, out, quiet=True, page_cache=True, **kw)
    finally:
        report_build._ONE_POOL = True


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:   # a zombie (ended, not reaped) is not running
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return True


def test_one_pool_gives_the_bytes_of_the_two_phases_and_of_one_process(tmp_path):
    """Robust designs of a c.g. pair (2e, 2f) and a textbook aircraft: the designs are the same numbers (BLAS
    on one thread in the workers; the design JSON apart from its run times), the report the same bytes and
    the page cache the same entries, cold and warm."""
    targets = ["2e", "2f", "b747-etkin-40kft"]
    kw = dict(design=True, robust=True)
    one = _build(targets, tmp_path / "one", tmp_path / "c1", workers=2, **kw)                   # one pool
    assert report_build._LAST_TIMELINE, "the designs and pages ran on the pool"
    kinds = {t["kind"] for t in report_build._LAST_TIMELINE}
    assert kinds == {"design", "page", "index"}
    serial = _build(targets, tmp_path / "serial", tmp_path / "c0", workers=1, **kw)             # this process
    phased = _build(targets, tmp_path / "phased", tmp_path / "c2", one_pool=False, workers=2, **kw)
    ref = _files(serial)
    assert any(n.endswith("-design-splane.png") for n in ref) and "cg-2e-2f.png" in ref
    # the loop figure of every designed case, whether the design ran here, on a worker or came from the cache
    assert {"2e-design-loops.png", "2f-design-loops.png"} <= set(ref)
    assert _files(one) == ref
    assert _files(phased) == ref
    d0, d1 = _designs(tmp_path / "c0"), _designs(tmp_path / "c1")
    assert {"2e", "2f"} <= set(d0) and sorted(d0) == sorted(d1)
    assert json.dumps(d0, sort_keys=True) == json.dumps(d1, sort_keys=True)
    assert _pages(tmp_path / "c1") == _pages(tmp_path / "c0") == _pages(tmp_path / "c2")
    # warm: every design and page from the caches; only a design that failed (not cached) is tried again
    failed = sorted(set(targets) - set(d1))
    warm = _build(targets, tmp_path / "warm", tmp_path / "c1", workers=2, **kw)
    assert sorted((t["kind"], t["label"]) for t in report_build._LAST_TIMELINE) == [("design", f) for f in failed]
    assert _files(warm) == ref


def _slow_error_design(model, partner, target, method, margin, spec, robust=False):
    """A stand-in design: an error for every case, case 1a after a pause (so that pages start meanwhile)."""
    if model.id == "1a":
        time.sleep(4.0)
    return ("error", "FbwhqError", f"{model.id}: no synthesis method produced a controller (on purpose)")


@pytest.mark.skipif(not FORK, reason="the patch reaches forked workers only")
def test_design_errors_reported_as_before_and_pages_start_while_designs_run(tmp_path, monkeypatch):
    monkeypatch.setattr(campaign, "_design_one", _slow_error_design)
    targets = ["1a", "1c", "2e", "2f"]
    one = _build(targets, tmp_path / "one", tmp_path / "c1", workers=2, design=True)
    tl = report_build._LAST_TIMELINE
    phased = _build(targets, tmp_path / "phased", tmp_path / "c2", one_pool=False, workers=2, design=True)
    assert _files(one) == _files(phased)
    text = (one / "2e.md").read_text(encoding="utf-8")
    assert "design failed: FbwhqError: 2e: no synthesis method produced a controller (on purpose)" in text
    # the schedule: designs first in case order (the first two handed to the two workers at once: which of them
    # starts first on its worker's clock is a race); the other cases' pages drawn while 1a's design runs
    designs = [t for t in tl if t["kind"] == "design"]
    assert {t["label"] for t in sorted(designs, key=lambda t: t["start"])[:2]} == {"1a", "1c"}
    end_1a = next(t["end"] for t in designs if t["label"] == "1a")
    assert any(t["kind"] in ("page", "index") and t["start"] < end_1a for t in tl)
    assert len({t["pid"] for t in tl}) == 2   # one pool of two workers did everything
    assert not list((tmp_path / "c1").glob("*.json"))   # failed designs are not cached
    # each design's run time is kept beside the cache: the next campaign starts 1a (the one that paused) first
    times = campaign.read_run_times(tmp_path / "c1")
    assert len(times) == 4 and times[f"1a\t{fbwhq.load_model('1a').variant}\tnominal"] >= 4.0
    models = [fbwhq.load_model(c) for c in targets]
    assert campaign.design_order(models, [0, 1, 2, 3], False, tmp_path / "c1")[0] == 0
    assert campaign.design_order(models[::-1], [0, 1, 2, 3], False, tmp_path / "c1")[0] == 3
    assert campaign.design_order(models, [1, 2, 3], False, tmp_path / "none") == [1, 2, 3]   # no record: case order


def _record_pid_and_wait(folder, label):
    Path(folder, f"{label}.pid").write_text(str(os.getpid()))
    time.sleep(15.0)
    Path(folder, f"{label}.finished").write_text("yes")


@pytest.mark.skipif(not FORK, reason="the patch reaches forked workers only")
def test_a_failing_drawing_stops_the_pool_no_worker_left(tmp_path, monkeypatch):
    marks = tmp_path / "marks"
    marks.mkdir()

    def draw(c, *a, **k):
        if c.model.id == "1b":
            deadline = time.monotonic() + 30
            while not list(marks.glob("*.pid")) and time.monotonic() < deadline:   # the other worker is busy
                time.sleep(0.05)
            Path(marks, "1b.failer").write_text(str(os.getpid()))
            raise FbwhqError(f"drawing {c.slug} failed on purpose")
        _record_pid_and_wait(marks, c.model.id)

    monkeypatch.setattr(report_build, "_draw_case", draw)   # inherited by the forked workers
    out = tmp_path / "out"
    with pytest.raises(Exception, match="drawing 1b failed on purpose"):
        _build(["1b", "1a"], out, tmp_path / "c", workers=2)
    pids = [int(p.read_text()) for p in list(marks.glob("*.pid")) + list(marks.glob("*.failer"))]
    assert len(pids) == 2
    assert not any(_alive(p) for p in pids)
    assert not list(marks.glob("*.finished"))            # terminated, not waited for
    assert not out.exists() and [p.name for p in tmp_path.iterdir() if p.name.startswith(".out.")] == []


def _sleeping_design(model, partner, target, method, margin, spec, robust=False):
    _record_pid_and_wait(os.environ["FBWHQ_TEST_MARKS"], model.id)
    return ("error", "FbwhqError", "not reached")


@pytest.mark.skipif(not FORK, reason="the patch reaches forked workers only")
def test_design_all_pool_is_terminated_on_an_error(tmp_path, monkeypatch):
    """``design_all``'s pool (session 3) waited for its workers; now it stops them (one helper for both pools)."""
    marks = tmp_path / "marks"
    marks.mkdir()
    monkeypatch.setenv("FBWHQ_TEST_MARKS", str(marks))
    monkeypatch.setattr(campaign, "_design_one", _sleeping_design)

    ms = [fbwhq.load_model(c) for c in ("2e", "2f")]
    real = campaign._Bar.draw

    def draw(self):
        real(self)
        deadline = time.monotonic() + 30
        while len(list(marks.glob("*.pid"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        raise KeyboardInterrupt   # as Ctrl-C once both workers are designing

    monkeypatch.setattr(campaign._Bar, "draw", draw)
    with pytest.raises(KeyboardInterrupt):
        campaign.design_all(ms, workers=2, cache_folder=tmp_path / "c", progress=False)
    pids = [int(p.read_text()) for p in marks.glob("*.pid")]
    assert len(pids) == 2 and not any(_alive(p) for p in pids)
    assert not list(marks.glob("*.finished"))


@pytest.mark.skipif(not FORK, reason="the patch reaches forked workers only")
def test_schedule_progress_names_the_work_and_gives_an_eta(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(campaign, "_design_one", _slow_error_design)
    seen = []
    with campaign.use_cache(tmp_path / "c"):
        build_report(["1a", "2e"], tmp_path / "a", design=True, workers=2, progress=lambda d, t, lab: seen.append((d, t, lab)))
    assert [d for d, _, _ in seen] == [1, 2, 3] and seen[-1] == (3, 3, "index") and {x[2] for x in seen[:2]} == {"1a", "2e"}
    assert capsys.readouterr().err == ""              # a callback replaces the bar
    with campaign.use_cache(tmp_path / "c2"):
        build_report(["1a", "2e"], tmp_path / "b", design=True, workers=2, progress=True)
    err = capsys.readouterr().err
    assert "working on design 1a" in err and "ETA" in err and "2/2 designs" in err
    assert "3/3 pages" in err and err.endswith("\n")


def test_blas_threads_set_and_restored_and_the_worker_initializer():
    import numpy  # noqa: F401  (its OpenBLAS loaded)

    from fbwhq.executors import _openblas_libraries

    libs = _openblas_libraries()
    if not libs:
        pytest.skip("no OpenBLAS found in this process (another BLAS or system)")
    before = [g() for _, _, g in libs]
    with blas_threads(1) as paths:
        assert paths == [p for p, _, _ in libs] and [g() for _, _, g in libs] == [1] * len(libs)
    assert [g() for _, _, g in libs] == before
    with process_pool(1) as ex:
        assert ex.submit(_worker_blas_threads).result() == [1] * len(libs)


def _worker_blas_threads():
    from fbwhq.executors import _openblas_libraries

    assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
    return [g() for _, _, g in _openblas_libraries()]


def test_terminate_pool_reaps_busy_workers(tmp_path):
    ex = __import__("concurrent.futures").futures.ProcessPoolExecutor(2, initializer=single_threaded_worker)
    futs = [ex.submit(_record_pid_and_wait, str(tmp_path), f"w{i}") for i in range(2)]
    deadline = time.monotonic() + 30
    while len(list(tmp_path.glob("*.pid"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    terminate_pool(ex)
    pids = [int(p.read_text()) for p in tmp_path.glob("*.pid")]
    assert len(pids) == 2 and not any(_alive(p) for p in pids)
    assert all(f.done() for f in futs) and not list(tmp_path.glob("*.finished"))
