"""The report's pages drawn on worker processes (issue 16): the same bytes as drawn in one process,
for any number of workers, with and without designs and the page cache; a failing worker leaves
no half-written report."""

from __future__ import annotations

import multiprocessing
from pathlib import Path

import pytest

from fbwhq.errors import FbwhqError
from fbwhq.report import build_report, campaign
from fbwhq.report import build as report_build


def _files(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


@pytest.fixture
def cache(tmp_path):
    with campaign.use_cache(tmp_path / "cache"):
        yield tmp_path / "cache"


def test_pages_drawn_on_two_workers_are_the_bytes_drawn_in_one_process(tmp_path, cache):
    # a c.g. pair (one shared c.g. figure, drawn by one worker) and a textbook aircraft
    targets = ["1a", "1b", "b747-etkin-40kft"]
    serial = build_report(targets, tmp_path / "serial", quiet=True)                 # the reference path
    one = build_report(targets, tmp_path / "one", quiet=True, workers=1)
    two = build_report(targets, tmp_path / "two", quiet=True, workers=2)
    ref = _files(serial)
    assert "cg-1a-1b.png" in ref and "cg-1a-1b.svg" in ref and "b747-etkin-40kft-splane.svg" in ref
    assert _files(one) == ref
    assert _files(two) == ref
    # the page cache filled by workers gives the same warm report, drawn by nobody
    cold = build_report(targets, tmp_path / "cold", quiet=True, page_cache=True, workers=2)
    assert _files(cold) == ref
    import fbwhq.plots as plots

    real, n = plots.save_figure, {"n": 0}
    plots.save_figure = lambda *a, **k: (n.__setitem__("n", n["n"] + 1), real(*a, **k))[1]
    try:
        warm = build_report(targets, tmp_path / "warm", quiet=True, page_cache=True, workers=2)
    finally:
        plots.save_figure = real
    assert n["n"] == 0
    assert _files(warm) == ref


def test_designed_pages_on_two_workers_are_the_bytes_of_one_process(tmp_path, cache):
    # designs once (cached in the test's cache folder), then the pages with the design sections
    targets = ["1a", "1b"]
    one = build_report(targets, tmp_path / "one", quiet=True, design=True, workers=1)
    two = build_report(targets, tmp_path / "two", quiet=True, design=True, workers=2)
    ref = _files(one)
    assert any(n.endswith("-design-splane.png") for n in ref)
    assert _files(two) == ref
    # half from the page cache, half drawn by a worker: still the same bytes
    build_report(["1a"], tmp_path / "half", quiet=True, design=True, page_cache=True, workers=2)
    mixed = build_report(targets, tmp_path / "mixed", quiet=True, design=True, page_cache=True, workers=2)
    assert _files(mixed) == ref


@pytest.mark.skipif(multiprocessing.get_start_method() != "fork", reason="the patch reaches forked workers only")
def test_a_failing_worker_leaves_no_report_and_no_build_folder(tmp_path, cache, monkeypatch):
    def broken(c, *a, **k):
        raise FbwhqError(f"drawing {c.slug} failed on purpose")

    monkeypatch.setattr(report_build, "_draw_case", broken)   # inherited by the forked workers
    out = tmp_path / "out"
    with pytest.raises(Exception, match="failed on purpose"):
        build_report(["1a", "1b"], out, quiet=True, workers=2)
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".out.")] == []


@pytest.mark.parametrize("bad", [0, -2, 1.5, "2", True])
def test_workers_must_be_a_whole_number_of_processes(tmp_path, bad):
    with pytest.raises(FbwhqError, match="workers = "):
        build_report(["1a"], tmp_path / "out", quiet=True, workers=bad)
    assert not (tmp_path / "out").exists()
