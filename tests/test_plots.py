"""Plots (fbwhq.plots): structure of the figures, not pixels.

Each test checks what a reader relies on: axis labels with units, one marker per eigenvalue or
case, one line per level boundary of the spec, the spec's source cited, and that no pyplot (no
display, no global state) is involved.
"""

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from fbwhq import plots  # noqa: E402
from fbwhq.analysis import modes_of  # noqa: E402
from fbwhq.criteria import load_spec  # noqa: E402
from fbwhq.grading import grade  # noqa: E402
from fbwhq.manoeuvre import manoeuvre_points  # noqa: E402
from fbwhq.model import load_model  # noqa: E402

CASES = ("1a", "1b", "2a", "1e", "1f", "b747-etkin-40kft")


@pytest.fixture(scope="module")
def spec():
    return load_spec("mil-f-8785c")


@pytest.fixture(scope="module")
def assessments():
    return {c: grade(load_model(c)) for c in CASES}


def _gid(ax, gid):
    return [a for a in ax.get_children() if a.get_gid() == gid]


def _points(lines):
    return sum(len(ln.get_xdata()) for ln in lines)


def _texts(fig):
    from matplotlib.text import Text

    return " ".join(t.get_text() for t in fig.findobj(Text))


def test_splane_one_marker_per_eigenvalue_and_units(assessments):
    a = assessments["1a"].analysis
    fig = plots.splane_plot(a)
    ax = fig.axes[0]
    assert _points(_gid(ax, "open-loop poles")) == len(a.eigenvalues) == 8
    assert _gid(ax, "closed-loop poles") == []
    assert "[1/s]" in ax.get_xlabel() and "Re" in ax.get_xlabel()
    assert "[rad/s]" in ax.get_ylabel() and "Im" in ax.get_ylabel()
    rays = _gid(ax, "zeta-ray")                  # upper and lower half-planes (in one Line2D, NaN-separated)
    pieces = [seg for r in rays for seg in np.split(np.asarray(r.get_xdata(), float),
                                                    np.flatnonzero(np.isnan(np.asarray(r.get_xdata(), float))))
              if np.isfinite(seg).sum() == 2]
    assert len(pieces) == 2 * len(plots.ZETA_RAYS)
    labels = " ".join(t.get_text() for t in _gid(ax, "zeta-label"))
    for z in plots.ZETA_RAYS:
        assert f"ζ={z:g}" in labels


def test_splane_open_and_closed_loop_markers(assessments):
    m = load_model("1a")
    A_cl = np.asarray(m.A) - 0.3 * np.eye(m.n)        # any closed loop: the open loop shifted left
    closed = modes_of(A_cl, m.states)
    fig = plots.splane_plot(assessments["1a"].analysis.modes, closed)
    ax = fig.axes[0]
    assert _points(_gid(ax, "open-loop poles")) == 8
    assert _points(_gid(ax, "closed-loop poles")) == 8
    assert all(ln.get_marker() == "o" for ln in _gid(ax, "closed-loop poles"))
    assert all(ln.get_marker() == "x" for ln in _gid(ax, "open-loop poles"))
    # an array of eigenvalues works as well as named modes
    fig2 = plots.splane_plot(np.linalg.eigvals(m.A))
    assert _points(_gid(fig2.axes[0], "open-loop poles")) == 8


def test_splane_regions_are_shaded(assessments):
    g = assessments["1a"]
    regions = plots.splane_regions(g.grades["dutch_roll"].bounds, "Dutch roll")
    assert [r["level"] for r in regions] == [3, 2, 1]
    fig = plots.splane_plot(g.analysis, regions=regions)
    # the regions are a Dutch-roll criterion: drawn on their own panel, with the Dutch-roll poles only
    (dr,) = [ax for ax in fig.axes if _gid(ax, "region-key")]
    assert dr is not fig.axes[0] and len(_gid(dr, "region-key")) == 3
    assert _points(_gid(dr, "open-loop poles")) == 2  # the Dutch-roll pair, nothing else on the regions
    assert "Dutch roll Level 1" in [t.get_text() for t in fig.legends[0].get_texts()]
    assert _points(_gid(fig.axes[0], "open-loop poles")) == 8 and not _gid(fig.axes[0], "region-key")
    # drawn into one given axes, everything goes there (regions behind all poles)
    from matplotlib.figure import Figure

    ax = Figure().add_subplot()
    plots.splane_plot(g.analysis, regions=regions, ax=ax)
    assert len(_gid(ax, "region-key")) == 3 and _points(_gid(ax, "open-loop poles")) == 8


