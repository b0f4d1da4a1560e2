"""Wall time of the modal fit with no start values: the issue's 2-mode stage, and ``--modes auto``.

Cases (300 log-spaced points, 0.5 % complex noise, seeded): the 2-mode stage of
``tests/test_fit_modal.py`` at a fixed order (with and without a lag tried, as the CLI does) and
with ``auto``; an 8-mode stage with ``auto`` (every order up to 8 fitted); and the shipped sampled
measurement (997 lines) with ``auto``. Each prints its time, the order chosen and the largest
relative frequency error against the truth.

Run: ``python benchmarks/bench_fit_modal.py`` (prints one JSON line per case).
"""

import json
import time
from pathlib import Path

import numpy as np
from timing import SMOKE, tagged

from nanotune.fit.modal import fit_modal
from nanotune.fit.problem import Measurement
from nanotune.frd import Frf
from nanotune.io.frf import read_frf
from nanotune.plant.modal import ModalModel, Mode

ROOT = Path(__file__).resolve().parents[1]
F = np.logspace(np.log10(5.0), np.log10(5000.0), 300)
TWO = ModalModel((Mode(120.0, 0.03, 1e-6), Mode(1150.0, 0.008, -4e-8)), None, 0.0, None, 25e-6)
EIGHT = ModalModel(tuple(Mode(f, 0.01 + 0.002 * i, g) for i, (f, g) in enumerate(zip(
    [90.0, 210.0, 380.0, 640.0, 1000.0, 1500.0, 2300.0, 3600.0],
    [1e-6, -2e-7, 8e-8, -4e-8, 2e-8, -1e-8, 6e-9, -4e-9], strict=True))), None, 0.0, None, 20e-6)
MEASURED_TRUTH = [780.0, 2900.0]


def noisy(model: ModalModel) -> list[Measurement]:
    rng = np.random.default_rng(1)
    H = model.response(F) * (1 + 0.005 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)) / np.sqrt(2))
    return [Measurement(Frf(F, H, None, "synthetic", None), "u_pwm->x")]


def case(name: str, meas, n, truth, **kw) -> None:
    t = time.perf_counter()
    r = fit_modal(meas, n, **kw)
    dt = time.perf_counter() - t
    got = [m.f_hz for m in r.models[0].modes]
    err = max(abs(g / w - 1) for g, w in zip(got, truth, strict=False)) if len(got) == len(truth) else None
    print(json.dumps(tagged({"case": name, "seconds": round(dt, 2), "modes": len(got), "true_modes": len(truth),
                             "max_rel_f_error": err, "candidates": len(r.candidates)})))


def main():
    case("2 modes, 300 points", noisy(TWO), 2, [m.f_hz for m in TWO.modes])
    if SMOKE:
        return
    case("2 modes, --modes auto", noisy(TWO), "auto", [m.f_hz for m in TWO.modes])
    case("8 modes, --modes auto", noisy(EIGHT), "auto", [m.f_hz for m in EIGHT.modes])
    frf = read_frf(ROOT / "configs" / "data" / "measured_stage_unloaded.csv")
    case("measured_stage (997 sampled lines), --modes auto", [Measurement(frf, "u_pwm->x")], "auto",
         MEASURED_TRUTH, Ts=5e-5)
    motor_load()


def motor_load() -> None:
    """The motor-load Welch FRF of tests/synthetic.py (5,000 lines), as ``nanotune fit`` runs it: its trusted band."""
    import sys
    import tempfile

    sys.path.insert(0, str(ROOT))
    from nanotune.frd import trusted_band, trusted_lines
    from tests import synthetic as syn

    with tempfile.TemporaryDirectory() as d:
        frf = read_frf(syn.measurement(Path(d) / "welch.csv"))
    t = time.perf_counter()
    band = trusted_band(frf.f_hz, trusted_lines(frf.H, frf.coherence, frf.std))
    cut = frf.band(float(frf.f_hz[band[0]]), float(frf.f_hz[band[1]]))
    r = fit_modal([Measurement(cut, "u_pwm->x")], "auto", Ts=syn.TS)
    dt = time.perf_counter() - t
    got = [m.f_hz for m in r.models[0].modes]
    print(json.dumps(tagged({"case": f"motor-load Welch FRF ({frf.f_hz.size} lines, {cut.f_hz.size} trusted), "
                                     "--modes auto", "seconds": round(dt, 2), "modes": len(got), "true_modes": 1,
                             "max_rel_f_error": abs(got[0] / 60.0 - 1) if len(got) == 1 else None,
                             "candidates": len(r.candidates)})))


if __name__ == "__main__":
    main()
