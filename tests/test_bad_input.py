"""The hostile-and-careless-user audit as tests: every bad input is exit 2, one line, no traceback, nothing written.

One case per family of the audit (data loss, tracebacks, hangs, silently accepted nonsense,
misleading messages). Each case mutates a shipped config (or gives bad options) and runs the
CLI; the results folder must not appear and no temporary folder may be left behind.
"""

import json
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.config.loader import load_data
from nanotune.config.overrides import apply_override
from nanotune.config.yamlio import parse_yaml
from nanotune.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
P = (ROOT / "configs" / "pechgraber2024.yaml").read_text().replace(
    "file: data/dext_synthetic.csv", f"file: {ROOT / 'configs' / 'data' / 'dext_synthetic.csv'}")
E = (ROOT / "configs" / "eielsen2011.yaml").read_text()
A = (ROOT / "configs" / "antoniak_xy.yaml").read_text()
runner = CliRunner()
SMALL = ["--set", "analysis.grid.points=200"]

SS = """plant: {kind: state_space, A: [[0, 1], [-100, -1]], B: [[0], [0]], C: [[1, 0]]}
sampling: {Ts: 1.0e-4}
controllers: {p: {kind: pid, k_p: 1.0, k_i: 10.0}}
"""

# (id, base text, replacements [(old, new)], command, extra args, words expected in the message)
CASES = [
    ("nul-byte", P, [("kind: vca_stage", "kind: vca\x00_stage")], "budget", [], "control character"),
    ("bell", P, [("model: eddy_current", "model: eddy\x07current")], "budget", [], "control character"),
    ("recursive-anchor", P, [("sampling:", "loop: &a [*a]\nsampling:")], "budget", [], "recursive alias"),
    ("deep-nesting", P, [("sampling:", "x: " + "[" * 5000 + "]" * 5000 + "\nsampling:")], "budget", [], "nest"),
    ("billion-laughs", P, [("sampling:", "a: &a [x, x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a]\n"
                            "c: &c [*b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c]\n"
                            "e: &e [*d, *d, *d, *d, *d, *d, *d, *d]\nf: &f [*e, *e, *e, *e, *e, *e, *e, *e]\n"
                            "g: &g [*f, *f, *f, *f, *f, *f, *f, *f]\nsampling:")], "budget", [], "values"),
    ("merge-key", P, [("sampling:", "base: &b {Ts: 2.0e-5}\nsampling:\n  <<: *b\nsampling_x:")], "budget", [],
     "merge keys"),
    ("inf-filter", P, [("current: {cutoff_hz: 1.0e+5}", "current: {cutoff_hz: .inf}")], "budget", [], "finite"),
    ("inf-cascade-gain", P, [("k_i: 2.0e+5        #", "k_i: .inf        #")], "budget", [], "finite"),
    ("inf-notch", P, [("notch: {omega_n: 33.6e+3,", "notch: {omega_n: .inf,")], "budget", [], "finite"),
    ("inf-grid", P, [("grid: {f_min_hz: 0.1, points: 2000}", "grid: {f_min_hz: 0.1, f_max_hz: .inf}")], "budget", [],
     "finite"),
    ("inf-psd", P, [("white: 6.0e-12", "white: .inf")], "budget", [], "finite"),
    ("inf-alias", P, [("aliasing: {cutoff_hz: 1.0e+5}", "aliasing: {cutoff_hz: .inf}")], "budget", [], "finite"),
    ("bool-as-number", P, [("m: 47.0e-3", "m: true")], "budget", [], "expected a number"),
    ("sexagesimal", P, [("m: 47.0e-3", "m: 1:30")], "budget", [], "expected a number"),
    ("yes-as-bool", P, [("kind: vca_stage", "kind: vca_stage\n  extra_flag: yes")], "budget", [], "unknown key"),
    ("num-zero", E, [("num: [2.81]", "num: [0]")], "budget", [], "numerator is zero"),
    ("num-empty", E, [("num: [2.81]", "num: []")], "budget", [], "numerator"),
    ("den-zero", E, [("den: [1.0, 79.4, 2.08e+7]", "den: [0, 0, 0]")], "budget", [], "denominator is zero"),
    ("den-nan", E, [("den: [1.0, 79.4, 2.08e+7]", "den: [1.0, .nan, 2.08e+7]")], "budget", [], "finite"),
    ("gain-zero", A, [("gain: -8.38e+6", "gain: 0")], "budget", [], "zero gain"),
    ("sections-empty", A, [("  sections:\n", "  sections: []\n  old_sections:\n")], "budget", [], ""),
    ("delay-huge", A, [("V_s: 22.0", "V_s: 22.0\n  delay_s: 1000")], "budget", [], "at most"),
    ("pid-zero", E, [("  optimal:                          # the paper's optimum of eq. (22)\n    kind: damping_pi",
                      "  zero: {kind: pid, k_p: 0, k_i: 0, k_d: 0}\n  optimal:\n    kind: damping_pi")],
     "budget", [], "all gains are zero"),
    ("ss-b-zero", SS, [], "budget", [], "input matrix is zero"),
    ("discrete-f2-above-nyquist", P, [("domain: hybrid", "domain: discrete\n  f2_hz: 30000")], "budget", [],
     "Nyquist"),
    ("flatness-band-inverted", E, [("f3db_hz: 100.0", "f3db_hz: 100.0\n  flatness_band_hz: [1000, 10]")], "budget",
     [], "f_lo < f_hi"),
    ("fit-min-above-max", P, [("R_vca: {min: 1.0, max: 20.0}", "R_vca: {min: 20.0, max: 1.0}")], "budget", [],
     "min must be below max"),
    ("fit-value-inf", P, [("R_vca: {min: 1.0, max: 20.0}", "R_vca: {value: .inf}")], "budget", [], "finite"),
    ("fit-delay-outside", P, [("emphasis: log", "emphasis: log\n  delay: {value: 0.5, max: 1.0e-3}")], "budget", [],
     "inside"),
    ("missing-kind", P, [("  kind: vca_stage\n", "")], "budget", [], "missing 'kind'"),
    ("missing-keys", P, [("  G: 1.98e+3       # 1/Ohm\n", ""), ("  R_p: 1.0e+8      # 1/H\n", "")], "budget", [],
     "missing G, R_p"),
    ("too-many-controllers", E, [("controllers:\n", "controllers:\n" + "".join(
        f"  c{i}: {{kind: pid, k_p: 1.0}}\n" for i in range(70)))], "budget", [], "at most 64"),
    ("seed-negative-simulate", P, [], "simulate", ["--seed", "-1"], "--seed"),
    ("seed-negative-robust", P, [], "robust", ["--seed", "-1"], "--seed"),
    ("seed-negative-optimize", P, [], "optimize", ["--seed", "-1"], "--seed"),
    ("duration-inf", P, [], "simulate", ["--duration", "inf"], "--duration"),
    ("duration-huge", P, [], "simulate", ["--duration", "1e9"], "--duration"),
    ("realizations-huge", P, [], "simulate", ["--realizations", "100000"], "--realizations"),
    ("step-nan", P, [], "simulate", ["--step-m", "nan"], "--step-m"),
    ("step-zero", P, [], "simulate", ["--step-m", "0"], "non-zero"),
    ("set-negative-index", P, [], "budget", ["--set", "noise.-1.white=1e-12"], "negative list index"),
    ("set-bad-yaml", P, [], "budget", ["--set", "plant.m=[1, 2"], "--set plant.m=[1, 2"),
    ("set-bad-value", P, [], "budget", ["--set", "plant.m=abc"], "--set plant.m=abc"),
    ("unknown-controller", P, [], "budget", ["--controller", "nope"], "unknown controller"),
    # names are data: never a path, a NUL or a control character
    ("name-traversal", E, [("  nominal:", "  ../../x:")], "export", [], "path separator"),
    ("name-absolute", E, [("  nominal:", "  /tmp/x:")], "export", [], "path separator"),
    ("name-nul", E, [("  nominal:", '  "a\\0b":')], "export", [], "NUL"),
    ("name-dots", E, [("  nominal:", '  "..":')], "budget", [], "is not a name"),
    ("noise-name-slash", P, [("name: current_sensor", "name: a/b")], "budget", [], "path separator"),
    # finite and bounded: values that would overflow a later step
    ("notch-1e308", P, [("notch: {omega_n: 33.6e+3, D: 0.398", "notch: {omega_n: 33.6e+3, D: 1.0e+308")], "budget",
     [], "controller is not finite"),
    ("integer-5000-digits", P, [("m: 47.0e-3", "m: " + "4" * 5000)], "budget", [], "5,000 digits"),
    ("white-1e300", P, [("white: 6.0e-12", "white: 1.0e+300")], "budget", [], "beyond any noise (at most 1e+100"),
    ("sweep-workers-zero", P, [], "sweep", ["--workers", "0"], "--workers"),
]