def test_ladder_boundaries_are_the_spec_levels(assessments):
    sel = [assessments[c] for c in ("1a", "1b", "2a")]          # all category C, class III
    fig = plots.level_ladder_plot(sel, "short_period")
    ax = fig.axes[0]
    # Table IV, categories A and C: L1 0.35..1.3, L2 0.25..2.0, L3 >= 0.15: five distinct lines
    lines = _gid(ax, "level-boundary")
    assert len(lines) == 5
    values = sorted(float(seg[0][1]) for ln in lines for seg in ln.get_segments())
    assert values == [0.15, 0.25, 0.35, 1.3, 2.0]
    assert _points(_gid(ax, "case")) == 3
    assert "[-]" in ax.get_ylabel() and ax.get_xlabel() == "case"
    text = _texts(fig)
    assert "MIL-F-8785C 3.2.2.1.2, Table IV, p. 13" in text      # the cited source
    assert "Level 1 min 0.35" in text and "Level 2 max 2" in text


def test_ladder_runs_per_category(assessments):
    # 1a (C) then 1e (B): two runs of boundaries; in B the Level 1 and 2 maxima coincide (2.0)
    fig = plots.level_ladder_plot([assessments["1a"], assessments["1e"]], "short_period")
    lines = _gid(fig.axes[0], "level-boundary")
    assert len(lines) == 5 + 4
    assert "Level 1, 2 max 2" in _texts(fig)


def test_ladder_every_mode_has_units_and_sources(assessments):
    sel = list(assessments.values())
    # the Dutch roll's level is set by zeta*omega_n in most of these cases: the ladder plots that
    for mode, unit in (("phugoid", "[-]"), ("cap", "(g/rad)"), ("dutch_roll", "ζ·ωn [rad/s]"), ("roll", "[s]"),
                       ("spiral", "[s]")):
        fig = plots.level_ladder_plot(sel, mode)
        ax = fig.axes[0]
        assert unit in ax.get_ylabel(), mode
        assert "CAP CAP" not in ax.get_ylabel()
        assert _points(_gid(ax, "case")) == sum(mode in a.grades for a in sel)
        assert "MIL-F-8785C" in _texts(fig), mode
        assert len(_gid(ax, "level-boundary")) >= 2, mode


def test_dutch_roll_plane(assessments, spec):
    sel = list(assessments.values())
    fig = plots.dutch_roll_plane_plot(sel, spec, "C")
    ax = fig.axes[0]
    # class III, category C: zeta >= 0.08 / 0.02 / 0, zeta*omega_n >= 0.10 / 0.05 (0 is the axis),
    # omega_n >= 0.4 shared by the three levels: 6 lines
    assert len(_gid(ax, "level-boundary")) == 6
    assert _points(_gid(ax, "case")) == sum(a.category == "C" for a in sel) == 3
    assert "ζd" in ax.get_xlabel() and "[-]" in ax.get_xlabel()
    assert "ωnd" in ax.get_ylabel() and "[rad/s]" in ax.get_ylabel()
    text = _texts(fig)
    assert "MIL-F-8785C 3.3.1.1, Table VI" in text
    assert "L1: ζωn ≥ 0.1 (or ζ ≥ 0.7)" in text       # the class III footnote


