"""``nanotune export --check``: compile the generated C, replay a recorded run through it, compare with nanotune.

The recording: 10,000 samples of nanotune's own controller in closed loop with the sampled plant
(hold, filters, delay states), a reference step of 10 nm at sample 100 and seeded white
measurement noise (1 nm on the position, 1 mA on the current), with the saturation of
``simulate``. The generated C (double, then float) is compiled with the system C compiler
(``cc -std=c99 -Wall -Wextra -Werror -pedantic``) and fed the recorded ``r`` and ``y``; its
``u`` is compared with the recorded one, relative to the largest ``|u|``. The closed-loop
spectral radius is computed with nanotune's controller and with the exported coefficients
rounded to float32.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from nanotune.analysis.loop import closed_loop_poles, stability_radius
from nanotune.analysis.rc_loop import delay_state_radius, unstable_roots
from nanotune.errors import ConfigError
from nanotune.export.ccode import c_sources
from nanotune.export.exported import ExportedController, as_discrete_controller
from nanotune.pipeline.system import analyse
from nanotune.simulate.tracking import run_loop

STEPS = 10_000
STEP_M = 10e-9
NOISE = (1e-9, 1e-3)  # white measurement noise on x_meas (m) and i_meas (A)
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")
FLOAT_TOL = 1e-3
#: a float export whose balanced realisation has a larger condition number than this is warned about
#: without --check (1e12: float's 6e-8 rounding can then reach the fourth digit of the output)
FLOAT_COND_WARN = 1e12


def compiler() -> str:
    """The system C compiler (``cc``), or a one-line error when there is none."""
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        raise ConfigError("--check needs a C compiler (cc) on PATH, and there is none", "--check")
    return cc


def record(system, ctrl, u_limit: float | None, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A closed-loop run of nanotune's controller: reference ``r`` (m), measurements ``y`` and control ``u`` (V).

    Parameters
    ----------
    system : System
        The analysed system (its sampled plant).
    ctrl : DiscreteController
        The controller.
    u_limit : float or None
        Saturation of ``u`` in V.
    seed : int
        Noise seed.

    Returns
    -------
    r, y, u : numpy.ndarray
        Shapes ``(STEPS,)``, ``(STEPS, ny)``, ``(STEPS,)``.
    """
    ny = ctrl.By.shape[1]
    rng = np.random.default_rng(seed)
    r = np.where(np.arange(STEPS) >= 100, STEP_M, 0.0)
    # measured states (a state feedback's inputs after the outputs) are noise-free
    noise = rng.standard_normal((STEPS, ny)) * np.array(NOISE[:ny] + (0.0,) * max(ny - len(NOISE), 0))
    lim = np.inf if u_limit is None else u_limit
    if system.plant_d is None:  # a measured plant: no loop to run; the controller replays a settling response
        k = np.arange(STEPS)
        y = noise + np.where(k >= 100, STEP_M * (1 - np.exp(-(k - 100) / 200.0)), 0.0)[:, None] * (np.arange(ny) == 0)
        return r, y, controller_run(ctrl, r, y, lim)
    _, y, u = run_loop(system.plant_d, ctrl, r, lim, noise)
    return r, y, u


def controller_run(ctrl, r: np.ndarray, y: np.ndarray, u_limit: float) -> np.ndarray:
    """The controller alone on given signals: its output ``u`` (V) for references ``r`` (m) and measurements ``y``.

    The law of ``controller.json``, saturation and anti-windup included, in its form (the C code's):
    ``xi+ = A xi + By y + Br r + Bu (sat(u) - u)``, ``u = C xi + Dy y + Dr r`` -- algebraically the
    ``(A - Bu C) xi + ... + Bu sat(u)`` of :class:`~nanotune.design.controller.DiscreteController`,
    without forming ``A - Bu C`` (a back-calculation gain makes that a difference of large terms).
    """
    n = ctrl.A.shape[0]
    xi = np.zeros(n)
    u = np.empty(r.size)
    for k in range(r.size):
        uk = float(ctrl.C[0] @ xi + ctrl.Dy[0] @ y[k] + ctrl.Dr[0, 0] * r[k])
        u[k] = uk
        xi = (ctrl.A @ xi + ctrl.By @ y[k] + ctrl.Br[:, 0] * r[k]
              + ctrl.Bu[:, 0] * (min(max(uk, -u_limit), u_limit) - uk))
    return u