def _run(tmp_path, text, repl, command, extra, config_name="c.yaml"):
    for old, new in repl:
        assert old in text, old
        text = text.replace(old, new, 1)
    cfg = tmp_path / config_name
    cfg.write_text(text)
    out = tmp_path / "out"
    if command == "sweep":  # a sweep file over the config
        sw = tmp_path / "s.yaml"
        sw.write_text(f"base: {cfg}\ncommand: budget\n")
        return runner.invoke(app, ["sweep", str(sw), "--out", str(out), *extra]), out
    r = runner.invoke(app, [command, str(cfg), "--out", str(out), *SMALL, *extra])
    return r, out


def _one_line_error(r):
    lines = [ln for ln in (r.stderr or r.output).splitlines() if ln.strip()]
    return lines


@pytest.mark.parametrize(("text", "repl", "command", "extra", "words"), [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, text, repl, command, extra, words):
    r, out = _run(tmp_path, text, repl, command, extra)
    lines = _one_line_error(r)
    assert r.exit_code == 2, r.output
    assert len(lines) == 1, lines
    assert lines[0].startswith("error: ")
    assert words in lines[0]
    assert "Traceback" not in r.output
    assert not out.exists()
    assert not list(tmp_path.glob(".*tmp-*"))


def test_configs_dev_zero_and_oversized(tmp_path):
    r = runner.invoke(app, ["budget", "/dev/zero", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "not a regular file" in r.output
    big = tmp_path / "big.yaml"
    big.write_text("# " + "x" * (5 * 2**20))
    r = runner.invoke(app, ["budget", str(big), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "larger than the limit" in r.output


@pytest.mark.slow
def test_out_never_replaces_a_users_folder_or_file(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(P)
    thesis = tmp_path / "thesis"
    thesis.mkdir()
    (thesis / "chapter1.tex").write_text("precious")
    afile = tmp_path / "f.txt"
    afile.write_text("also precious")
    for target in (thesis, afile, tmp_path, Path(".")):
        r = runner.invoke(app, ["budget", str(cfg), "--out", str(target), *SMALL])
        assert r.exit_code == 2, (target, r.output)
        assert "--out" in r.output
    assert (thesis / "chapter1.tex").read_text() == "precious"
    assert afile.read_text() == "also precious"
    assert cfg.is_file()
    # a folder nanotune created is replaced, with the usual permissions
    res = tmp_path / "res"
    for _ in range(2):
        r = runner.invoke(app, ["budget", str(cfg), "--out", str(res), *SMALL])
        assert r.exit_code == 0, r.output
    assert (res / ".nanotune-results").is_file()
    assert res.stat().st_mode & 0o055 == 0o055  # group/other read+execute under the default umask 022
    # a 250-character folder name works (the temporary sibling's name is shortened); 300 is past the OS limit
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / ("x" * 250)), *SMALL])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / ("y" * 300)), *SMALL])
    assert r.exit_code == 2
    assert len(_one_line_error(r)) == 1
    assert not list(tmp_path.glob(".*tmp-*"))