def test_cap_plot(assessments, spec):
    sel = list(assessments.values())
    fig = plots.cap_plot(sel, spec, "B")
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    rects = _gid(ax, "level-region")
    assert len(rects) == 3
    l1 = [r for r in rects if "Level 1" in r.get_label()][0]
    # Figure 2 (category B) CAP 0.085..3.6, Table IV category B zeta 0.30..2.00
    assert l1.get_x() == pytest.approx(0.30) and l1.get_x() + l1.get_width() == pytest.approx(2.0)
    assert l1.get_y() == pytest.approx(0.085) and l1.get_y() + l1.get_height() == pytest.approx(3.6)
    with_cap = [a for a in sel if a.category == "B" and a.values.get("cap", {}).get("cap")]
    assert _points(_gid(ax, "case")) == len(with_cap)
    assert "ζsp" in ax.get_xlabel() and "(g/rad)" in ax.get_ylabel()
    assert "Figure 2 (Category B)" in _texts(fig)


def test_root_locus_cg():
    a, b = load_model("1a"), load_model("1b")
    pts = manoeuvre_points(a, b, "exact")
    rng = (0.1, 0.5)
    fig = plots.root_locus_cg_plot(a, b, pts, rng, n=41)
    ax = fig.axes[0]
    (locus,) = _gid(ax, "locus")
    assert len(locus.get_offsets()) == 41 * 8
    inside = [p for p in pts if rng[0] <= p.cg <= rng[1]]
    assert inside and _points(_gid(ax, "manoeuvre-point")) == len(inside)
    assert _points(_gid(ax, "model poles")) == 16
    assert "[1/s]" in ax.get_xlabel() and "[rad/s]" in ax.get_ylabel()
    assert "m.a.c." in fig.axes[1].get_ylabel()                       # the colour bar


def test_step_and_gain_schedule():
    t = np.linspace(0, 10, 101)
    fig = plots.step_plot({"open loop": (t, 1 - np.exp(-t)), "closed loop": {"t": t, "y": 1 - np.exp(-2 * t)}})
    ax = fig.axes[0]
    lines = _gid(ax, "response")
    assert len(lines) == 2 and lines[0].get_linestyle() == "--" and lines[1].get_linestyle() == "-"
    assert "[s]" in ax.get_xlabel()
    fig = plots.step_plot([(t, np.c_[t, 2 * t], "closed")])
    assert len(_gid(fig.axes[0], "response")) == 2
    V = np.array([80.0, 100.0, 150.0, 250.0])
    fig = plots.gain_schedule_plot(V, {"k_q": V / 100, "k_r": V / 200, "k_p": V / 300}, "true airspeed V [m/s]")
    ax = fig.axes[0]
    assert len(_gid(ax, "gain")) == 3 and ax.get_xlabel() == "true airspeed V [m/s]"
    fig = plots.gain_schedule_plot(V, np.c_[V, V], "V [m/s]")
    assert len(_gid(fig.axes[0], "gain")) == 2


def test_draws_into_a_given_axes(assessments):
    from matplotlib.figure import Figure

    fig = Figure()
    ax1, ax2 = fig.subplots(1, 2)
    assert plots.splane_plot(assessments["1a"].analysis, ax=ax1) is fig
    assert plots.level_ladder_plot(list(assessments.values()), "roll", ax=ax2) is fig
    assert _points(_gid(ax1, "open-loop poles")) == 8


def test_png_is_reproducible_and_carries_no_software_stamp(tmp_path, assessments):
    fig = plots.splane_plot(assessments["1a"].analysis)
    p1 = plots.save_png(fig, tmp_path / "a.png")
    fig2 = plots.splane_plot(assessments["1a"].analysis)
    p2 = plots.save_png(fig2, tmp_path / "b.png")
    data = p1.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data == p2.read_bytes()
    assert b"Software" not in data and b"atplotlib" not in data


