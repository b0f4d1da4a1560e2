"""Bad input through the CLI: one line naming file, line and key path; exit 2; no traceback."""

import re
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.config.loader import load_config
from nanotune.errors import ConfigError
from nanotune.plant.vca import equivalent_parameters

from .conftest import PAPER

runner = CliRunner()
TEXT = PAPER.read_text()


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    (tmp_path / "data").mkdir(exist_ok=True)
    src = PAPER.parent / "data" / "dext_synthetic.csv"
    (tmp_path / "data" / "dext_synthetic.csv").write_text(src.read_text())
    return p


def _line_of(text: str, needle: str) -> int:
    for i, line in enumerate(text.splitlines(), start=1):
        if needle in line:
            return i
    raise AssertionError(needle)


def _run_bad(tmp_path, text, *extra):
    p = _write(tmp_path, text)
    r = runner.invoke(app, ["budget", str(p), "--out", str(tmp_path / "out"), *extra])
    assert r.exit_code == 2, r.output
    out = r.output.strip()
    assert "Traceback" not in out
    assert len(out.splitlines()) == 1, out
    assert not (tmp_path / "out").exists()
    return out, p


CASES = [
    # (description, old, new, key path expected, needle for the line, words expected)
    ("wrong type", "  m: 47.0e-3       # kg", "  m: heavy", "plant.m", "  m: heavy", "expected a number"),
    ("non-positive", "  k: 4.1e+3        # N/m", "  k: -4100", "plant.k", "  k: -4100", "greater than 0"),
    ("unknown key", "  d: 8.79          # N s/m", "  dd: 8.79", "plant.dd", "  dd: 8.79", "did you mean 'd'"),
    ("unknown kind", "  kind: vca_stage", "  kind: vca_stag", "plant.kind", "kind: vca_stag", "unknown kind"),
    ("unknown location", "    location: current_sensor", "    location: current_sensr", "noise.0.location",
     "location: current_sensr", "expected one of"),
    ("vector length", "    rn: [2.3e-12, 0.57]\n    estimator: predictor",
     "    rn: [2.3e-12]\n    estimator: predictor", "controllers.lqg_i.rn", "rn: [2.3e-12]\n",
     "expected 2 values (one per measured output"),
    ("q length", "    q: [2.6e+8, 4.6e+15, 0.78, 0.17, 0.08, 0.003, 0.44, 2.4e+19]", "    q: [2.6e+8, 4.6e+15]",
     "controllers.lqg_i.q", "    q: [2.6e+8, 4.6e+15]", "expected 8 values"),
    ("unknown controller key", "    estimator: predictor\n  cc:", "    estimatr: predictor\n  cc:",
     "controllers.lqg_i.estimatr", "estimatr: predictor", "did you mean 'estimator'"),
    ("controller kind", "    kind: cascade\n", "    kind: cascad\n", "controllers.cc.kind", "kind: cascad\n",
     "unknown kind"),
]


@pytest.mark.parametrize(("desc", "old", "new", "key", "needle", "words"), CASES, ids=[c[0] for c in CASES])
def test_bad_value_names_file_line_and_key(tmp_path, desc, old, new, key, needle, words):
    assert old in TEXT, desc
    text = TEXT.replace(old, new, 1)
    out, p = _run_bad(tmp_path, text)
    line = _line_of(text, needle.rstrip("\n").splitlines()[0])
    m = re.match(rf"error: {re.escape(str(p))}:(\d+):(\d+): {re.escape(key)}: ", out)
    assert m, out
    assert int(m.group(1)) == line, out
    assert words in out, out


def test_missing_key(tmp_path):
    text = TEXT.replace("  m: 47.0e-3       # kg\n", "", 1)
    out, p = _run_bad(tmp_path, text)
    assert f"{p}:" in out
    assert "plant: missing m" in out