@pytest.mark.slow
def test_unstable_controller_has_null_figures(tmp_path):
    text = E.replace("k_i: 7.05e+9                    # V/(m s)", "k_i: 7.05e+12")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(text)
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / "o"), *SMALL])
    assert r.exit_code == 0, r.output
    c = json.loads((tmp_path / "o" / "budget.json").read_text())["controllers"]["optimal"]
    assert c["stable"] is False
    assert c["f3db_hz"] is None
    assert c["rms_m"]["total"] is None
    assert "unstable" in c["reason"]
    assert "UNSTABLE" in r.output


def test_fit_of_a_zero_frf_and_coherence_without_a_column(tmp_path):
    z = tmp_path / "z.csv"
    z.write_text("frequency_hz,real,imag\n" + "\n".join(f"{10 + k},0,0" for k in range(50)))
    r = runner.invoke(app, ["fit", str(ROOT / "configs" / "pechgraber2024.yaml"), "--current", str(z),
                            "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "zero at every frequency" in r.output
    cur = tmp_path / "nocoh.csv"
    cur.write_text("frequency_hz,real,imag\n" + "\n".join(f"{10 + k},1.0,0.1" for k in range(50)))
    r = runner.invoke(app, ["fit", str(ROOT / "configs" / "pechgraber2024.yaml"), "--current", str(cur),
                            "--set", "fit.weighting=coherence", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "coherence column" in r.output


def test_extreme_weight_is_never_a_success(tmp_path):
    from nanotune.config.schema import TargetsSpec
    from nanotune.optimize.cost import cost_from_figures

    J, _ = cost_from_figures(710.0, 1e-9, 0.1, 1.0, 1e-3, TargetsSpec(w1=1e-300))
    assert J == float("inf")


SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                    st.text(max_size=12))
DOCS = st.recursive(SCALARS, lambda ch: st.lists(ch, max_size=4) | st.dictionaries(
    st.sampled_from(["plant", "kind", "m", "Ts", "sampling", "controllers", "noise", "q", "white", "x", "table"]),
    ch, max_size=5), max_leaves=25)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc=DOCS)
def test_random_documents_are_valid_or_config_errors(doc):
    try:
        load_data(doc if isinstance(doc, dict) else {"x": doc})
    except ConfigError:
        pass


@settings(max_examples=150, deadline=None)
@given(key=st.text(max_size=20), value=st.text(max_size=30))
def test_random_set_overrides_are_valid_or_config_errors(key, value):
    data, _ = parse_yaml(P.replace("file: data/dext_synthetic.csv", "file: x.csv"), "p.yaml")
    try:
        apply_override(data, f"{key}={value}")
    except ConfigError:
        pass


#: the console script with a budget that stops inside its temporary folder (a marker file says so) until a signal
_STALLED_BUDGET = """
import sys, time
import nanotune.runs.commands as commands

marker = sys.argv[1]

def stall(*args, **kwargs):
    open(marker, "w").close()
    time.sleep(600)

commands.write_result = stall  # the writer every config command's run goes through
sys.argv = ["nanotune", *sys.argv[2:]]
from nanotune.cli import main
main()
"""


@pytest.mark.slow
def test_sigterm_during_budget_leaves_no_temporary_folder(tmp_path):
    # the run waits inside its temporary folder for the signal: a faster budget cannot finish before it lands
    import signal
    import subprocess
    import sys
    import time

    cfg = tmp_path / "c.yaml"
    cfg.write_text(P)
    out, inside = tmp_path / "res", tmp_path / "inside"
    proc = subprocess.Popen([sys.executable, "-c", _STALLED_BUDGET, str(inside), "budget", str(cfg), "--out", str(out),
                             *SMALL], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    for _ in range(3000):
        if inside.exists() or proc.poll() is not None:
            break
        time.sleep(0.02)
    assert inside.exists(), proc.stderr.read() if proc.poll() is not None else "the run never reached its files"
    assert list(tmp_path.glob(".res.tmp-*")), "no temporary folder"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert not list(tmp_path.glob(".res.*"))
    assert not out.exists()


@pytest.mark.parametrize(("target", "error", "words"), [
    ("nanotune.runs.common.write_json", OSError(28, "No space left on device"), "No space left on device"),
    ("nanotune.io.locks.tempfile.mkdtemp", PermissionError(13, "Permission denied"), "Permission denied"),
])
def test_a_full_disk_or_a_read_only_parent_is_one_line_and_leaves_nothing(tmp_path, monkeypatch, target, error,
                                                                          words):
    """As root, permissions and disk space cannot be taken away here: the OS errors they raise are injected."""
    def boom(*args, **kwargs):
        raise error

    monkeypatch.setattr(target, boom)
    cfg = tmp_path / "c.yaml"
    cfg.write_text(P)
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / "res"), *SMALL])
    assert r.exit_code == 2, r.output
    lines = _one_line_error(r)
    assert len(lines) == 1
    assert words in lines[0]
    assert not (tmp_path / "res").exists()
    assert not list(tmp_path.glob(".res.*"))


