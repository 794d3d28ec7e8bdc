"""The command line: JSON contract of `fbwhq analyse`, `fbwhq cases`, and bad input -> exit 2, one line."""

import importlib
import json
import subprocess
import sys

import pytest

from fbwhq.cli import main

BAD = {
    "malformed.toml": "states = [\"u\", \n A = ",
    "nonsquare.toml": 'states = ["u","w","q","theta"]\nA = [[1,2,3],[1,2,3],[1,2,3],[1,2,3]]\n',
    "ragged.toml": 'states = ["u","w","q","theta"]\nA = [[1,2,3,4],[1,2,3],[1,2,3,4],[1,2,3,4]]\n',
    "nan.toml": 'states = ["u","w","q","theta"]\nA = [[nan,0,0,0],[0,0,0,0],[0,0,0,0],[0,0,1,0]]\n',
    "inf.toml": 'states = ["u","w","q","theta"]\nA = [[inf,0,0,0],[0,0,0,0],[0,0,0,0],[0,0,1,0]]\n',
    "unknown_state.toml": 'states = ["u","w","q","gamma"]\nA = [[0,0,0,0],[0,0,0,0],[0,0,0,0],[0,0,1,0]]\n',
    "repeated_state.toml": 'states = ["u","w","q","q"]\nA = [[0,0,0,0],[0,0,0,0],[0,0,0,0],[0,0,1,0]]\n',
    "bad_B.toml": 'states = ["u","w","q","theta"]\nA = [[0,0,0,0],[0,0,0,0],[0,0,0,0],[0,0,1,0]]\ninputs=["de"]\nB=[[1],[2]]\n',
    "incomplete_set.toml": 'states = ["u","w","q"]\nA = [[0,0,0],[0,0,0],[0,0,0]]\n',
    "alpha_no_speed.toml": 'states = ["u","alpha","q","theta"]\nA = [[0,0,0,0],[0,0,0,0],[0,0,0,0],[0,0,1,0]]\n',
    "bad_unit.toml": 'length_unit = "yd"\nstates = ["u","w","q","theta"]\nA = [[0,0,0,0],[0,0,0,0],[0,0,0,0],[0,0,1,0]]\n',
}


