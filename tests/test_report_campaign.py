"""fbwhq.report.campaign: designs on all cores, cached by the content of their inputs, with progress."""

import json
import os

import pytest

import fbwhq
from fbwhq.report import campaign

CALLS = []
ROBUST = []


def fake_design_one(model, partner, target, method, margin, spec, robust=False):
    """A stand-in for the design of one case (fast): records the call, returns a JSON dict."""
    CALLS.append(model.id)
    ROBUST.append(robust)
    if model.id == "2f":
        return ("error", "FbwhqError", "2f: no synthesis method produced a controller")
    return {"case": model.id, "target": target, "method": "place", "gain": [[1.0, float("nan")]],
            "partner": None if partner is None else partner.id, "pid": os.getpid()}


@pytest.fixture
def fake(monkeypatch, tmp_path):
    CALLS.clear()
    ROBUST.clear()
    monkeypatch.setattr(campaign, "_design_one", fake_design_one)
    return tmp_path / "cache"


def test_cache_hit_miss_and_content_key(fake):
    ms = [fbwhq.load_model(c) for c in ("2e", "2f", "1a")]
    r1 = campaign.design_all(ms, workers=1, cache_folder=fake, progress=False)
    assert CALLS == ["2e", "2f", "1a"]
    assert r1[0]["case"] == "2e" and r1[0]["partner"] == "2f" and r1[1][0] == "error"
    files = sorted(p.name for p in fake.iterdir())
    assert len(files) == 2 and all(f.endswith(".json") for f in files)  # errors are not cached
    CALLS.clear()
    r2 = campaign.design_all(ms, workers=1, cache_folder=fake, progress=False)
    assert CALLS == ["2f"]  # the two good designs came from the cache, identical
    assert json.dumps(r2[0]) == json.dumps(r1[0]) and json.dumps(r2[2]) == json.dumps(r1[2])
    # the key follows the content: another margin, another matrix, another spec or target
    k = campaign.design_key(ms[0], ms[1])
    assert k == campaign.design_key(fbwhq.load_model("2e"), fbwhq.load_model("2f"))
    m2 = ms[0].replace(A=ms[0].A * (1 + 1e-12))
    assert len({k, campaign.design_key(ms[0], ms[1], margin=0.1), campaign.design_key(m2, ms[1]),
                campaign.design_key(ms[0], ms[1], target="level2"), campaign.design_key(ms[0], None),
                campaign.design_key(ms[0], ms[1], spec="campos-marques-2021"),
                campaign.design_key(ms[0], ms[1], robust=True)}) == 7


def test_corrupted_entry_is_ignored_and_rewritten(fake):
    m = fbwhq.load_model("2e")
    campaign.design_all([m], workers=1, cache_folder=fake, progress=False)
    (entry,) = fake.iterdir()
    entry.write_text('{"key": "truncated', encoding="utf-8")
    CALLS.clear()
    r = campaign.design_all([m], workers=1, cache_folder=fake, progress=False)
    assert CALLS == ["2e"] and r[0]["case"] == "2e"
    doc = json.loads(entry.read_text(encoding="utf-8"))
    assert doc["key"] == entry.stem and doc["result"]["case"] == "2e"
    # an entry stored under another key's name is not trusted either
    entry.write_text(json.dumps({"key": "0" * 64, "result": {"case": "evil"}}), encoding="utf-8")
    CALLS.clear()
    assert campaign.design_all([m], workers=1, cache_folder=fake, progress=False)[0]["case"] == "2e"
    assert CALLS == ["2e"]
    assert not [p for p in fake.iterdir() if p.suffix == ".tmp"]


def test_parallel_workers_and_progress(fake):
    ms = [fbwhq.load_model(c) for c in ("1a", "1b", "2e", "2a")]
    seen = []
    r = campaign.design_all(ms, workers=2, cache_folder=fake, progress=lambda d, t, lab: seen.append((d, t, lab)))
    assert [x["case"] for x in r] == ["1a", "1b", "2e", "2a"]  # input order, whatever the finishing order
    assert len({x["pid"] for x in r}) >= 1 and all(x["pid"] != os.getpid() for x in r)  # in worker processes
    assert [d for d, _, _ in seen] == [1, 2, 3, 4] and {lab for _, _, lab in seen} == {"1a", "1b", "2e", "2a"}


