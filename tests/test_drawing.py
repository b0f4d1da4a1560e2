"""Figures drawn half in a background process (``budget`` from the console script) and half here."""

import time

import numpy as np
import pytest
from PIL import Image

from nanotune.config import load_config
from nanotune.report import background, drawing
from nanotune.runs.budget import analyse_named

from .conftest import PAPER

P = "nanotune.report.plots:"


def slow_figure(seconds):
    """A figure function that takes its time (run in the background process by name)."""
    time.sleep(seconds)
    from nanotune.report.figures import subplots

    return subplots()[0]


def takes_anything(_arg):
    """A figure function whose argument may be anything (one that does not pickle stays in this process)."""
    from nanotune.report.figures import subplots

    return subplots()[0]


def interrupted():
    """A figure function interrupted by Ctrl-C while it draws."""
    raise KeyboardInterrupt


def _paper_figures(folder):
    loaded = load_config(PAPER)
    analyses, system = analyse_named(loaded, ["lqg_i", "cc"])
    figs = drawing.Figures()
    figs.add(P + "plot_sensitivities", folder / "sensitivities.png", analyses, system)
    figs.add(P + "plot_cumulative", folder / "cumulative_psd.png", analyses)
    figs.add(P + "plot_nyquist", folder / "nyquist.png", analyses)
    return figs


@pytest.fixture
def with_background():
    background.start()
    yield
    background.stop()


def test_background_figures_are_the_figures_drawn_here(tmp_path, with_background):
    # every other figure goes to the background process; the files are those drawn in this process
    # (same matplotlib, fonts and data: compared pixel by pixel with a margin for rendering details)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    _paper_figures(tmp_path / "a").draw()
    background.stop()
    _paper_figures(tmp_path / "b").draw()  # no background process: all here
    for name in ("sensitivities.png", "cumulative_psd.png", "nyquist.png"):
        a = np.asarray(Image.open(tmp_path / "a" / name))
        b = np.asarray(Image.open(tmp_path / "b" / name))
        assert a.shape == b.shape
        assert np.mean(np.any(a != b, axis=-1)) < 1e-3


def test_a_dead_background_process_leaves_its_figures_to_this_one(tmp_path, with_background):
    from nanotune.parallel.pool import kill

    procs = list(background.current()._processes.values())
    kill(background.current())  # the process dies (as of an out-of-memory kill)
    for _ in range(600):
        if not any(p.is_alive() for p in procs):
            break
        time.sleep(0.05)
    assert not any(p.is_alive() for p in procs)
    _paper_figures(tmp_path).draw()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cumulative_psd.png", "nyquist.png", "sensitivities.png"]
    assert background.current() is None


def test_ctrl_c_while_the_background_process_draws_kills_it(tmp_path, with_background):
    # a figure still being drawn there when this process is interrupted: the process is killed before
    # the interrupt goes on, so nothing writes into the results folder its caller then removes
    procs = list(background.current()._processes.values())
    assert procs
    figs = drawing.Figures()
    figs.add("tests.test_drawing:slow_figure", tmp_path / "away.png", 3.0)  # the background's (first) figure
    figs.add("tests.test_drawing:interrupted", tmp_path / "here.png")  # this process': Ctrl-C at once
    with pytest.raises(KeyboardInterrupt):
        figs.draw()
    assert background.current() is None
    assert not any(p.is_alive() for p in procs)  # dead when the interrupt goes on: it can write nothing later
    assert not (tmp_path / "away.png").exists()


def test_a_figure_whose_arguments_do_not_pickle_is_drawn_here_at_its_dpi(tmp_path, with_background):
    figs = drawing.Figures()
    figs.add("tests.test_drawing:takes_anything", tmp_path / "away.png", lambda: 0, dpi=50)  # the background's
    figs.add("tests.test_drawing:takes_anything", tmp_path / "here.png", 0, dpi=100)
    figs.draw()
    away, here = Image.open(tmp_path / "away.png").size, Image.open(tmp_path / "here.png").size
    # the same figure at half the resolution: half the pixels each way (to the pixel matplotlib rounds to)
    assert abs(2 * away[0] - here[0]) <= 2
    assert abs(2 * away[1] - here[1]) <= 2


def test_the_background_process_has_the_modules_of_what_it_draws_from(tmp_path):
    # a figure's arguments (analyses, the system) are unpickled there: a module that PRELOAD left out is
    # imported by the first figure instead, while this process waits for it (0.4 s of budget's 2.2 s)
    loaded = load_config(PAPER)
    jobs = [job[1] for job in _paper_figures(tmp_path).jobs]
    assert _imported_by_unpickling((jobs, loaded.config)) == []


@pytest.mark.slow  # a simulation and a subprocess
def test_the_background_process_has_the_modules_of_simulates_figures(tmp_path, monkeypatch):
    # simulate's figures are drawn from its simulations (nanotune.simulate): preloaded as well
    from nanotune.report import drawing
    from nanotune.runs.options import SimulateOptions
    from nanotune.runs.simulate import simulate_into

    captured = []
    monkeypatch.setattr(drawing.Figures, "draw", lambda self: captured.append([job[1] for job in self.jobs]))
    simulate_into(load_config(PAPER), SimulateOptions(duration=0.05, realizations=1, oversample=2), tmp_path)
    assert len(captured[0]) == 3
    assert _imported_by_unpickling(captured[0]) == []


def _imported_by_unpickling(obj) -> list[str]:
    """The modules a fresh background process (PRELOAD imported) imports to unpickle ``obj``."""
    import pickle
    import subprocess
    import sys

    code = ("import pickle, sys; from nanotune.report import background; background._preload(background.PRELOAD); "
            "before = set(sys.modules); pickle.loads(sys.stdin.buffer.read()); "
            "print(' '.join(sorted(set(sys.modules) - before)))")
    res = subprocess.run([sys.executable, "-c", code], input=pickle.dumps(obj), capture_output=True, timeout=120,
                         check=True)
    return res.stdout.decode().split()