def run(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_analyse_json_contract(capsys):
    rc, out, err = run(["analyse", "1a", "--json", "--variant", "published"], capsys)
    assert rc == 0
    doc = json.loads(out)
    for key in ("case", "states", "inputs", "A", "modes", "coupling", "warnings"):
        assert key in doc
    assert doc["case"] == "1a" and doc["states"] == ["u", "w", "q", "theta", "v", "p", "r", "phi"]
    assert len(doc["A"]) == 8 and all(len(r) == 8 for r in doc["A"])
    assert set(doc["modes"]) == {"phugoid", "short_period", "dutch_roll", "roll", "spiral"}
    for name, m in doc["modes"].items():
        for key in ("eigenvalues", "omega_n", "zeta", "oscillatory", "time_constant", "time_to_double",
                    "time_to_half"):
            assert key in m, (name, key)
        assert all(len(e) == 2 for e in m["eigenvalues"])
    assert doc["modes"]["roll"]["omega_n"] is None and doc["modes"]["roll"]["oscillatory"] is False
    assert doc["modes"]["spiral"]["time_to_double"] > 0


def test_analyse_longitudinal_only_model(tmp_path, capsys):
    f = tmp_path / "lon.toml"
    f.write_text('states = ["theta","q","w","u"]\n'
                 'A = [[0,1,0,0],[0,-0.613,-0.00716,0.000598],[0.11,80.5,-0.655,-0.154],[-0.994,-8.91,0.151,-0.00021]]\n')
    rc, out, _ = run(["analyse", str(f), "--json"], capsys)
    assert rc == 0
    doc = json.loads(out)
    assert set(doc["modes"]) == {"phugoid", "short_period"} and doc["states"] == ["u", "w", "q", "theta"]


def test_analyse_readable_table(capsys):
    rc, out, _ = run(["analyse", "1a"], capsys)
    assert rc == 0 and "short_period" in out and "coupling" in out and "warning" in out


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_model_files_exit_2_with_one_line(tmp_path, capsys, name):
    f = tmp_path / name
    f.write_text(BAD[name])
    rc, out, err = run(["analyse", str(f)], capsys)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("fbwhq: error:") and name in err, err


@pytest.mark.parametrize("argv, needle", [
    (["analyse", "nosuch"], "unknown case 'nosuch'"),
    (["analyse", "missing/file.toml"], "no such file"),
    (["analyse", "1a", "--variant", "fancy"], "no variant 'fancy'"),
    (["analyse"], "required"),
    (["frobnicate"], "invalid choice"),
])
def test_bad_usage_exit_2(capsys, argv, needle):
    rc, out, err = run(argv, capsys)
    assert rc == 2 and err.count("\n") == 1 and needle in err, err


def test_cases_json(capsys):
    rc, out, _ = run(["cases", "--json"], capsys)
    rows = json.loads(out)
    assert rc == 0 and rows[0]["id"] == "1a"
    for key in ("id", "design", "speed", "altitude", "mass", "cg", "category", "provenance"):
        assert key in rows[0]
    assert rows[0]["category"] == "C"  # minimum speed -> Category C (MIL-F-8785C 1.3.2)


def test_analyse_starts_without_heavy_imports():
    code = ("import sys; from fbwhq.cli import main; main(['analyse','1a','--json']); "
            "heavy = [m for m in ('cvxpy','casadi','matplotlib','control') if m in sys.modules]; "
            "sys.stderr.write(repr(heavy))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stderr.strip() == "[]"


def test_library_errors_name_values_and_the_cli_adds_flags(tmp_path, capsys):
    """A model with no category: the library says what to pass (no flag); the CLI adds --category."""
    from fbwhq.errors import FbwhqError
    from fbwhq.grading import grade
    from fbwhq.model import load_model

    f = tmp_path / "nocat.toml"
    f.write_text('states = ["u","w","q","theta"]\nA = [[-0.01,0.1,0,-9.8],[-0.1,-1,50,0],[0,-0.05,-1,0],'
                 '[0,0,1,0]]\n[condition]\nspeed = 50.0\n')
    with pytest.raises(FbwhqError) as exc:
        grade(load_model(str(f)))
    assert isinstance(exc.value, ValueError)
    assert "category='A'" in str(exc.value) and "--" not in str(exc.value)
    rc, out, err = run(["grade", str(f)], capsys)
    assert rc == 2 and out == "" and "--category A|B|C" in err and err.count("\n") == 1


def test_public_face():
    import fbwhq
    from fbwhq import errors

    assert issubclass(errors.FbwhqError, ValueError) and issubclass(errors.UnknownDesignError, errors.FbwhqError)
    for name in ("load_model", "analyse", "grade", "grade_many", "design", "load_spec", "model_at", "design_cases"):
        obj = getattr(fbwhq, name)
        assert callable(obj) and obj.__doc__, name
    from fbwhq._version import __version__
    assert fbwhq.__version__ == __version__
    from fbwhq.report import build_report  # noqa: F401  (the report package keeps its entry point)


# --------------------------------------------------------------------------- issue 15: reliability
# Every case of the reliability review (issue 15) as a test: bad input -> exit 2 with one line that
# names the field, the value and what is expected; never a traceback; outputs checked before work.

LON = ('states = ["u","w","q","theta"]\n'
       'A = [[-0.00021,0.151,-8.91,-9.75],[-0.154,-0.655,80.5,-1.08],[0.000598,-0.00716,-0.613,0],[0,0,1,0]]\n')
LON_B = LON + 'inputs = ["elevon_sym"]\nB = [[1.0],[-5.0],[-1.2],[0.0]]\n'
COND = '[condition]\nspeed = 90.54\ncategory = "C"\n'

ISSUE15_BAD = {
    # [input_limits] with stated bounds (design exited 0 with "target met" on these)
    "limits_negative_bandwidth": (LON_B + COND + '[input_limits]\nelevon_sym = { deflection = 0.4, rate = 0.7, '
                                  'bandwidth = -15.0 }\n', "input_limits.elevon_sym.bandwidth = -15.0"),
    "limits_negative_deflection": (LON_B + COND + '[input_limits]\nelevon_sym = { deflection = -1.0 }\n',
                                   "input_limits.elevon_sym.deflection = -1.0"),
    "limits_zero_rate": (LON_B + COND + '[input_limits]\nelevon_sym = { rate = 0 }\n', "input_limits.elevon_sym.rate = 0"),
    "limits_string": (LON_B + 'input_limits = "none"\n' + COND, "input_limits = 'none'"),
    "limits_unknown_input": (LON_B + COND + '[input_limits]\naileron = { rate = 1.0 }\n', "input_limits.aileron: no such input"),
    # condition fields: signs, ranges, types
    "speed_tiny": (LON + '[condition]\nspeed = 1e-300\n', "condition.speed = 1e-300"),
    "speed_negative": (LON + '[condition]\nspeed = -90.0\n', "condition.speed = -90"),
    "speed_absurd": (LON + '[condition]\nspeed = 1e9\n', "condition.speed = 1e+09"),
    "mass_zero": (LON + '[condition]\nmass = 0.0\n', "condition.mass = 0"),
    "mass_negative": (LON + '[condition]\nmass = -5.0\n', "condition.mass = -5"),
    "n_alpha_negative": (LON + '[condition]\nn_alpha = -1.0\n', "condition.n_alpha = -1"),
    "theta0_huge": (LON + '[condition]\ntheta0 = 1e9\n', "condition.theta0 = 1e+09"),
    "flight_phase_list": (LON + '[condition]\nflight_phase = ["cruise"]\n', "condition.flight_phase = ['cruise']"),
    "speed_string": (LON + '[condition]\nspeed = "fast"\n', "condition.speed = 'fast'"),
    "speed_bool": (LON + '[condition]\nspeed = true\n', "condition.speed = True"),
    "speed_400_digits": (LON + '[condition]\nspeed = ' + "9" * 400 + '\n', "condition.speed"),
    # matrices: string/bool entries, huge entries, 400-digit integers
    "A_string": ('states = ["u","w","q","theta"]\nA = [[0,"x",0,0],[0,0,0,0],[0,0,0,0],[0,0,1,0]]\n',
                 "A[0][1] = 'x': expected a number"),
    "A_bool": ('states = ["u","w","q","theta"]\nA = [[0,true,0,0],[0,0,0,0],[0,0,0,0],[0,0,1,0]]\n',
               "A[0][1] = True: expected a number"),
    "A_1e300": ('states = ["u","w","q","theta"]\nA = [[1e300,0,0,0],[0,0,0,0],[0,0,0,0],[0,0,1,0]]\n', "A[0][0] = 1e+300"),
    "A_400_digits": ('states = ["u","w","q","theta"]\nA = [[' + "9" * 400 + ',0,0,0],[0,0,0,0],[0,0,0,0],[0,0,1,0]]\n',
                     "A.0.0"),
    "A_scalar": ('states = ["u","w","q","theta"]\nA = 5\n', "A = 5"),
    "B_string": (LON + 'inputs = ["de"]\nB = [["a"],[0],[0],[0]]\n', "B[0][0] = 'a'"),
    # variant must be a [variant.NAME] table
    "variant_int": (LON + 'variant = 5\n', "variant = 5"),
    "variant_list": (LON + 'variant = ["corrected"]\n', "variant = ['corrected']"),
    "variant_table": (LON + '[variant]\ncorrected = 3\n', "variant = {'corrected': 3}"),
    # nesting and size
    "deep_nesting": ('x = ' + "[" * 2000 + "]" * 2000 + '\n' + LON, "nesting deeper than 32"),
    "id_not_string": (LON + 'id = 5\n', "id = 5, expected a string"),
}


@pytest.mark.parametrize("name", sorted(ISSUE15_BAD))
def test_issue15_bad_fields_exit_2_naming_field_and_value(tmp_path, capsys, name):
    text, needle = ISSUE15_BAD[name]
    f = tmp_path / f"{name}.toml"
    f.write_text(text)
    for cmd in (["analyse", str(f)], ["grade", str(f), "--category", "B"]):
        rc, out, err = run(cmd, capsys)
        assert rc == 2 and out == "", (cmd, err)
        assert err.count("\n") == 1 and "Traceback" not in err and needle in err, err
        assert len(err) < 2000


def test_issue15_design_refuses_bad_limits_and_tiny_speed_before_synthesis(tmp_path, capsys, monkeypatch):
    design_pkg = importlib.import_module("fbwhq.design")   # the package (fbwhq.design is also the verb)

    def never(*a, **k):
        raise AssertionError("synthesis ran on input that should have been refused")

    monkeypatch.setattr(design_pkg, "design", never)
    for name in ("limits_negative_bandwidth", "limits_zero_rate", "speed_tiny"):
        f = tmp_path / f"{name}.toml"
        f.write_text(ISSUE15_BAD[name][0])
        rc, out, err = run(["design", str(f)], capsys)
        assert rc == 2 and ISSUE15_BAD[name][1] in err and err.count("\n") == 1, err


def test_issue15_design_names_an_all_zero_B(tmp_path, capsys, monkeypatch):
    design_pkg = importlib.import_module("fbwhq.design")   # the package (fbwhq.design is also the verb)

    monkeypatch.setattr(design_pkg, "design", lambda *a, **k: pytest.fail("synthesis ran with B = 0"))
    f = tmp_path / "bzero.toml"
    f.write_text(LON + 'inputs = ["elevon_sym"]\nB = [[0.0],[0.0],[0.0],[0.0]]\n' + COND)
    rc, out, err = run(["design", str(f)], capsys)
    assert rc == 2 and "B is all zeros" in err and "elevon_sym" in err, err


def test_issue15_too_many_states_is_a_stated_limit(tmp_path, capsys):
    states = ["u", "w", "q", "theta"] + [f"filter:f{i}" for i in range(61)]
    n = len(states)
    rows = ",".join("[" + ",".join("0" for _ in range(n)) + "]" for _ in range(n))
    f = tmp_path / "big.toml"
    f.write_text(f"states = {json.dumps(states)}\nA = [{rows}]\n")
    rc, out, err = run(["analyse", str(f)], capsys)
    assert rc == 2 and "65 states, more than the limit of 64" in err, err


def test_issue15_huge_state_name_is_cut_in_the_message(tmp_path, capsys):
    f = tmp_path / "name.toml"
    f.write_text('states = ["u","w","q","' + "x" * 200_000 + '"]\nA = [[0,0,0,0],[0,0,0,0],[0,0,0,0],[0,0,1,0]]\n')
    rc, out, err = run(["analyse", str(f)], capsys)
    assert rc == 2 and err.count("\n") == 1 and len(err) < 1000 and "chars" in err, err[:300]


def test_issue15_special_files_and_long_names(tmp_path, capsys):
    import os

    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    loop = tmp_path / "loop.toml"
    os.symlink(loop, loop)
    cases = [
        (["grade", str(fifo)], "FIFO"),
        (["grade", "1a", "--spec", str(fifo)], "FIFO"),
        (["grade", "1a", "--spec", "/dev/zero"], "is a device"),
        (["import", "derivatives", "/dev/zero"], "is a device"),
        (["import", "derivatives", str(fifo)], "FIFO"),
        (["analyse", str(loop)], "symlink loop"),
        (["analyse", str(tmp_path)], "is a directory"),
        (["analyse", str(tmp_path / ("a" * 300 + ".toml"))], "file name too long"),
    ]
    for argv, needle in cases:
        rc, out, err = run(argv, capsys)
        assert rc == 2 and needle in err and err.count("\n") == 1, (argv, err)


@pytest.mark.parametrize("argv, needle", [
    (["import", "avl", "x.st", "--mass", "1000", "--inertia", "1,2,3,0", "--speed", "50", "--mach", "0.3"],
     "give --speed or --mach"),
    (["import", "avl", "x.st", "--control", "elevator"], "--control 'elevator': expected NAME=AVLNAME"),
    (["import", "avl", "x.st", "--speed", "nan"], "expected a finite number"),
    (["import", "avl", "x.st", "--speed", "-5"], "expected a true airspeed"),
    (["import", "avl", "x.st", "--mass", "-1"], "expected a mass"),
    (["import", "avl", "x.st", "--inertia", "1,2,nan,0"], "--inertia"),
    (["import", "avl", "x.st", "--inertia=-1,2,3,0"], "IXX, IYY, IZZ > 0"),
    (["import", "avl", "x.st", "--theta0", "1e9"], "pitch attitude"),
    (["design", "1a", "--margin", "inf"], "finite"),
    (["report", "1a", "--variant", "bogus", "--out", "OUT"], "no such variant"),
    (["manoeuvre", "1a", "2e"], "different aircraft (bwb1, bwb2)"),
    (["manoeuvre", "1a", "2a"], "different aircraft (bwb1, bwb2)"),
])
def test_issue15_option_validation(tmp_path, capsys, argv, needle):
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    rc, out, err = run(argv, capsys)
    assert rc == 2 and needle in err and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()


def test_issue15_output_paths_checked_before_the_work(tmp_path, capsys, monkeypatch):
    import os

    design_pkg = importlib.import_module("fbwhq.design")   # the package (fbwhq.design is also the verb)
    report_pkg = importlib.import_module("fbwhq.report")
    import fbwhq.seed.reproduce as repro

    monkeypatch.setattr(design_pkg, "design", lambda *a, **k: pytest.fail("design ran before --out was checked"))
    monkeypatch.setattr(repro, "reproduce", lambda *a, **k: pytest.fail("reproduce ran before --out was checked"))
    monkeypatch.setattr(report_pkg, "build_report", lambda *a, **k: pytest.fail("report ran before --out was checked"))
    a_file = tmp_path / "file.txt"
    a_file.write_text("keep")
    dangling = tmp_path / "dangling"
    os.symlink(tmp_path / "nowhere", dangling)
    long_name = str(tmp_path / ("d" * 300 + ".toml"))
    bad_files = [str(tmp_path / "missing" / "d.toml"), str(tmp_path), "/dev/null", long_name, "", str(a_file / "x")]
    for out in bad_files:
        for argv in (["design", "1a", "--out", out], ["import", "derivatives", "whatever.toml", "-o", out]):
            rc, _, err = run(argv, capsys)
            assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err, (argv, err)
    for out in [str(a_file), str(a_file / "sub"), str(dangling), "", str(tmp_path / "missing" / "deeper")]:
        for argv in (["reproduce", "--out", out], ["report", "1a", "--out", out]):
            rc, _, err = run(argv, capsys)
            assert rc == 2 and err.count("\n") == 1, (argv, err)
    assert a_file.read_text() == "keep"
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        os.chmod(ro, 0o500)
        try:
            rc, _, err = run(["design", "1a", "--out", str(ro / "d.toml")], capsys)
            assert rc == 2 and "permission denied" in err
        finally:
            os.chmod(ro, 0o700)


def test_issue15_written_files_have_umask_permissions(tmp_path, capsys):
    import os
    import stat

    old = os.umask(0o022)
    try:
        rc, _, err = run(["import", "derivatives", "tests/data/../../src/fbwhq/data/cases/1a.toml", "-o",
                          str(tmp_path / "m.toml")], capsys)
        from fbwhq.model import load_model, save_model
        p = save_model(load_model("1a"), tmp_path / "saved.toml")
    finally:
        os.umask(old)
    assert stat.S_IMODE(p.stat().st_mode) == 0o644


def test_issue15_warnings_are_collapsed(monkeypatch, capsys):
    import warnings

    import fbwhq.cli as cli

    def noisy(args):
        for i in range(22):
            warnings.warn("the same thing again", RuntimeWarning)
        for i in range(5):
            warnings.warn(f"distinct warning {i}", UserWarning)
        print("done")
        return 0

    real = cli.build_parser

    def parser():
        p = real()
        p._subparsers._group_actions[0].choices["cases"].set_defaults(func=noisy)
        return p

    monkeypatch.setattr(cli, "build_parser", parser)
    rc, out, err = run(["cases"], capsys)
    assert rc == 0 and out == "done\n"
    lines = err.splitlines()
    assert len(lines) <= cli.MAX_WARNING_LINES, err
    assert "(22 times)" in lines[0] and "more warning(s)" in lines[-1]


def test_issue15_internal_error_is_one_line_exit_3(monkeypatch, capsys):
    import fbwhq.cli as cli

    monkeypatch.delenv("FBWHQ_DEBUG", raising=False)
    real = cli.build_parser

    def parser():
        p = real()
        p._subparsers._group_actions[0].choices["cases"].set_defaults(func=lambda a: 1 / 0)
        return p

    monkeypatch.setattr(cli, "build_parser", parser)
    rc, out, err = run(["cases"], capsys)
    assert rc == 3 and err.count("\n") == 1 and "internal error: ZeroDivisionError" in err


def _fbwhq(args, **kw):
    import os

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    env.update(kw.pop("env", {}))
    return subprocess.run([sys.executable, "-m", "fbwhq", *args], capture_output=True, text=True, env=env,
                          timeout=120, **kw)


def test_issue15_enospc_on_stdout_is_exit_2_one_line():
    import os

    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full here")
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "fbwhq", "cases"], stdout=full, stderr=subprocess.PIPE, text=True,
                           env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)), timeout=120)
    assert r.returncode == 2 and r.stderr == "fbwhq: error: no space left on the device\n", r.stderr