def test_duplicate_key(tmp_path):
    text = TEXT.replace("  d: 8.79          # N s/m", "  d: 8.79\n  d: 9.0", 1)
    out, p = _run_bad(tmp_path, text)
    line = _line_of(text, "  d: 9.0")
    assert f"{p}:{line}:3: plant.d: duplicate key" in out


def test_malformed_yaml(tmp_path):
    out, p = _run_bad(tmp_path, "plant:\n  kind: [vca_stage\n")
    assert f"{p}:" in out
    assert "malformed YAML" in out


def test_empty_file(tmp_path):
    out, p = _run_bad(tmp_path, "   \n")
    assert f"{p}:1:1: empty file" in out


def test_top_level_not_mapping(tmp_path):
    out, _ = _run_bad(tmp_path, "- 1\n- 2\n")
    assert "expected a YAML mapping" in out


def test_missing_file(tmp_path):
    r = runner.invoke(app, ["budget", str(tmp_path / "nope.yaml")])
    assert r.exit_code == 2
    assert "file not found" in r.output


def test_bad_set_override(tmp_path):
    out, _ = _run_bad(tmp_path, TEXT, "--set", "plant.m=-1")
    assert out.startswith("error: --set plant.m=-1: plant.m: expected a value greater than 0")


def test_set_unknown_path(tmp_path):
    out, _ = _run_bad(tmp_path, TEXT, "--set", "plant.mass=1")
    assert "plant.mass: unknown key (did you mean 'm'?)" in out


def test_set_malformed(tmp_path):
    out, _ = _run_bad(tmp_path, TEXT, "--set", "plant.m")
    assert "expected key.path=VALUE" in out


def test_psd_table_file_errors(tmp_path):
    p = _write(tmp_path, TEXT)
    (tmp_path / "data" / "dext_synthetic.csv").write_text("frequency_hz,psd\n1,1e-20\n2,abc\n")
    r = runner.invoke(app, ["budget", str(p), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2
    assert "dext_synthetic.csv:3: column 2 is not a finite number" in r.output
    assert "abc" not in r.output  # the file's text is never quoted


def test_unknown_controller_option(tmp_path):
    p = _write(tmp_path, TEXT)
    r = runner.invoke(app, ["budget", str(p), "--controller", "lqg", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "unknown controller 'lqg'" in r.output


def test_per_side_and_equivalent_give_same_model(tmp_path):
    base = equivalent_parameters(load_config(PAPER).config.plant.values())
    eq = load_config(PAPER, ["plant.L1=null", "plant.L_eq=45.0e-6", "plant.R_C1=null", "plant.R_C_eq=0.02"])
    assert equivalent_parameters(eq.config.plant.values()) == base


def test_both_side_and_equivalent_is_an_error():
    with pytest.raises(ConfigError, match="give either L1 or L_eq"):
        load_config(PAPER, ["plant.L_eq=45.0e-6"])


def test_set_by_noise_name():
    c = load_config(PAPER, ["noise.current_sensor.white=1.0e-11"]).config
    assert c.noise[0].white == 1e-11


@settings(max_examples=40, deadline=None)
@given(st.floats(min_value=-1e3, max_value=1e3, allow_nan=False))
def test_positive_physical_values_property(value):
    """Any positive mass loads and converts exactly; zero or negative is a ConfigError naming plant.m."""
    if value > 0:
        c = load_config(PAPER, [f"plant.m={value!r}"]).config
        assert c.plant.m == value
    else:
        with pytest.raises(ConfigError) as e:
            load_config(PAPER, [f"plant.m={value!r}"])
        assert e.value.key_path == "plant.m"


@settings(max_examples=25, deadline=None)
@given(st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12))
def test_unknown_top_level_keys_rejected(key):
    data = yaml.safe_load(TEXT)
    if key in data or key in ("plant", "sampling", "filters", "noise", "controllers", "analysis", "targets"):
        return
    with pytest.raises(ConfigError) as e:
        load_config(PAPER, [f"{key}=1"])
    assert e.value.key_path == key
    assert "unknown key" in e.value.message