@pytest.mark.slow
def test_only_the_marker_makes_a_folder_nanotunes(tmp_path):
    """A user's folder holding a provenance.json that names nanotune (copied from a run) is the user's: refused,
    nothing in it touched."""
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "provenance.json").write_text(json.dumps({"nanotune": "0.1.0", "command": "budget"}))
    (mine / "thesis.tex").write_text("\\chapter{x}")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(P)
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(mine), *SMALL])
    assert r.exit_code == 2
    assert ".nanotune-results" in r.output
    assert (mine / "thesis.tex").read_text() == "\\chapter{x}"
    assert sorted(p.name for p in mine.iterdir()) == ["provenance.json", "thesis.tex"]


def test_a_file_the_user_added_to_a_results_folder_is_kept(tmp_path):
    """Rerunning replaces only the files the marker lists as nanotune's; a notebook the user added stays, with a note."""
    cfg = tmp_path / "c.yaml"
    cfg.write_text(P)
    out = tmp_path / "res"
    one = [*SMALL, "--controller", "lqg_i"]  # one loop: the folder's rules do not depend on how many
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(out), *one])
    assert r.exit_code == 0, r.output
    listed = json.loads((out / ".nanotune-results").read_text())["files"]
    assert "budget.json" in listed
    assert "report.html" in listed
    (out / "my_analysis.ipynb").write_text("{}")
    (out / "budget.json").write_text("{}")  # an edited output of nanotune's is nanotune's: replaced
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(out), *one])
    assert r.exit_code == 0, r.output
    assert (out / "my_analysis.ipynb").read_text() == "{}"
    assert json.loads((out / "budget.json").read_text())["controllers"]
    assert "kept 1 file(s)" in r.output
    assert "my_analysis.ipynb" in r.output
    assert "my_analysis.ipynb" not in json.loads((out / ".nanotune-results").read_text())["files"]
    # a marker of an earlier nanotune lists no files: everything the new run does not write is kept
    (out / ".nanotune-results").write_text(json.dumps({"command": "budget", "nanotune": "0.0.9"}))
    (out / "old_plot.png").write_text("x")
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(out), *one])
    assert r.exit_code == 0, r.output
    assert (out / "old_plot.png").is_file()
    assert (out / "my_analysis.ipynb").is_file()
    assert not list(tmp_path.glob(".res.*"))  # no temporary or old folder left beside it