def test_no_pyplot_and_not_imported_at_start_up():
    code = (
        "import sys, fbwhq, fbwhq.cli\n"
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported at start-up'\n"
        "assert 'fbwhq.plots' not in sys.modules\n"
        "import fbwhq.plots as p, fbwhq.report\n"
        "from fbwhq.model import load_model\n"
        "from fbwhq.analysis import analyse\n"
        "p.save_png(p.splane_plot(analyse(load_model('1a'))), sys.argv[1])\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'\n"
    )
    import os
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        env = {**os.environ, "MPLBACKEND": "module://nonexistent_backend_would_fail_if_used"}
        r = subprocess.run([sys.executable, "-c", code, os.path.join(d, "x.png")], capture_output=True, text=True,
                           env=env, timeout=120)
        assert r.returncode == 0, r.stderr


def _overlaps(fig, texts):
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(r) for t in texts]
    return [(texts[i].get_text(), texts[j].get_text()) for i in range(len(boxes)) for j in range(i + 1, len(boxes))
            if boxes[i].overlaps(boxes[j])]


def test_splane_closed_loop_zooms_on_the_airframe_and_marks_augmented_states(assessments):
    a = assessments["1a"].analysis
    closed = {k: m.eigenvalues * 1.2 for k, m in a.modes.items()}
    closed.update({"actuator:elevon_sym": np.array([-15.0 + 0j]), "actuator:rudder": np.array([-14.6 + 0j]),
                   "washout:r": np.array([-1.0 + 0j])})
    fig = plots.splane_plot(a, closed)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[0] == "all poles" and "airframe modes (zoom)" in titles
    zoom = fig.axes[titles.index("airframe modes (zoom)")]
    assert zoom.get_xlim()[0] > -2.0  # the actuator poles at -15 do not set the zoomed panel's scale
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "actuator elevon_sym (closed loop, augmented)" in labels and "washout r (closed loop, augmented)" in labels
    markers = {ln.get_label(): ln.get_marker() for ln in _gid(fig.axes[0], "closed-loop poles")}
    assert markers["actuator elevon_sym (closed loop, augmented)"] == "s"
    assert markers["washout r (closed loop, augmented)"] == "D" and markers["roll (closed loop)"] == "o"


def test_splane_zeta_labels_do_not_overlap(assessments):
    for case in ("1a", "2a", "1e"):
        fig = plots.splane_plot(assessments[case].analysis)
        for ax in fig.axes:
            assert _overlaps(fig, _gid(ax, "zeta-label")) == [], case


def test_splane_crowded_slow_modes_get_a_zoom():
    m = load_model("2e")   # phugoid 0.012 rad/s and spiral +0.003 1/s sit on the origin at the full scale
    fig = plots.splane_plot(modes_of(m.A, m.states))
    titles = [ax.get_title() for ax in fig.axes]
    assert "near the origin (zoom)" in titles
    near = fig.axes[titles.index("near the origin (zoom)")]
    names = {ln.get_label() for ln in _gid(near, "open-loop poles")
             if np.any((np.abs(np.asarray(ln.get_xdata())) < 0.02) & (np.abs(np.asarray(ln.get_ydata())) < 0.02))}
    assert {"phugoid", "spiral"} <= names


def test_loop_plots_mark_the_loops_own_margins():
    from fbwhq.loops.broken import LoopAtInputs
    from fbwhq.loops.margins import loop_margins

    m = load_model("1a")
    K = np.zeros((len(m.inputs), len(m.states)))
    K[m.inputs.index("elevon_sym"), m.states.index("q")] = -0.5     # a pitch damper (elevon down = nose down)
    K[m.inputs.index("rudder"), m.states.index("r")] = -1.0         # a yaw damper
    loop = LoopAtInputs.from_state_feedback(m.A, m.B, m.states, m.inputs, K)
    fig = plots.loop_plots(loop)
    assert len(fig.axes) == 3 * len(loop.inputs)
    for j, name in enumerate(loop.inputs):
        am, ap, an = fig.axes[3 * j: 3 * j + 3]
        mg = loop_margins(loop, j)
        pm = _gid(ap, "phase-margin")
        if mg.phase_crossover_frequency is not None:
            assert pm and abs(pm[0].get_xdata()[0] - mg.phase_crossover_frequency) < 1e-12
            # the curve is python-control's response of the SISO loop: |L| = 1 there (0 dB)
            import control

            A, b, c, d = loop.siso(j)
            H = np.asarray(control.frequency_response(control.ss(A, b, c, d), [mg.phase_crossover_frequency]).complex)
            assert abs(abs(H.ravel()[0]) - 1.0) < 1e-6
        gm = _gid(am, "gain-margin")
        n_pc = sum(1 for f, k in ((mg.gain_up_frequency, mg.gain_up), (mg.gain_down_frequency, mg.gain_down))
                   if f is not None and 0 < k < np.inf)
        assert len(gm) == n_pc
        assert name in am.get_title() and "[dB]" in am.get_ylabel()


