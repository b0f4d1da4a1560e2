"""report.html: self-contained, with the tables and every figure; rendered by headless Chromium, not blank."""

import base64
import io
import json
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
    assert page.count("<table>") >= 3  # figures, budget per source, margins
    assert "lqg_i" in page
    assert "phase margin" in page
    # the summary comes first, with the rms in nm; no raw JSON outside <details>
    summary = page[page.index("<section id='summary'>"):page.index("</section>")]
    doc = json.loads((out / "budget.json").read_text())
    rms_nm = doc["controllers"]["lqg_i"]["rms_m"]["total"] * 1e9
    assert f"rms <b>{rms_nm:.4g} nm</b>" in summary
    assert summary.count("<li>") == len(doc["controllers"])
    assert page.index("<section id='summary'>") < page.index("<table>")
    outside = re.sub(r"<details>.*?</details>", "", page, flags=re.S)
    assert '"controllers"' not in outside
    assert "schema_version" not in outside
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
    # what a reader sees first: the summary's verdicts, "stable" in green (#196c2e), in the top 600 px
    top = img[:600, :, :3]
    green = (np.abs(top[..., 0] - 0x19 / 255) < 0.12) & (np.abs(top[..., 1] - 0x6c / 255) < 0.12) & \
        (np.abs(top[..., 2] - 0x2e / 255) < 0.12)
    assert green.sum() > 50, "no green verdict in the first screen"
    dom = subprocess.run([_browser(), "--headless=new", "--no-sandbox", "--disable-gpu", "--dump-dom",
                          (out / "report.html").as_uri()], capture_output=True, text=True, timeout=120, check=False)
    assert 'id="summary"' in dom.stdout
    assert "nm</b>" in dom.stdout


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


@pytest.mark.parametrize(("command", "doc"), [
    ("budget", {"controllers": {"a": {"stable": False, "reason": "closed loop unstable (spectral radius 1.1)"}}}),
    ("simulate", {"controllers": {"a": {"rms_sim_m": {"total": 2e-9}, "rms_deb_m": {"total": 2.1e-9}}}}),
    ("compare", {"rows": [{"result": "x", "controller": "a", "stable": True, "rms_total_m": 1e-9,
                           "reanalysed": {"from": "tuned.yaml"}}]}),
    ("sweep", {"command": "budget", "jobs": 3}),
    ("fit", {"model": "modal", "parameters": {"mode1.f_hz": {"value": 120.0, "stderr": 0.1}}}),
    ("robust", {"controller": "a", "samples": 3, "stable_fraction": 2 / 3, "rms_m_total": {"p50": 1e-9}}),
    ("frf", {}),
])
def test_every_document_shape_gets_a_summary(tmp_path, command, doc):
    from nanotune.report.html import write_report

    page = write_report(tmp_path, command, doc).read_text()
    summary = page[page.index("<section id='summary'>"):page.index("</section>")]
    assert "<h2>Summary</h2>" in summary
    if command == "budget":
        assert "UNSTABLE" in summary
    if command == "simulate":
        assert "simulated rms 2 nm against the budget's 2.1 nm" in summary
    if command == "robust":
        assert "stable on 66.67 %" in summary