def _harness(name: str, ny: int) -> str:
    return f"""#include <stdio.h>
#include "{name}.h"
int main(void)
{{
    nanotune_{name}_state s;
    double r, v;
    nanotune_{name}_real y[{max(ny, 1)}];
    int j;
    nanotune_{name}_init(&s);
    while (scanf("%lf", &r) == 1) {{
        for (j = 0; j < {ny}; ++j) {{
            if (scanf("%lf", &v) != 1) return 1;
            y[j] = (nanotune_{name}_real)v;
        }}
        printf("%.17g\\n", (double)nanotune_{name}_step(&s, (nanotune_{name}_real)r, y));
    }}
    return 0;
}}
"""


def _replay(exp: ExportedController, precision: str, harness: str, rows, folder: Path) -> np.ndarray:
    """Compile the controller's C in ``precision`` with ``harness``, feed it ``rows`` (one line each), return its output."""
    name = exp.ident
    folder.mkdir(parents=True, exist_ok=True)
    h, c = c_sources(exp, precision)
    (folder / f"{name}.h").write_text(h)
    (folder / f"{name}.c").write_text(c)
    (folder / "harness.c").write_text(harness)
    exe = folder / "harness"
    res = subprocess.run([compiler(), *CFLAGS, "-o", str(exe), str(folder / "harness.c"), str(folder / f"{name}.c")],
                         capture_output=True, text=True, check=False)
    if res.returncode:
        raise ConfigError(f"the generated C does not compile: {res.stderr.strip().splitlines()[0]}", "--check")
    data = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in rows) + "\n"
    out = subprocess.run([str(exe)], input=data, capture_output=True, text=True, check=True, timeout=120)
    return np.array(out.stdout.split(), dtype=float)


def run_c(exp: ExportedController, precision: str, r: np.ndarray, y: np.ndarray, workdir: Path) -> np.ndarray:
    """Compile the controller's C in ``precision`` with a replay harness and return its ``u`` for ``r``, ``y``."""
    return _replay(exp, precision, _harness(exp.ident, exp.ny), ((rk, *yk) for rk, yk in zip(r, y, strict=True)),
                   workdir / precision)


def _ff_harness(name: str, ny: int) -> str:
    return f"""#include <stdio.h>
#include "{name}.h"
int main(void)
{{
    nanotune_{name}_ff_state m;
    nanotune_{name}_real d[5], r_fb, y_ff[{max(ny, 1)}], u_ff;
    double v;
    int j;
    nanotune_{name}_ff_init(&m);
    for (;;) {{
        for (j = 0; j < 5; ++j) {{
            if (scanf("%lf", &v) != 1) return 0;
            d[j] = (nanotune_{name}_real)v;
        }}
        u_ff = nanotune_{name}_ff_step(&m, d, &r_fb, y_ff);
        printf("%.17g %.17g", (double)u_ff, (double)r_fb);
        for (j = 0; j < {ny}; ++j) printf(" %.17g", (double)y_ff[j]);
        printf("\\n");
    }}
}}
"""


def feedforward_reference(exp: ExportedController, d: np.ndarray) -> np.ndarray:
    """Nanotune's feedforward on setpoint derivatives ``d`` ``(steps, 5)``: rows ``[u_ff, r_fb, y_ff...]``."""
    ff = exp.feedforward
    A, B, C, k = ff["A"], ff["B"], ff["C"], np.asarray(ff["gains"])
    z = np.zeros(A.shape[0])
    out = np.empty((d.shape[0], 2 + exp.ny))
    for i, dk in enumerate(d):
        u = float(k @ dk)
        out[i] = [u, dk[0] - C[0] @ z, *(C[1:] @ z)]
        z = A @ z + B * u
    return out


