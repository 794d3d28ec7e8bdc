"""Reports (fbwhq.report.build_report): links, images, citations, determinism, atomicity, browser.

The browser test opens the report from disk in headless Chromium; it is skipped, with the reason,
where Chromium is not installed (``apt-get install chromium``).
"""

import hashlib
import html
import json
import re
import shutil
import subprocess
import sys
import tempfile
import types
from html.parser import HTMLParser
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

import fbwhq  # noqa: E402
from fbwhq import report  # noqa: E402
from fbwhq.report import build as report_build, pages as report_pages, render as report_render  # noqa: E402
from fbwhq.errors import FbwhqError  # noqa: E402
from fbwhq.grading import grade  # noqa: E402
from fbwhq.model import load_model  # noqa: E402
from fbwhq.report import build_report, cg_partner  # noqa: E402

TARGETS = ["1a", "b747-etkin-40kft"]


class _Refs(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links, self.imgs, self.scripts, self.title = [], [], 0, ""
        self._in_title = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "a" and "href" in a:
            self.links.append(a["href"])
        elif tag == "img":
            self.imgs.append(a.get("src", ""))
        elif tag == "script":
            self.scripts += 1
        elif tag == "title":
            self._in_title = True

    def handle_endtag(self, tag):
        if tag == "title":
            self._in_title = False

    def handle_data(self, data):
        if self._in_title:
            self.title += data


def refs(text: str) -> _Refs:
    p = _Refs()
    p.feed(text)
    return p


def tree(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "hq"
    assert build_report(TARGETS, out, quiet=True) == out
    return out


def test_cg_partner():
    assert cg_partner("1a") == "1b" and cg_partner("1b") == "1a"
    assert cg_partner("2g") == "2h" and cg_partner("2h") == "2g" and cg_partner("1d") == "1c"
    assert cg_partner("1i") is None and cg_partner("1j") is None        # single cases
    assert cg_partner("b747-etkin-40kft") is None and cg_partner("") is None
    assert cg_partner("3a") is None                                      # no such bundled case
    assert cg_partner("3a", known=["3a", "3b"]) == "3b"


def test_every_page_is_linked_and_every_image_exists(built):
    files = sorted(p.name for p in built.iterdir())
    assert {"index.html", "index.md", "1a.html", "1a.md", "b747-etkin-40kft.html", "b747-etkin-40kft.md"} <= set(files)
    assert [f for f in files if f.startswith(".")] == [report_build.MANIFEST]   # no temporary leftovers
    idx = refs((built / "index.html").read_text(encoding="utf-8"))
    pages = {f for f in files if f.endswith(".html") and f != "index.html"}
    assert pages <= set(idx.links), "a case page is not linked from the index"
    n_img = 0
    for page in sorted(pages | {"index.html"}):
        text = (built / page).read_text(encoding="utf-8")
        r = refs(text)
        assert r.scripts == 0, f"{page}: the report has no scripts"
        for href in r.links:
            assert not re.match(r"^[a-z]+:|^/", href), f"{page}: non-relative link {href}"
            assert (built / href.split("#")[0]).is_file(), f"{page}: broken link {href}"
        for src in r.imgs:
            assert not re.match(r"^[a-z]+:|^/", src), f"{page}: non-relative image {src}"
            assert (built / src).is_file() and (built / src).read_bytes()[:4] == b"\x89PNG", f"{page}: {src}"
            n_img += 1
        assert "index.html" in r.links or page == "index.html"
    assert n_img >= 2 + 1 + 6 + 4      # s-planes, the 1a/1b c.g. locus, six ladders, DR planes and CAP plots
    # the Markdown beside it: the same images, links to the .md pages
    md = (built / "index.md").read_text(encoding="utf-8")
    assert "(1a.md)" in md and "(b747-etkin-40kft.md)" in md
    for src in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md + (built / "1a.md").read_text(encoding="utf-8")):
        assert (built / src).is_file(), src


def test_case_page_content_cites_every_criterion(built):
    text = html.unescape((built / "1a.html").read_text(encoding="utf-8"))
    g = grade(load_model("1a"))
    for mode, mg in g.grades.items():
        assert mg.criterion["source"] in text, mode
        for L, bounds in mg.bounds.items():
            for b in bounds:
                assert b["source"] in text and b["id"] in text
    for heading in ("Flight condition", "State matrix", "Modes", "Handling-qualities levels",
                    "Consistency and sensitivity warnings", "Manoeuvre points"):
        assert f"<h2>{heading}</h2>" in text
    assert "c.g. partner: case 1b (not in this report)" in text
    assert "eigenvalues λ [1/s]" in text and "T½ [s]" in text and "T2 [s]" in text
    for w in fbwhq.analyse(load_model("1a")).warnings:
        assert w in text
    b747 = (built / "b747-etkin-40kft.html").read_text(encoding="utf-8")
    assert "Manoeuvre points" not in b747                  # no c.g. partner
    idx = (built / "index.html").read_text(encoding="utf-8")
    assert f'<meta name="generator" content="{report.GENERATOR} ' in idx
    md = (built / "1a.md").read_text(encoding="utf-8")
    assert "## Handling-qualities levels" in md and "MIL-F-8785C 3.2.1.2b, p. 12" in md


def test_deterministic_and_replaces_a_previous_report(built, tmp_path):
    out = tmp_path / "again"
    build_report(["b747-etkin-40kft"], out, quiet=True)    # an earlier report, with its manifest
    assert "b747-etkin-40kft.html" in json.loads((out / report_build.MANIFEST).read_text())["files"]
    (out / "b747-etkin-40kft-stale.png").write_bytes(b"old")   # as if written by an earlier report:
    doc = json.loads((out / report_build.MANIFEST).read_text())  # listed in the manifest, so replaceable
    doc["files"]["b747-etkin-40kft-stale.png"] = hashlib.sha256(b"old").hexdigest()
    (out / report_build.MANIFEST).write_text(json.dumps(doc))
    again = build_report(TARGETS, out, quiet=True)
    a, b = tree(built), tree(again)
    assert list(a) == list(b)
    for name in a:
        assert a[name] == b[name], f"{name} differs between two builds"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["again"]


def _snapshot(folder: Path) -> dict:
    return tree(folder)


def test_failed_build_leaves_previous_report_and_no_temp_dir(tmp_path, monkeypatch, built):
    out = tmp_path / "rep"
    shutil.copytree(built, out)
    before = _snapshot(out)
    calls = {"n": 0}
    real = report_pages._case_page

    def failing(*a, **k):
        calls["n"] += 1
        if calls["n"] == 2:                      # the second case page: half the report is written
            raise RuntimeError("disk on fire")
        return real(*a, **k)

    monkeypatch.setattr(report_pages, "_case_page", failing)
    with pytest.raises(RuntimeError, match="disk on fire"):
        build_report(["b747-etkin-40kft", "1a"], out, quiet=True)
    assert calls["n"] == 2
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"], "a temporary folder was left behind"
    # a failure on a fresh folder leaves nothing at all
    with pytest.raises(RuntimeError):
        calls["n"] = 1
        build_report(["b747-etkin-40kft", "1a"], tmp_path / "fresh", quiet=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_refuses_to_replace_a_folder_that_is_not_a_report(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    with pytest.raises(FbwhqError, match="not an fbwhq report"):
        build_report(["b747-etkin-40kft"], out, quiet=True)
    assert (out / "thesis.tex").read_text() == "precious"
    with pytest.raises(FbwhqError):
        build_report(["no-such-case"], tmp_path / "x", quiet=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]


def test_progress(tmp_path, capsys):
    seen = []
    build_report(["b747-etkin-40kft"], tmp_path / "a", progress=lambda d, t, label: seen.append((d, t, label)))
    assert seen == [(1, 2, "b747-etkin-40kft"), (2, 2, "index")]
    assert capsys.readouterr().err == ""            # a callback replaces the bar
    # the text bar: only on a terminal, never when quiet
    bar = report_build._Progress(3, quiet=False, progress=None)
    assert bar.bar is False                          # pytest's stderr is not a terminal
    bar = report_build._Progress(3, quiet=True, progress=True)
    assert bar.bar is False and bar.callback is None
    bar = report_build._Progress(2, quiet=False, progress=True)
    bar.step("1a")
    bar.step("index")
    err = capsys.readouterr().err
    assert "1/2 1a" in err and "2/2 index" in err and err.endswith("\n")


def test_design_section(tmp_path):
    # the real fbwhq.design on a case with a B matrix: gains, levels, margins, s-plane and steps
    out = build_report(["2e"], tmp_path / "d", design=True, quiet=True)
    text = (out / "2e.html").read_text(encoding="utf-8")
    assert "Stability augmentation (design)" in text and "Levels, open and closed loop" in text
    assert "Loop-at-a-time margins" in text and "target met" in text
    for src in refs(text).imgs:
        assert (out / src).is_file()
    assert (out / "2e-design-splane.png").is_file()
    assert (out / "2e-design-steps.png").is_file()
    assert "fbwhq design 2e --target level1 --no-robust: method" in text and "nominal design" in text


def test_design_section_robust_is_the_command_line_design(tmp_path):
    """``build_report(robust=True)`` (what ``fbwhq report --design`` runs) shows the design ``fbwhq design 2e`` gives:
    the robust choice, its kept method, the same gains."""
    from fbwhq.design import design
    from fbwhq.seed.cases import cg_partner

    m = fbwhq.load_model("2e")
    want = design(m, "level1", robust=True, cg_partner=cg_partner(m))
    out = build_report(["2e"], tmp_path / "r", design=True, quiet=True, robust=True)
    text = (out / "2e.html").read_text(encoding="utf-8")
    kept = want.robustness["robust_design"]["kept"]
    assert f"fbwhq design 2e --target level1: method {want.method}," in text
    assert f"robust design: candidates judged on 60 design samples, kept {kept}" in text


def test_design_not_available(monkeypatch):
    monkeypatch.setitem(sys.modules, "fbwhq.design", None)        # import fails as if the module did not exist
    monkeypatch.delattr(fbwhq, "design", raising=False)
    fn, reason = report_build._design_function()
    assert fn is None and reason.startswith("design not available in this version")
    case = types.SimpleNamespace(design=None, design_note=reason)
    page = report_render._render_html("x", report_pages._design_blocks(case))
    assert "design not available in this version" in page


# --------------------------------------------------------------------------- headless browser

def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("chromium not installed: apt-get install -y chromium (Debian) to run the browser check")


def _run_chromium(exe, args, profile):
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--disable-dev-shm-usage", f"--user-data-dir={profile}", *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=90)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


_CHECK = """<script>
window.addEventListener('load', function () {
  var bad = [], n = 0;
  for (var i = 0; i < document.images.length; i++) {
    var im = document.images[i]; n++;
    if (!im.complete || im.naturalWidth === 0) bad.push(im.getAttribute('src'));
  }
  document.title = 'imgcheck n=' + n + ' broken=' + bad.join(',');
});
</script>"""


def test_chromium_renders_the_report(built, tmp_path):
    exe = _chromium()
    copy = tmp_path / "copy"
    shutil.copytree(built, copy)
    # the check script goes into the test copy only: the report itself has no scripts
    for page in ("index.html", "1a.html"):
        p = copy / page
        p.write_text(p.read_text(encoding="utf-8").replace("</body>", _CHECK + "\n</body>"), encoding="utf-8")
    with tempfile.TemporaryDirectory() as profile:
        for page in ("index.html", "1a.html"):
            dom = _run_chromium(exe, ["--virtual-time-budget=10000", "--dump-dom", (copy / page).as_uri()], profile)
            r = refs(dom)
            expected = refs((built / page).read_text(encoding="utf-8"))
            assert r.imgs == expected.imgs and r.links == expected.links, page
            m = re.search(r"imgcheck n=(\d+) broken=(.*)", r.title)
            assert m, f"{page}: the check script did not run (title {r.title!r})"
            assert int(m.group(1)) == len(expected.imgs) > 0
            assert m.group(2) == "", f"{page}: images that did not load: {m.group(2)}"
        shot = tmp_path / "1a.png"
        _run_chromium(exe, ["--window-size=1280,2000", "--hide-scrollbars", f"--screenshot={shot}",
                            (built / "1a.html").as_uri()], profile)
    from PIL import Image

    with Image.open(shot) as im:
        assert im.size == (1280, 2000)
        colours = im.convert("RGB").getcolors(maxcolors=1_000_000)
        assert colours is not None and len(colours) > 100, "the page rendered (nearly) blank"


# --------------------------------------------------------------------------- issue 15: safe writes

ONE = ["b747-etkin-40kft"]


def test_issue15_a_generator_string_alone_does_not_make_a_folder_replaceable(tmp_path):
    out = tmp_path / "project"
    (out / "code").mkdir(parents=True)
    (out / "code" / "main.c").write_text("int main(void) { return 0; }\n")
    (out / "index.html").write_text(f'<meta name="generator" content="{report.GENERATOR} 0.0">')
    before = tree(out)
    with pytest.raises(FbwhqError, match="not an fbwhq report"):
        build_report(ONE, out, quiet=True)
    assert tree(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["project"]


def test_issue15_files_added_to_a_report_are_never_deleted(tmp_path):
    out = tmp_path / "hq"
    build_report(ONE, out, quiet=True)
    (out / "my-notes.txt").write_text("mine")
    (out / "sub").mkdir()
    (out / "sub" / "data.csv").write_text("1,2\n")
    with pytest.raises(FbwhqError, match="did not write.*my-notes.txt"):
        build_report(ONE, out, quiet=True)
    assert (out / "my-notes.txt").read_text() == "mine" and (out / "sub" / "data.csv").read_text() == "1,2\n"
    # force: the report is written into the folder, the user's files are kept
    build_report(["1a"], out, quiet=True, force=True)
    assert (out / "my-notes.txt").read_text() == "mine" and (out / "sub" / "data.csv").read_text() == "1,2\n"
    manifest = json.loads((out / report_build.MANIFEST).read_text())["files"]
    assert "1a.html" in manifest and "b747-etkin-40kft.html" not in manifest
    assert not (out / "b747-etkin-40kft.html").exists()      # the earlier report's own page is gone
    assert "my-notes.txt" not in manifest
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hq"]


def test_issue15_an_edited_report_file_is_not_replaced(tmp_path):
    out = tmp_path / "hq"
    build_report(ONE, out, quiet=True)
    (out / "index.md").write_text("my edits")
    with pytest.raises(FbwhqError, match="index.md \\(changed since fbwhq wrote it\\)"):
        build_report(ONE, out, quiet=True)
    assert (out / "index.md").read_text() == "my edits"


def test_issue15_out_dot_with_a_user_file_is_refused(tmp_path, monkeypatch, capsys):
    from fbwhq.cli import main

    (tmp_path / "extra.txt").write_text("keep")
    monkeypatch.chdir(tmp_path)
    for out in (".", "..", str(tmp_path)):
        assert main(["report", *ONE, "--out", out, "--quiet"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "refusing to replace it" in err and "--force" in err, err
    assert (tmp_path / "extra.txt").read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["extra.txt"]


def test_issue15_symlink_out_is_kept_and_its_folder_written(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real)
    build_report(ONE, link, quiet=True)
    build_report(ONE, link, quiet=True)          # and replaced again through the link
    assert link.is_symlink() and (real / "index.html").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere")
    with pytest.raises(FbwhqError, match="dangling"):
        build_report(ONE, dangling, quiet=True)
    with pytest.raises(FbwhqError, match="is not a folder"):
        build_report(ONE, tmp_path / "real" / "index.html" / "sub", quiet=True)


def test_issue15_leftovers_of_a_killed_run_are_cleaned_and_live_ones_kept(tmp_path):
    import os

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    killed = tmp_path / ".hq.tmp-killed1"
    killed.mkdir()
    (killed / "index.html").write_text("half")
    (killed / report_build.BUILDING).write_text(str(dead.pid))
    old_style = tmp_path / ".hq.tmp-oldver12"            # from a version without the pid marker
    old_style.mkdir()
    (old_style / "1a.png").write_bytes(b"png")
    live = tmp_path / ".hq.tmp-running"                  # a build still running (this process)
    live.mkdir()
    (live / report_build.BUILDING).write_text(str(os.getpid()))
    foreign = tmp_path / ".hq.tmp-notmine"               # holds a file a report never writes
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    link = tmp_path / ".hq.tmp-link"                     # a dangling link from an interrupted run
    link.symlink_to(tmp_path / "gone")
    build_report(ONE, tmp_path / "hq", quiet=True)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [".hq.tmp-notmine", ".hq.tmp-running", "hq"], names
    assert (foreign / "thesis.tex").read_text() == "precious"


def test_issue15_markdown_and_html_escape_model_names(tmp_path):
    from fbwhq.model import model_to_dict
    import tomli_w

    doc = model_to_dict(load_model("b747-etkin-40kft"))
    doc["name"] = "<script>alert(1)</script> & <b>bold</b>"
    doc["id"] = "x<script>y"
    doc["provenance"] = "user"
    f = tmp_path / "evil.toml"
    f.write_text(tomli_w.dumps(doc))
    out = build_report([str(f)], tmp_path / "r", quiet=True)
    for p in out.iterdir():
        if p.suffix in (".md", ".html"):
            text = p.read_text(encoding="utf-8")
            assert "<script" not in text.lower() and "<b>bold" not in text, p.name
    md = (out / "index.md").read_text(encoding="utf-8") + "".join(
        p.read_text(encoding="utf-8") for p in out.glob("*.md"))
    assert "&lt;script&gt;" in md


def test_issue15_variant_no_target_has_is_refused_before_any_work(tmp_path):
    with pytest.raises(FbwhqError, match="no such variant"):
        build_report(["1a"], tmp_path / "r", variant="bogus", quiet=True)
    assert list(tmp_path.iterdir()) == []
    # a variant some targets have: the others use their default (textbook cases have one matrix)
    build_report(["1a", "b747-etkin-40kft"], tmp_path / "r", variant="published", quiet=True)