def test_log_axis_labels_are_plain_text_and_the_minor_grid_one_collection():
    """Log labels without mathtext (0.01 ... 1000 as numbers, beyond as 10 with a superscript), and the
    minor grid of a log axis at 2..9 of each decade inside the view, drawn as one collection."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from nanotune.report.figures import PlainLogFormatter, _MinorGrid, grid, save_figure, subplots

    fig, ax = subplots(layout="fixed")
    ax.loglog([0.5, 2e4], [1e-6, 1e-3])
    ax.set_xlim(0.5, 2e4)
    grid(ax)
    fmt = PlainLogFormatter()
    assert [fmt._num_to_string(v, 0.1, 1e5) for v in (0.01, 1.0, 1000.0, 1e4, 1e-5)] == \
        ["0.01", "1", "1000", "10\u2074", "10\u207b\u2075"]
    FigureCanvasAgg(fig).draw()
    minor = [c for c in ax.collections if isinstance(c, _MinorGrid)]
    assert {c._nt_which for c in minor} == {"x", "y"}
    xs = sorted(seg[0][0] for seg in next(c for c in minor if c._nt_which == "x").get_segments())
    expected = sorted(m * 10.0**d for d in range(-1, 5) for m in range(2, 10) if 0.5 < m * 10.0**d < 2e4)
    np.testing.assert_allclose(xs, expected, rtol=1e-12)
    assert len(ax.xaxis.get_minor_locator().tick_values(0.5, 2e4)) == 0  # no minor tick objects
    buf = io.BytesIO()
    save_figure(fig, buf)
    assert isinstance(ax.xaxis.get_major_formatter(), PlainLogFormatter)


def test_decimate_keeps_each_pixel_columns_ends_and_extremes():
    """M4 on a noisy line: per column its first and last point and its lowest and highest one, in order."""
    from nanotune.report.figures import decimate

    rng = np.random.default_rng(1)
    px = np.sort(rng.uniform(0, 300, 50_000))
    y = np.cumsum(rng.standard_normal(px.size))
    keep = decimate(px, y)
    assert np.all(np.diff(keep) > 0)
    assert keep.size <= 4 * 300
    col = np.floor(px).astype(int)
    for c in np.unique(col):
        mine, kept = np.flatnonzero(col == c), keep[col[keep] == c]
        assert kept[0] == mine[0]
        assert kept[-1] == mine[-1]
        assert y[kept].min() == y[mine].min()
        assert y[kept].max() == y[mine].max()


def test_a_long_line_is_saved_decimated_and_drawn_as_in_full(tmp_path, monkeypatch):
    """A 200,000-point log-frequency line is saved with at most 8 points per pixel column, the same pixels to
    antialiasing; a Nyquist-like curve (x back and forth), a staircase and a line of markers are drawn as they are."""
    from PIL import Image

    from nanotune.report import figures

    f = np.logspace(0, 5, 200_000)
    y = 1.0 / np.abs(1 + 1j * f / 300 - (f / 3000) ** 2) * (1 + 0.3 * np.sin(f / 7))
    t = np.linspace(0, 20 * np.pi, 200_000)

    def draw(path):
        fig, (a1, a2) = figures.subplots(1, 2, figsize=(8, 3), layout="fixed")
        a1.loglog(f, y)
        a1.semilogx(f[::1000], y[::1000], "o", ms=2)
        a2.plot(np.cos(t) * t, np.sin(t) * t)
        a2.step(t, np.sin(t), where="post")
        figures.save_figure(fig, path)
        return [len(line.get_xdata()) for line in a1.get_lines() + a2.get_lines()]

    kept = draw(tmp_path / "decimated.png")
    m = figures.MARGIN_IN
    columns = figures.DPI * (8 - m["left"] - m["right"] - m["gap_x"]) / 2  # one axes' width in pixels
    assert kept[0] <= 4 * figures.SUBCOLUMNS * columns + 4
    assert kept[1:] == [200, 200_000, 200_000]
    monkeypatch.setattr(figures, "DECIMATE_ABOVE", np.inf)
    assert draw(tmp_path / "full.png") == [200_000, 200, 200_000, 200_000]
    a, b = (np.asarray(Image.open(tmp_path / n).convert("L"), dtype=int) for n in ("decimated.png", "full.png"))
    assert a.shape == b.shape
    assert np.mean(np.abs(a - b) > 64) < 1e-3  # antialiased edges of some steep segments differ (1.7e-4 here)


def test_the_report_carries_what_the_terminal_says(tmp_path):
    """Every message (warnings, notes, UNMET and DISAGREE lines) is in the summary; export's verdict is the check's."""
    from nanotune.report.html import write_report

    msgs = ("warning: y: coherence below 0.8 at 40 % of the frequencies", "DISAGREE lqg_i sensor: -12 %",
            "note: something <b>bold</b>")
    doc = {"controllers": {"k": {"nx": 3, "realization": "modal", "condition_number": 12.0,
                                 "check": {"max_rel_err_double": 1e-14, "max_rel_err_float": 2e-7,
                                           "spectral_radius_float": 0.9824, "stable_float": True}}}}
    page = write_report(tmp_path, "export", doc, msgs).read_text()
    summary = page[page.index("<section id='summary'>"):page.index("</section>")]
    assert "float export stable</span> (ρ 0.9824)" in summary
    assert "stability unknown" not in page
    assert "<li class='warn'>warning: y: coherence below 0.8" in summary
    assert "<li class='bad'>DISAGREE lqg_i" in summary
    assert "&lt;b&gt;bold&lt;/b&gt;" in summary  # a message is text, not markup
    assert "<h2>Exported controllers</h2>" in page


def test_the_report_names_the_bandwidth_and_the_unit(tmp_path):
    from nanotune.report.html import write_report

    doc = {"controllers": {"a": {"stable": True, "f3db_hz": 494.0, "bandwidth_hz": 197.6,
                                 "rms_m": {"sensor": 2e-9, "total": 2e-9}}},
           "bandwidth_definition": "s", "units": {"position": "rad", "input": "V"}}
    page = write_report(tmp_path, "budget", doc).read_text()
    assert "f3dB |S| 197.6 Hz" in page
    assert "f3dB 494" not in page
    assert "rms <b>2 nrad</b>" in page  # 2e-9 in the document's unit, rad
    assert "sensor [nrad]" in page


@pytest.mark.slow
def test_no_table_of_the_report_is_clipped_on_a_1366_px_screen(tmp_path):
    out = tmp_path / "b"
    r = runner.invoke(app, ["budget", str(ROOT / "configs" / "pechgraber2024.yaml"), "--out", str(out),
                            "--set", "analysis.grid.points=300"])
    assert r.exit_code == 0, r.output
    page = (out / "report.html").read_text()
    probe = ("<script>document.body.setAttribute('data-clipped', [...document.querySelectorAll('.wrap')]"
             ".filter(d => d.scrollWidth > d.clientWidth + 1).length)</script></body>")
    (tmp_path / "probe.html").write_text(page.replace("</body>", probe))
    dom = subprocess.run([_browser(), "--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1366,900",
                          "--dump-dom", (tmp_path / "probe.html").as_uri()], capture_output=True, text=True,
                         timeout=120, check=False)
    m = re.search(r'data-clipped="(\d+)"', dom.stdout)
    assert m, dom.stderr[-500:]
    assert m.group(1) == "0"  # every table fits the page: nothing scrolls out of sight