def test_save_figure_writes_svg_beside_png_reproducibly(tmp_path, assessments):
    fig = plots.splane_plot(assessments["1a"].analysis)
    paths = plots.save_figure(fig, tmp_path / "a.png")
    assert [p.name for p in paths] == ["a.png", "a.svg"]
    svg = paths[1].read_text()
    assert svg.lstrip().startswith("<?xml") and "<dc:date>" not in svg
    plots.save_figure(plots.splane_plot(assessments["1a"].analysis), tmp_path / "b.png")
    assert (tmp_path / "b.svg").read_bytes() == paths[1].read_bytes()


def test_ladder_plots_the_deciding_quantity_and_labels_clear_markers(assessments):
    sel = list(assessments.values())
    deciding = [a.grades["dutch_roll"].criterion["quantity"] for a in sel if "dutch_roll" in a.grades]
    assert deciding.count("zeta_omega_n") > len(deciding) / 2   # why the ladder shows zeta*omega_n
    fig = plots.level_ladder_plot(sel, "dutch_roll")
    ax = fig.axes[0]
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    marks = [ax.transData.transform((x, y)) for ln in _gid(ax, "case") for x, y in zip(ln.get_xdata(), ln.get_ydata())]
    for t in _gid(ax, "boundary-label"):
        bb = t.get_window_extent(r)
        assert not any(bb.x0 - 4 < mx < bb.x1 + 4 and bb.y0 - 4 < my < bb.y1 + 4 for mx, my in marks), t.get_text()
    # the explicit quantity still wins
    assert "ζ [-]" in plots.level_ladder_plot(sel, "dutch_roll", quantity="zeta").axes[0].get_ylabel()


def test_cg_locus_markers_at_one_root_are_set_apart():
    a, b = load_model("1a"), load_model("1b")
    pts = manoeuvre_points(a, b, method="exact") + manoeuvre_points(a, b, method="paper")
    fig = plots.root_locus_cg_plot(a, b, pts, (0.1, 0.5))
    ax = fig.axes[0]
    fig.canvas.draw()
    centres = []
    for ln in _gid(ax, "manoeuvre-point"):
        x, y = ln.get_xdata()[0], ln.get_ydata()[0]
        centres.append(ln.get_transform().transform((x, y)))
    assert len(centres) >= 6
    d = [np.hypot(*(c1 - c2)) for i, c1 in enumerate(centres) for c2 in centres[i + 1:]]
    assert min(d) > 8.0   # pixels: no two markers drawn on top of each other


def _reference_save(fig, path):
    """The figure saved with plain ``Figure.savefig`` (matplotlib's two passes), as save_figure did before."""
    import matplotlib

    with matplotlib.rc_context({"svg.hashsalt": "fbwhq", "path.simplify": True}):
        fig.savefig(path, format="png", dpi=100, metadata=dict(plots.PNG_METADATA))
    with matplotlib.rc_context({"svg.hashsalt": "fbwhq", "path.simplify": True, "svg.fonttype": "none"}):
        fig.savefig(path.with_suffix(".svg"), format="svg", metadata={"Date": None, "Creator": None})