def check_feedforward(exp: ExportedController, d: np.ndarray, workdir: Path) -> dict:
    """The exported feedforward's C (double and float) against :func:`feedforward_reference` on a move.

    Returns ``{max_rel_err_double, max_rel_err_float}``: the largest error of ``u_ff`` relative to its largest
    magnitude, and of ``r_fb`` and ``y_ff`` relative to the setpoint's range (they are differences of
    positions of that size: a float holds them to 6e-8 of it), the worst of the three.
    """
    ref = feedforward_reference(exp, d)
    scale = np.full(ref.shape[1], max(float(np.max(np.abs(d[:, 0]))), 1e-300))
    scale[0] = max(float(np.max(np.abs(ref[:, 0]))), 1e-300)
    err = {}
    for p in ("double", "float"):
        got = _replay(exp, p, _ff_harness(exp.ident, exp.ny), d, workdir / f"ff_{p}").reshape(ref.shape)
        err[p] = float(np.max(np.max(np.abs(got - ref), axis=0) / scale))
    return {"max_rel_err_double": err["double"], "max_rel_err_float": err["float"], "steps": int(d.shape[0])}


def _radius(system, ctrl) -> float:
    """The sampled closed loop's spectral radius; with a repetitive plug-in, its delay states included.

    Beyond :data:`~nanotune.analysis.rc_loop.MAX_DENSE_STATES` states the RC's roots are counted
    by the argument principle instead: the radius is then the base loop's, or 1 + (unstable roots).
    """
    if ctrl.plugin is not None:
        rho = delay_state_radius(system.sampled, ctrl, system.plant_d)
        if rho is not None:
            return rho
        bad, _ = unstable_roots(system.sampled, ctrl)
        if bad:
            return 1.0 + bad
    return stability_radius(closed_loop_poles(system.sampled, ctrl, system.plant_d), system.Ts, False)


def check(system, ctrl, exp: ExportedController) -> dict:
    """The ``export_check.json`` document of one controller.

    Parameters
    ----------
    system : System
        The analysed system.
    ctrl : DiscreteController
        nanotune's controller.
    exp : ExportedController
        Its export.

    Returns
    -------
    dict
        ``max_rel_err_double``, ``max_rel_err_float`` (1, relative to the largest ``|u|``),
        ``spectral_radius``, ``spectral_radius_float``, ``stable_float``, ``ok_float`` (stable and
        within :data:`FLOAT_TOL`), ``steps``, ``u_peak_v``.
    """
    r, y, u = record(system, ctrl, exp.u_limit)
    scale = max(float(np.max(np.abs(u))), 1e-300)
    with tempfile.TemporaryDirectory(prefix="nanotune-check-") as tmp:
        err = {p: float(np.max(np.abs(run_c(exp, p, r, y, Path(tmp)) - u)) / scale) for p in ("double", "float")}
    cf = as_discrete_controller(exp, np.float32)
    if system.plant_d is None:  # a measured plant: the Nyquist verdict, no poles
        from_nyquist = [analyse(system, c).stable for c in (ctrl, cf)]
        return {"max_rel_err_double": err["double"], "max_rel_err_float": err["float"], "spectral_radius": None,
                "spectral_radius_float": None, "stable": from_nyquist[0], "stable_float": from_nyquist[1],
                "stability_method": "nyquist", "ok_float": bool(from_nyquist[1] and err["float"] <= FLOAT_TOL),
                "steps": STEPS, "u_peak_v": scale}
    rho, rho_f = (_radius(system, c) for c in (ctrl, cf))
    return {"max_rel_err_double": err["double"], "max_rel_err_float": err["float"], "spectral_radius": rho,
            "spectral_radius_float": rho_f, "stable_float": bool(rho_f < 1.0),
            "ok_float": bool(rho_f < 1.0 and err["float"] <= FLOAT_TOL), "steps": STEPS, "u_peak_v": scale}
