"""report.html: self-contained, with the tables and every figure; rendered by headless Chromium, not blank."""

import base64
import io
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread
from typer.testing import CliRunner

from nanotune.cli import app

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _browser():
    exe = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("CI must have chromium (.ci/run installs it)")
        pytest.skip("no chromium on this machine")
    return exe


@pytest.mark.slow
def test_budget_report_has_tables_and_every_figure_and_renders(tmp_path):
    out = tmp_path / "b"
    r = runner.invoke(app, ["budget", str(ROOT / "configs" / "pechgraber2024.yaml"), "--out", str(out),
                            "--set", "analysis.grid.points=300"])
    assert r.exit_code == 0, r.output
    page = (out / "report.html").read_text()
    assert "http://" not in page
    assert "https://" not in page
    assert page.count("<table>") >= 3  # controllers, margins, summary
    assert "lqg_i" in page
    assert "phase_margin" in page
    pngs = sorted(p.name for p in out.glob("*.png"))
    imgs = re.findall(r'<img alt="([^"]+)" src="data:image/png;base64,([^"]+)"', page)
    assert sorted(a for a, _ in imgs) == pngs
    for name, data in imgs:
        img = imread(io.BytesIO(base64.b64decode(data)), format="png")
        assert np.std(img) > 0.01, name  # not blank
    assert "config.resolved.yaml" in page
    assert "provenance.json" in page
    shot = tmp_path / "shot.png"
    res = subprocess.run([_browser(), "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                          f"--screenshot={shot}", "--window-size=1280,2400", (out / "report.html").as_uri()],
                         capture_output=True, text=True, timeout=120, check=False)
    assert shot.is_file(), res.stderr[-500:]
    img = imread(shot)
    assert img.shape[0] >= 2000
    assert np.std(img) > 0.05  # tables and figures drawn, not an empty page


@pytest.mark.slow
@pytest.mark.parametrize("command", ["robust", "optimize"])
def test_every_command_writes_a_report(tmp_path, command):
    extra = ["--samples", "3", "--min-stable", "0"] if command == "robust" else ["--max-iter", "2"]
    out = tmp_path / command
    r = runner.invoke(app, [command, str(ROOT / "configs" / "pechgraber2024.yaml"), "--out", str(out),
                            "--set", "analysis.grid.points=300", *extra])
    assert r.exit_code == 0, r.output
    page = (out / "report.html").read_text()
    assert f"nanotune {command}" in page
    if command == "optimize":
        assert "targets" in page