def test_save_figure_draws_once_per_format_and_its_reference_writes_two_pass_savefigs_bytes(
        tmp_path, assessments, spec, monkeypatch):
    """save_figure draws each axes once for both formats (session 7; the two-draw path of session 6 once
    per format: one layout, for the PNG, kept for the SVG; what each guarantees against its reference is
    tested in tests/test_plots_save.py); the reference path
    ``_save_figure_reference`` (matplotlib's disabled first pass skipped) writes the bytes of plain
    two-pass ``savefig``, and so does ``save_png``'s picture: the same pixels (zlib level 2)."""
    import io

    from matplotlib.axes import Axes
    from PIL import Image

    def pixels(path):
        im = Image.open(io.BytesIO(path.read_bytes()))
        im.load()
        return np.asarray(im)

    a, b = load_model("1a"), load_model("1b")
    pts = manoeuvre_points(a, b, "exact")
    t = np.linspace(0, 10, 101)
    graded = list(assessments.values())
    loop_m = load_model("1a")
    K = np.zeros((len(loop_m.inputs), len(loop_m.states)))
    K[loop_m.inputs.index("elevon_sym"), loop_m.states.index("q")] = -0.5
    from fbwhq.loops.broken import LoopAtInputs

    loop = LoopAtInputs.from_state_feedback(loop_m.A, loop_m.B, loop_m.states, loop_m.inputs, K)
    makers = {   # every kind of figure the report draws that needs no design result (constrained, settled, none)
        "splane": lambda: plots.splane_plot(assessments["1a"].analysis, regions=plots.splane_regions(
            assessments["1a"].grades["dutch_roll"].bounds, "Dutch roll")),
        "ladder": lambda: plots.level_ladder_plot(graded, "short_period"),
        "dutch-roll": lambda: plots.dutch_roll_plane_plot(graded, spec, "B", aircraft_class="III"),
        "cap": lambda: plots.cap_plot(graded, spec, "B", aircraft_class="III"),
        "cg": lambda: plots.root_locus_cg_plot(a, b, pts, (0.1, 0.5), n=41),
        "step": lambda: plots.step_plot({"open loop": (t, 1 - np.exp(-t)), "closed loop": (t, 1 - np.exp(-2 * t))}),
        "loops": lambda: plots.loop_plots(loop, n=200),
    }
    calls = {"n": 0}
    real_draw = Axes.draw

    def counted(self, renderer):
        calls["n"] += 1
        return real_draw(self, renderer)

    monkeypatch.setattr(Axes, "draw", counted)
    for name, make in makers.items():
        ref = tmp_path / f"ref-{name}.png"
        fig = make()
        calls["n"] = 0
        _reference_save(fig, ref)
        n_ref = calls["n"]
        fig = make()
        calls["n"] = 0
        plots._save_figure_reference(fig, tmp_path / f"{name}.png")
        n_two = calls["n"]
        for suffix in (".png", ".svg"):
            assert (tmp_path / f"{name}{suffix}").read_bytes() == ref.with_suffix(suffix).read_bytes(), (name, suffix)
        fig = make()
        plots.save_png(fig, tmp_path / f"{name}-png.png")
        np.testing.assert_array_equal(pixels(tmp_path / f"{name}-png.png"), pixels(ref), err_msg=name)
        fig = make()
        calls["n"] = 0
        plots._save_figure_two_draws(fig, tmp_path / f"{name}-two.png")
        n_two_draws = calls["n"]
        fig = make()
        calls["n"] = 0
        plots.save_figure(fig, tmp_path / f"{name}-one.png")
        n_one = calls["n"]
        assert "draw" not in vars(fig)
        n_axes = len(fig.axes)
        assert n_one == n_axes, name                          # one drawing per axes for both formats
        assert n_two_draws == n_two == 2 * n_axes, name       # one drawing per axes and format
        assert n_ref == (4 if fig.get_layout_engine() is not None else 2) * n_axes, name
        assert "draw" not in vars(fig)                       # the figure is left as it was