def test_issue15_non_ascii_name_with_ascii_output(tmp_path):
    f = tmp_path / "m.toml"
    f.write_text(LON + 'name = "Überflügler ✈"\n' + COND, encoding="utf-8")
    r = _fbwhq(["grade", str(f)], env={"PYTHONIOENCODING": "ascii"})
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    r = _fbwhq(["analyse", str(f), "--json"], env={"PYTHONIOENCODING": "ascii"})
    assert r.returncode == 0 and json.loads(r.stdout)


def test_issue15_sigint_exits_130_and_sigterm_143_without_traceback_or_leftovers(tmp_path):
    import os
    import signal
    import time

    for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
        out = tmp_path / f"rep-{sig}"
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
        p = subprocess.Popen([sys.executable, "-m", "fbwhq", "report", "1a", "1b", "2a", "2b", "--out", str(out),
                              "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        deadline = time.time() + 60
        while time.time() < deadline and not any(x.name.startswith(f".{out.name}.tmp-") for x in tmp_path.iterdir()):
            time.sleep(0.05)
        time.sleep(0.3)
        p.send_signal(sig)
        _, err = p.communicate(timeout=120)
        if p.returncode == 0:      # finished before the signal arrived: nothing to check on this machine
            continue
        assert p.returncode == code and "Traceback" not in err and err.count("\n") == 1, (sig, err)
        assert [x.name for x in tmp_path.iterdir() if x.name.startswith(".")] == [], "a temporary folder was left"
        assert not out.exists()


def test_issue15_control_characters_in_names_do_not_break_the_one_line(tmp_path, capsys):
    f = tmp_path / "m.toml"
    f.write_text('states = ["u","w","q","th\x1b[31meta\u0085x\u2028y"]\nA = [[0,0,0,0],[0,0,0,0],[0,0,0,0],[0,0,1,0]]\n')
    rc, out, err = run(["analyse", str(f)], capsys)
    assert rc == 2 and len(err.splitlines()) == 1 and "\x1b" not in err and "\\x1b" in err, repr(err)
