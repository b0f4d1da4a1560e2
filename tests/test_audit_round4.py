"""Safety round 4 (issue: what a user trips over): each reproduced case of the audit is a test.

Security: no formula, escape sequence or file content reaches a CSV, the terminal or an error message.
Data loss: nothing nanotune did not write is replaced; a run never deletes its own input; a live run's
temporary folder is never cleaned; an interrupted carry-over of a user's files is finished by the next run.
Tracebacks and nonsense: corrupt, empty, huge, looping or all-zero inputs are one-line errors (exit 2).
"""

import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.io import results
from nanotune.io.frf import read_frf

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()
ESC = "\x1b"
SECRET = "TOPSECRET-LINE"


def _one_line_error(r):
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert r.exit_code == 2, r.output
    assert len(lines) == 1, r.output
    assert lines[0].startswith("error: "), r.output
    assert "Traceback" not in r.output
    return lines[0]


def _signals(path: Path, names=("time_s", "u", "y"), n=4000, scale=1.0, constant=False):
    rng = np.random.default_rng(0)
    t = np.arange(n) / 1000.0
    u = np.zeros(n) if constant else rng.standard_normal(n) * scale
    y = np.convolve(u, [0.5, 0.3, 0.1])[:n]
    rows = "\n".join(f"{a!r},{b!r},{c!r}" for a, b, c in zip(t.tolist(), u.tolist(), y.tolist(), strict=True))
    path.write_text(",".join(names) + "\n" + rows + "\n")
    return u, y


# ---------------------------------------------------------------- security


