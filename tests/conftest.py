from pathlib import Path

from nanotune.parallel.threads import pin_blas

# as the CLI does: the small matrices here gain nothing from a second BLAS thread, and two test
# processes (pytest -n 2) with two BLAS threads each on two cores slow every expm down manyfold
pin_blas()

import pytest  # noqa: E402

from nanotune.config import load_config  # noqa: E402
from nanotune.plant.vca import equivalent_parameters  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "pechgraber2024.yaml"


@pytest.fixture(scope="session")
def paper_cfg():
    return load_config(PAPER).config


@pytest.fixture(scope="session")
def paper_params(paper_cfg):
    return equivalent_parameters(paper_cfg.plant.values())


def assert_close_nested(a, b, rtol=1e-9, path=""):
    """Nested dicts/lists of numbers equal to ``rtol`` (the same seed in another process agrees to rounding,
    not bit for bit: docs/commands.md, "Reproducible"); everything else equal."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            assert_close_nested(a[k], b[k], rtol, f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_close_nested(x, y, rtol, f"{path}[{i}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert b == pytest.approx(a, rel=rtol, abs=1e-300), path
    else:
        assert a == b, path


def assert_same_csv(path_a, path_b, rtol=2e-7):
    """Two CSV files equal cell by cell, numbers to ``rtol`` (the default: the 8 significant digits they are
    written with, so that a rounding difference in the last one does not count)."""
    import csv

    ra, rb = list(csv.reader(open(path_a))), list(csv.reader(open(path_b)))
    assert len(ra) == len(rb)
    for x, y in zip(ra, rb, strict=True):
        assert len(x) == len(y)
        for u, v in zip(x, y, strict=True):
            try:
                fu, fv = float(u), float(v)
            except ValueError:
                assert u == v
                continue
            assert fv == pytest.approx(fu, rel=rtol, abs=1e-300)
    return ra


def sigint_default() -> None:
    """``preexec_fn`` of a command that a test interrupts with SIGINT: the default disposition.

    A shell without job control starts background commands with SIGINT ignored, and an ignored
    SIGINT is inherited (and Python then installs no KeyboardInterrupt handler): the suite run in
    the background would otherwise send its Ctrl-C into the void.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