def _psd_table(path, values):
    f = [0.1 * 1.2 ** k for k in range(len(values))]
    path.write_text("frequency_hz,psd\n" + "".join(f"{a:.10g},{b:.6g}\n" for a, b in zip(f, values, strict=True)))


def test_a_psd_cell_beyond_any_noise_and_a_huge_table_are_one_line(tmp_path):
    """A 1e300 cell names its line; a table over 100,000 rows is refused before any row is parsed."""
    from nanotune.io.csv_tables import MAX_PSD_ROWS

    _psd_table(tmp_path / "t.csv", [1e-20] * 9 + [1e300] + [1e-20] * 10)
    text = P.replace(f"file: {ROOT / 'configs' / 'data' / 'dext_synthetic.csv'}", f"file: {tmp_path / 't.csv'}")
    r, out = _run(tmp_path, text, [], "budget", [])
    assert r.exit_code == 2
    assert _one_line_error(r) == [f"error: {tmp_path / 't.csv'}:11: a PSD of 1e+300 unit^2/Hz is beyond any noise "
                                  "(at most 1e+100; check the unit)"]
    big = tmp_path / "big.csv"
    big.write_text("frequency_hz,psd\n" + "".join(f"{1 + k},1e-20\n" for k in range(MAX_PSD_ROWS + 1)))
    r, out = _run(tmp_path, P.replace(f"file: {ROOT / 'configs' / 'data' / 'dext_synthetic.csv'}", f"file: {big}"),
                  [], "budget", [])
    assert r.exit_code == 2
    assert "more than 100,000: decimate it" in _one_line_error(r)[0]
    assert not out.exists()


def test_a_budget_without_sources_or_that_sees_none_says_so(tmp_path):
    """noise: [] gives no rms (null and a note), not 0 nm; an implausibly loud source warns."""
    i, j = P.index("noise:"), P.index("controllers:")
    r, out = _run(tmp_path, P[:i] + "noise: []\n" + P[j:], [], "budget", [])
    assert r.exit_code == 0, r.output
    c = json.loads((out / "budget.json").read_text())["controllers"]["lqg_i"]
    assert c["rms_m"]["total"] is None
    assert "no noise source" in c["notes"]["rms_m"]
    assert "note: lqg_i: no rms" in r.output
    r, out = _run(tmp_path, P, [("white: 6.0e-12", "white: 1.0e+30")], "budget", [])
    assert r.exit_code == 0, r.output
    assert "implausible for a nanopositioning stage" in r.output