def test_bar_names_cases_and_eta(fake, capsys):
    ms = [fbwhq.load_model(c) for c in ("1a", "1b")]
    campaign.design_all(ms, workers=1, cache_folder=fake, progress=True)
    err = capsys.readouterr().err
    assert "design [" in err and "working on 1a" in err and "2/2" in err and "ETA" in err
    campaign.design_all(ms, workers=1, cache_folder=fake, progress=False)
    assert capsys.readouterr().err == ""


def test_cache_dir_resolution(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("FBWHQ_CACHE_DIR", raising=False)
    assert campaign.cache_dir() == tmp_path / "xdg" / "fbwhq" / "designs"
    monkeypatch.setenv("FBWHQ_CACHE_DIR", str(tmp_path / "env"))
    assert campaign.cache_dir() == tmp_path / "env"
    with campaign.use_cache(tmp_path / "cli"):
        assert campaign.cache_dir() == tmp_path / "cli"
    assert campaign.cache_dir(tmp_path / "x") == tmp_path / "x"


def test_prefetch_stand_in(fake):
    ms = [fbwhq.load_model(c) for c in ("2e", "2f")]

    def never(*a, **k):
        raise AssertionError("the stand-in must not design prefetched cases")

    fn = campaign.prefetch_designs(never, ms, workers=1, cache_folder=fake, progress=False)
    assert fn(ms[0], target="level1", method="auto", cg_partner=ms[1]).to_dict()["case"] == "2e"
    with pytest.raises(Exception) as e:
        fn(ms[1], target="level1", method="auto", cg_partner=ms[0])
    assert type(e.value).__name__ == "FbwhqError" and "no synthesis method" in str(e.value)
    with pytest.raises(AssertionError):
        fn(ms[0], target="level2", method="auto")  # not prefetched: the real function
    assert campaign.prefetch_designs(None, ms) is None


def test_prefetch_robust_designs_are_their_own(fake):
    """``fbwhq report --design`` designs as ``fbwhq design CASE`` does (robust): the flag reaches the design,
    is part of the cache key, and a call asking for the other kind is not answered from the prefetched ones."""
    ms = [fbwhq.load_model(c) for c in ("2e",)]
    asked = []

    def real(model, **kw):
        asked.append(kw.get("robust"))
        return "real"

    fn = campaign.prefetch_designs(real, ms, workers=1, cache_folder=fake, progress=False, robust=True)
    assert ROBUST == [True]
    assert fn(ms[0], target="level1", method="auto", cg_partner=None).to_dict()["case"] == "2e"
    assert fn(ms[0], target="level1", method="auto", robust=True).to_dict()["case"] == "2e"
    assert fn(ms[0], target="level1", method="auto", robust=False) == "real" and asked == [False]
    CALLS.clear()
    campaign.prefetch_designs(real, ms, workers=1, cache_folder=fake, progress=False, robust=False)
    assert CALLS == ["2e"] and ROBUST[-1] is False  # the nominal design is another cache entry


def test_elapsed_notice_only_after_the_delay():
    import io
    import time

    s = io.StringIO()
    with campaign.elapsed_notice("fbwhq design: 2e", after=0.05, stream=s, show=True):
        time.sleep(0.3)
    text = s.getvalue()
    assert "fbwhq design: 2e ... 0 s" in text and text.endswith("\r")
    s = io.StringIO()
    with campaign.elapsed_notice("quick", after=5.0, stream=s, show=True):
        pass
    assert s.getvalue() == ""
    s = io.StringIO()  # not a terminal: nothing
    with campaign.elapsed_notice("x", after=0.0, stream=s):
        time.sleep(0.05)
    assert s.getvalue() == ""