def test_frf_csv_carries_no_name_and_no_formula(tmp_path):
    name = "=HYPERLINK(1)"
    _signals(tmp_path / "rec.csv", ("time_s", "u", name))
    r = runner.invoke(app, ["frf", str(tmp_path / "rec.csv"), "--input", "u", "--output", name, "--out",
                            str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    files = sorted(p.name for p in (tmp_path / "o").glob("frf_*.csv"))
    assert files == ["frf_HYPERLINK_1.csv"]
    text = (tmp_path / "o" / files[0]).read_text()
    assert "HYPERLINK" not in text
    assert "=" not in text
    assert text.splitlines()[1] == "frequency_hz,real,imag,coherence,std"  # std from coherence and averages
    assert json.loads((tmp_path / "o" / "frf.json").read_text())["outputs"][name]["file"] == files[0]


def test_an_escape_in_a_yaml_string_is_refused_and_never_printed(tmp_path):
    cfg = (ROOT / "configs" / "eielsen2011.yaml").read_text().replace(
        "controllers:", 'description: "\\e[2J cleared"\ncontrollers:', 1)
    p = tmp_path / "c.yaml"
    p.write_text(cfg)
    r = runner.invoke(app, ["budget", str(p), "--out", str(tmp_path / "o")])
    line = _one_line_error(r)
    assert "U+001B" in line
    assert ESC not in r.output


def test_an_escape_from_a_csv_header_reaches_the_terminal_escaped(tmp_path):
    name = f"y{ESC}[2J{ESC}[31m"
    _signals(tmp_path / "rec.csv", ("time_s", "u", name))
    r = runner.invoke(app, ["frf", str(tmp_path / "rec.csv"), "--input", "u", "--output", name, "--out",
                            str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    assert ESC not in r.output
    assert "\\x1b" in r.output  # shown, not run


def test_clean_escapes_every_control_and_bidi_character():
    from nanotune.cli.console import clean

    assert clean("a\x1b[31mb\rc\u202ed\x9be") == "a\\x1b[31mb\\x0dc\\u202ed\\x9be"
    assert clean("tab\tand\nnewline") == "tab\tand\nnewline"


@pytest.mark.parametrize("where", ["plant", "noise", "fit", "signals", "timeseries"])
def test_a_named_file_is_never_quoted_in_an_error(tmp_path, where):
    secret = tmp_path / "secret"
    secret.write_text(f"{SECRET}:x:0:0:root:/root:/bin/bash\nroot2:{SECRET}2\n")
    base = (ROOT / "configs" / "eielsen2011.yaml").read_text()
    p = tmp_path / "c.yaml"
    if where == "plant":
        p.write_text(base.split("plant:")[0] + f"plant: {{kind: frd, file: {secret}}}\n"
                     + "sampling:" + base.split("sampling:", 1)[1])
        args = ["budget", str(p)]
    elif where == "noise":
        p.write_text(base.replace("noise:", f"noise:\n  - {{name: t, location: position_sensor, table: {{file: {secret}}}}}",
                                  1))
        args = ["budget", str(p)]
    elif where == "timeseries":
        p.write_text(base.replace("noise:", "noise:\n  - {name: t, location: position_sensor, timeseries: "
                                            f"{{file: {secret}, sample_rate_hz: 1000.0}}}}", 1))
        args = ["budget", str(p)]
    elif where == "fit":
        p.write_text(base)
        args = ["fit", str(p), "--model", "modal", "--position", str(secret)]
    else:
        args = ["frf", str(secret), "--input", "u", "--output", "y", "--fs-hz", "1000"]
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "o")])
    _one_line_error(r)
    assert SECRET not in r.output
    assert "bin/bash" not in r.output


# ---------------------------------------------------------------- data loss


def _excite(out: Path, f_max="500"):
    return runner.invoke(app, ["excite", "multisine", "--f-min-hz", "5", "--f-max-hz", f_max, "--fs-hz", "2000",
                               "--period-s", "0.5", "--periods", "2", "--out", str(out)])


def test_excite_replaces_only_what_it_wrote(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    (d / "notes.csv").write_text("my notes\n")
    assert _excite(d / "a.csv").exit_code == 0
    r = _excite(d / "notes.csv")  # an excite.json is there now: still not nanotune's notes.csv
    assert "was not written by nanotune excite" in _one_line_error(r)
    assert (d / "notes.csv").read_text() == "my notes\n"
    assert _excite(d / "b.csv", "400").exit_code == 0  # a second excitation keeps the first's description
    first, second = json.loads((d / "excite.json").read_text()), json.loads((d / "b.excite.json").read_text())
    assert (first["file"], first["band_hz"][1]) == ("a.csv", 500.0)
    assert (second["file"], second["band_hz"][1]) == ("b.csv", 400.0)
    assert _excite(d / "a.csv", "300").exit_code == 0  # its own files: replaced
    assert json.loads((d / "excite.json").read_text())["band_hz"][1] == 300.0
    with (d / "a.csv").open("a") as fh:
        fh.write("0,0\n")  # the user edits it: no longer nanotune's to replace
    assert "was not written" in _one_line_error(_excite(d / "a.csv"))


def test_frf_outputs_with_one_file_name_get_two_files(tmp_path):
    _signals(tmp_path / "rec.csv", ("time_s", "a b", "a_b"))
    r = runner.invoke(app, ["frf", str(tmp_path / "rec.csv"), "--input", "a b", "--output", "a b", "--output", "a_b",
                            "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    outs = json.loads((tmp_path / "o" / "frf.json").read_text())["outputs"]
    assert sorted(o["file"] for o in outs.values()) == ["frf_a_b.csv", "frf_a_b_2.csv"]


@pytest.mark.parametrize("how", ["position", "plant", "frd"])
def test_a_run_never_replaces_the_folder_that_holds_its_input(tmp_path, how):
    meas = tmp_path / "meas"
    _signals(tmp_path / "rec.csv")
    assert runner.invoke(app, ["frf", str(tmp_path / "rec.csv"), "--input", "u", "--output", "y", "--out",
                               str(meas)]).exit_code == 0
    frf = meas / "frf_y.csv"
    before = frf.read_bytes()
    cfg = tmp_path / "c.yaml"
    if how == "plant":
        cfg.write_text(f"plant: {{kind: frd, file: {frf}}}\nsampling: {{Ts: 1.0e-3}}\n"
                       "controllers: {k: {kind: pid, k_p: 0.1}}\n")
        args = ["budget", str(cfg)]
    else:
        cfg.write_text((ROOT / "configs" / "eielsen2011.yaml").read_text())
        args = (["fit", str(cfg), "--model", "modal", "--position", str(frf)] if how == "position"
                else ["robust", str(cfg), "--frd", str(frf)])
    r = runner.invoke(app, [*args, "--out", str(meas)])
    assert "holds the input" in _one_line_error(r)
    assert frf.read_bytes() == before


def test_a_live_runs_temporary_folder_is_never_cleaned(tmp_path):
    old = time.time() - 10 * results.STALE_S
    with results.locked_temp_folder(tmp_path, ".r.tmp-") as live:
        results.write_marker(live, "budget")
        os.utime(live, (old, old))
        results.sweep_stale(tmp_path)
        assert live.is_dir()  # hours old, and still its run's
        dead = tmp_path / ".s.tmp-dead"
        dead.mkdir()
        results.write_marker(dead, "budget")
        (tmp_path / ".s.tmp-dead.lock").write_text("12345\n")  # its process died: nobody holds the lock
        results.sweep_stale(tmp_path)
        assert not dead.exists()
        assert not (tmp_path / ".s.tmp-dead.lock").exists()
        assert live.is_dir()
    assert not (tmp_path / f"{live.name}.lock").exists()


def _dead_pid() -> int:
    import subprocess

    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def _budget_into(out: Path):
    return runner.invoke(app, ["budget", str(ROOT / "configs" / "eielsen2011.yaml"), "--set",
                               "analysis.grid.points=200", "--out", str(out)])


def test_a_killed_carry_over_is_finished_by_the_next_run(tmp_path):
    out = tmp_path / "o"
    assert _budget_into(out).exit_code == 0
    # as a run killed while it carried the user's files over leaves them: in .o.old-PID, results moved in
    old = tmp_path / f".o.old-{_dead_pid()}"
    os.rename(out, old)
    (old / "mine").mkdir()
    for i in range(20):
        (old / "mine" / f"{i}.txt").write_text(str(i))
    assert _budget_into(tmp_path / "x").exit_code == 0
    os.rename(tmp_path / "x", out)
    r = _budget_into(out)
    assert r.exit_code == 0, r.output
    assert "recovered 20 file(s)" in r.output
    assert sorted(int(p.stem) for p in (out / "mine").iterdir()) == list(range(20))
    assert not old.exists()


def test_a_killed_swap_puts_the_old_folder_back(tmp_path):
    out = tmp_path / "o"
    assert _budget_into(out).exit_code == 0
    (out / "mine.txt").write_text("keep")
    os.rename(out, tmp_path / f".o.old-{_dead_pid()}")  # killed between the two renames: no o at all
    r = _budget_into(out)
    assert r.exit_code == 0, r.output
    assert (out / "mine.txt").read_text() == "keep"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="POSIX signals")
def test_ctrl_c_while_the_users_files_are_carried_over_waits_for_them(tmp_path, monkeypatch):
    out = tmp_path / "o"
    assert _budget_into(out).exit_code == 0
    for i in range(50):
        (out / f"u{i}.txt").write_text(str(i))
    real = results._carry_over

    def interrupted(old, new):
        os.kill(os.getpid(), signal.SIGINT)  # arrives in the middle of the carry-over
        return real(old, new)

    monkeypatch.setattr(results, "_carry_over", interrupted)
    r = _budget_into(out)
    assert r.exit_code == 130
    assert sorted(p.name for p in out.glob("u*.txt")) == sorted(f"u{i}.txt" for i in range(50))
    assert (out / "budget.json").is_file()
    assert not list(tmp_path.glob(".o.*"))


# ---------------------------------------------------------------- tracebacks and nonsense


def test_excite_of_huge_shape_gains_and_a_subnormal_amplitude(tmp_path):
    (tmp_path / "shape.csv").write_text("frequency_hz,gain\n1,1e308\n1000,1e308\n")
    r = runner.invoke(app, ["excite", "multisine", "--f-min-hz", "5", "--f-max-hz", "500", "--fs-hz", "2000",
                            "--period-s", "0.5", "--shape", str(tmp_path / "shape.csv"), "--out", str(tmp_path / "a.csv")])
    assert r.exit_code == 0, r.output
    u = np.genfromtxt(tmp_path / "a.csv", delimiter=",", names=True)["u"]
    assert np.all(np.isfinite(u))
    assert np.max(np.abs(u)) == pytest.approx(1.0)
    r = runner.invoke(app, ["excite", "multisine", "--f-min-hz", "5", "--f-max-hz", "500", "--fs-hz", "2000",
                            "--amplitude", "1e-320", "--out", str(tmp_path / "b.csv")])
    assert "--amplitude: expected at least 1e-12" in _one_line_error(r)


@pytest.mark.parametrize(("kind", "words"), [("zero", "the input is constant"), ("big", None), ("small", None)])
def test_frf_of_zero_or_extreme_signals(tmp_path, kind, words):
    scale = {"zero": 1.0, "big": 1e300, "small": 1e-300}[kind]
    u, y = _signals(tmp_path / "rec.csv", scale=scale, constant=kind == "zero")
    r = runner.invoke(app, ["frf", str(tmp_path / "rec.csv"), "--input", "u", "--output", "y", "--nperseg", "256",
                            "--out", str(tmp_path / "o")])
    if words:
        assert words in _one_line_error(r)
        return
    assert r.exit_code == 0, r.output
    import scipy.signal

    frf = read_frf(tmp_path / "o" / "frf_y.csv")
    u0, y0 = u / scale, y / scale  # the same record at an ordinary scale: scipy's H1 of it is the reference
    kw = {"fs": 1000.0, "nperseg": 256, "noverlap": 128}
    f, Guu = scipy.signal.welch(u0, **kw)
    _, Guy = scipy.signal.csd(u0, y0, **kw)
    np.testing.assert_allclose(frf.f_hz, f[1:], rtol=1e-12)
    np.testing.assert_allclose(frf.H, (Guy / Guu)[1:], rtol=1e-8)  # scale-free to the CSV's 10 digits


@pytest.mark.parametrize("what", ["empty", "corrupt", "bomb", "loop"])
def test_bad_signal_files_are_one_line(tmp_path, what):
    p = tmp_path / ("s.csv" if what == "loop" else "s.mat")
    if what == "empty":
        p.write_bytes(b"")
    elif what == "corrupt":
        p.write_bytes(b"MATLAB 5.0 MAT-file" + bytes(range(256)) * 4)
    elif what == "bomb":
        import scipy.io

        scipy.io.savemat(p, {"u": np.zeros(25_000_000, dtype=np.uint8)}, do_compression=True)  # 25 MB -> 25 kB
    else:
        os.symlink(tmp_path / "s2.csv", tmp_path / "s.csv")
        os.symlink(tmp_path / "s.csv", tmp_path / "s2.csv")
    r = runner.invoke(app, ["frf", str(p), "--input", "u", "--output", "y", "--fs-hz", "1000", "--out",
                            str(tmp_path / "o")])
    line = _one_line_error(r)
    if what == "bomb":
        assert "at most 20,000,000 samples" in line
    assert not (tmp_path / "o").exists()


def test_matlab_column_syntax_reads_one_based_columns(tmp_path):
    import scipy.io

    rng = np.random.default_rng(1)
    u = rng.standard_normal(4000)
    y = 0.7 * u
    scipy.io.savemat(tmp_path / "r.mat", {"sig": np.column_stack([u, y])})
    r = runner.invoke(app, ["frf", str(tmp_path / "r.mat"), "--input", "sig(:,1)", "--output", "sig(:,2)",
                            "--fs-hz", "1000", "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    np.testing.assert_allclose(read_frf(tmp_path / "o" / "frf_sig_2.csv").H, 0.7, rtol=1e-9)
    r = runner.invoke(app, ["frf", str(tmp_path / "r.mat"), "--input", "sig:0", "--output", "sig(:,3)",
                            "--fs-hz", "1000", "--out", str(tmp_path / "o2")])
    assert "has 2 column(s)" in _one_line_error(r)


def test_a_measured_plant_given_inline_runs(tmp_path):
    f = np.linspace(1, 100, 50)
    H = 1e-6 / (1j * 2 * np.pi * f) ** 2 * 1e4
    cfg = tmp_path / "c.yaml"
    cfg.write_text("plant:\n  kind: frd\n  data:\n    - file: inline\n"
                   f"      f_hz: {f.tolist()}\n      real: {H.real.tolist()}\n      imag: {H.imag.tolist()}\n"
                   "sampling: {Ts: 1.0e-3}\nnoise: [{name: s, location: position_sensor, white: 1.0e-20}]\n"
                   "controllers: {k: {kind: pid, k_p: 0.5, k_d: 0.01}}\n")
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    bad = cfg.read_text().replace("      imag: [", "      imag: [0.0, ")
    cfg.write_text(bad)
    assert "expected 50 values" in _one_line_error(runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / "p")]))


def test_a_fit_with_no_frf_is_one_line(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("plant: {kind: modal, modes: [{f_hz: 100, zeta: 0.01, gain: 1.0e-6}]}\nsampling: {Ts: 1.0e-4}\n"
                   "controllers: {k: {kind: pid, k_i: 100}}\nfit: {measurements: []}\n")
    for extra in (["--model", "modal"], ["--model", "rational", "--poles", "2"]):
        assert "no FRF measurements" in _one_line_error(runner.invoke(app, ["fit", str(cfg), *extra, "--out",
                                                                            str(tmp_path / "o")]))


@pytest.mark.parametrize(("flag", "value", "words"), [("--modes", "13", "at most 12"), ("--poles", "25", "at most 24")])
def test_fit_orders_are_bounded(tmp_path, flag, value, words):
    args = ["fit", str(ROOT / "configs" / "measured_stage.yaml"), "--model", "modal" if flag == "--modes" else "rational",
            flag, value, "--out", str(tmp_path / "o")]
    assert words in _one_line_error(runner.invoke(app, args))


def test_ctrl_c_inside_the_first_start_of_a_fit_keeps_its_best_point():
    from nanotune.fit.problem import ResponseFit
    from nanotune.fit.solve import fit

    class Line(ResponseFit):
        """|H| = a: a one-parameter fit whose fifth residual evaluation is interrupted by Ctrl-C."""

        def __init__(self):
            from nanotune.params import ParameterSet, make_parameter

            self.f, self.H, self.w = np.array([1.0, 2.0, 3.0]), np.full(3, 2.0 + 0j), np.ones(3)
            self.w_design = np.ones(3)
            self.residual_kind, self.model = "log", "line"
            self.space = ParameterSet.of([make_parameter("a", 0.01, True, 1e-6, 1e6)])
            self.x0, self.lo, self.hi = self.space.x0, self.space.lower, self.space.upper
            self.calls = 0

        def model_response(self, x, f_hz=None, out=None, model=None):
            self.calls += 1
            if self.calls == 5:  # once, after two steps of the solver: the Ctrl-C
                raise KeyboardInterrupt
            return np.full(3, 10.0 ** x[0] + 0j)

    p = Line()
    r = None
    try:
        r = fit(p)
    except KeyboardInterrupt:
        pytest.fail("the best point so far was not kept")
    assert r.interrupted
    assert abs(np.log10(r.values["a"] / 2.0)) < abs(np.log10(0.01 / 2.0))  # better than the start


def test_a_name_in_a_figure_is_text_not_a_formula():
    from nanotune.report.figures import plain_texts, subplots

    fig, ax = subplots()
    ax.plot([1, 2], [1, 2], label="$\\frac{1}{0}$ \x1b[2J")
    ax.set_title("$x^{$")  # a broken formula: mathtext would raise while drawing
    leg = ax.legend()
    plain_texts(fig)
    texts = [t for t in fig.findobj(lambda a: hasattr(a, "get_parse_math"))]
    assert texts
    assert not any(t.get_parse_math() for t in texts)
    assert leg.get_texts()[0].get_text() == "$\\frac{1}{0}$ \\x1b[2J"
    import io

    fig.savefig(io.BytesIO(), format="png")  # draws: no mathtext error