def test_a_state_feedback_that_sees_no_noise_has_no_rms(tmp_path):
    text = SS.replace("B: [[0], [0]]", "B: [[0], [100]]").replace(
        "controllers: {p: {kind: pid, k_p: 1.0, k_i: 10.0}}",
        "controllers: {k: {kind: lqr, Q: [1.0e+6, 1.0], R: 1.0}}\n"
        "noise: [{name: sensor, location: position_sensor, white: 1.0e-20}]")
    r, out = _run(tmp_path, text, [], "budget", [])
    assert r.exit_code == 0, r.output
    c = json.loads((out / "budget.json").read_text())["controllers"]["k"]
    assert c["rms_m"]["total"] is None
    assert "none of the noise sources reaches" in c["notes"]["rms_m"]


def test_periodic_lines_above_nyquist_fold_as_a_sampled_sensor_sees_them(tmp_path):
    """A harmonic at f_s - 150 Hz reaches the loop at 150 Hz: the same rms as a harmonic at 150 Hz."""
    docs = {}
    for label, f in (("alias", 50_000.0 - 150.0), ("direct", 150.0)):
        text = P.replace("  - name: current_sensor", "  - name: encoder\n    location: position_sensor\n"
                         f"    periodic: {{feedrate_m_s: {f * 4e-6}, period_m: 4.0e-6, harmonics_m: [1.0e-9]}}\n"
                         "  - name: current_sensor", 1)
        r, out = _run(tmp_path / label if (tmp_path / label).mkdir() is None else tmp_path, text, [], "budget", [])
        assert r.exit_code == 0, r.output
        docs[label] = json.loads((out / "budget.json").read_text())["controllers"]["lqg_i"]["rms_m"]["encoder"]
    assert docs["direct"] > 1e-12
    assert docs["alias"] == pytest.approx(docs["direct"], rel=1e-9)


def test_encoder_fit_refuses_a_record_that_does_not_move(tmp_path):
    p = tmp_path / "s.csv"
    p.write_text("a,b\n" + "0.5,0.25\n" * 100)
    r = runner.invoke(app, ["encoder", "fit", str(p), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "do not move" in _one_line_error(r)[0]
    assert not (tmp_path / "o").exists()


def test_encoder_fit_on_a_partial_noisy_arc_and_its_sign_rule():
    """A 120 deg arc with noise 1e-2: every one of 20 seeds within 3 standard errors of the truth (the conic
    start alone gave a = 34.5 for 1.07 in 18 of 20); the normalised parameters keep the ellipse."""
    import numpy as np

    from nanotune.encoder.heydemann import fit, normalised

    truth = {"a": 1.07, "b": 0.93, "phase_rad": 0.1, "offset_a": 0.05, "offset_b": -0.03}
    phi = np.linspace(0.0, 2 * np.pi / 3, 400)
    for seed in range(20):
        rng = np.random.default_rng(seed)
        A = truth["a"] * np.cos(phi) + truth["offset_a"] + rng.normal(0, 1e-2, phi.size)
        B = truth["b"] * np.sin(phi + truth["phase_rad"]) + truth["offset_b"] + rng.normal(0, 1e-2, phi.size)
        f = fit(A, B)
        for k, v in truth.items():
            assert abs(f.values[k] - v) < 3 * f.stderr[k] + 1e-3, (seed, k, f.values[k])
    # (a, b, T) and its equivalents are one ellipse: each normalises to the same representative
    t = np.linspace(0, 2 * np.pi, 7)
    for a, b, T in ((-1.07, -0.93, 0.1), (1.07, -0.93, 0.1 + np.pi), (-1.07, 0.93, -0.1)):
        a2, b2, T2 = normalised(a, b, T)
        assert (a2, b2) == pytest.approx((1.07, 0.93))
        assert abs(T2) <= np.pi / 2
        # the same set of points: each point of one lies on the other (up to the phase's shift or reversal)
        pts = {(round(a * np.cos(x), 9), round(b * np.sin(x + T), 9)) for x in t}
        alt = [(a2 * np.cos(x), b2 * np.sin(x + T2)) for x in np.linspace(0, 2 * np.pi, 100_001)]
        for pa, pb in pts:
            assert min(abs(pa - u) + abs(pb - v) for u, v in alt[::97]) < 1e-2


def test_encoder_fit_of_less_than_a_period_warns_and_gives_no_harmonics(tmp_path):
    import numpy as np

    phi = np.linspace(0.0, 1.5 * np.pi, 300)
    p = tmp_path / "s.csv"
    p.write_text("a,b\n" + "".join(f"{np.cos(x):.9f},{np.sin(x + 0.05):.9f}\n" for x in phi))
    out = tmp_path / "o"
    r = runner.invoke(app, ["encoder", "fit", str(p), "--out", str(out)])
    assert r.exit_code == 0, r.output
    d = json.loads((out / "encoder.json").read_text())
    assert d["covers_period"] is False
    assert d["harmonics_before_m"] is None
    assert d["phase_span_deg"] == pytest.approx(270.0, abs=0.5)
    assert "less than one period" in r.output


def test_export_escapes_names_in_c_comments_and_keeps_csv_cells_data(tmp_path):
    """A state name with '*/' cannot end the generated comment; a controller named like a formula is text in budget.csv."""
    import shutil
    import subprocess

    text = SS.replace("B: [[0], [0]]", "B: [[0], [100]]").replace(
        "controllers: {p: {kind: pid, k_p: 1.0, k_i: 10.0}}",
        'controllers: {"@SUM(1)": {kind: lqr, Q: [1.0e+6, 1.0], R: 1.0}}\n'
        'noise: [{name: "=1+1", location: position_sensor, white: 1.0e-20}]')
    text = text.replace("C: [[1, 0]]}", 'C: [[1, 0]], states: ["x */ int injected = 1; /* [m]", "v [m/s]"]}')
    r, out = _run(tmp_path, text, [], "export", [])
    assert r.exit_code == 0, r.output
    folder = out / "@SUM(1)"
    h = (folder / "_SUM_1_.h").read_text()
    assert "*/ int injected" not in h
    assert "x * / int injected = 1; / * [m]" in h
    if shutil.which("cc"):
        c = folder / "t.c"
        c.write_text('#include "_SUM_1_.h"\nint main(void) { return injected; }\n')
        res = subprocess.run(["cc", "-std=c99", "-c", str(c), "-o", str(tmp_path / "t.o")], capture_output=True)
        assert res.returncode != 0  # no symbol 'injected' came out of the comment
    r, out = _run(tmp_path, text, [], "budget", [])
    header = (out / "budget.csv").read_text().splitlines()[0]
    assert header.startswith("frequency_hz,")
    assert "'@SUM(1).'=1+1" not in header  # one cell, one prefix
    assert ",'@SUM(1).=1+1" in header


def test_budget_strict_fails_on_an_unstable_controller(tmp_path):
    text = E.replace("k_i: 7.05e+9                    # V/(m s)", "k_i: 7.05e+12")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(text)
    r = runner.invoke(app, ["budget", str(cfg), "--controller", "optimal", "--strict", "--out", str(tmp_path / "o"),
                            *SMALL])
    assert r.exit_code == 1, r.output  # the results are written, the run fails
    assert (tmp_path / "o" / "budget.json").is_file()
    r = runner.invoke(app, ["budget", str(cfg), "--controller", "nominal", "--strict", "--out", str(tmp_path / "n"),
                            *SMALL])
    assert r.exit_code == 0, r.output


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="POSIX signals")
def test_a_signal_while_the_results_folder_is_made_removes_it(tmp_path, monkeypatch):
    """A Ctrl-C that arrives while the temporary folder is being made waits for it, then stops the run inside
    the block that removes the folder (the CI saw SIGTERM land between mkdtemp and that block)."""
    import os
    import signal

    from nanotune.io import results

    real = results.write_marker

    def marker_then_ctrl_c(folder, command, files=None):
        real(folder, command, files)
        if files is None:  # the marker written at creation
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(results, "write_marker", marker_then_ctrl_c)
    ran = []
    # Python's own Ctrl-C handler, also where this process was started ignoring SIGINT (in the background)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            with results.results_folder(tmp_path / "res", "budget"):
                ran.append(True)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    finally:
        signal.signal(signal.SIGINT, before)
    assert not ran
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="POSIX signals")
def test_a_signal_the_process_ignores_stays_ignored_while_deferred():
    """A command started in the background by a shell without job control ignores SIGINT: a deferral keeps it so."""
    import os
    import signal

    from nanotune.interrupts import deferred

    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with deferred((signal.SIGINT,)) as arrived:
            os.kill(os.getpid(), signal.SIGINT)
        assert arrived == []
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)
