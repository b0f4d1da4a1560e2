"""``nanotune trajectory``: a time-optimal jerk- or snap-limited move, sampled, with its phases."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nanotune.errors import ConfigError, ModelError
from nanotune.motion.profile import DERIVATIVES, MoveLimits, plan_move, sample_move
from nanotune.report.terminal import trajectory_table
from nanotune.runs.common import check_csv_out
from nanotune.runs.options import TrajectoryOptions
from nanotune.runs.result import Artifact, CommandResult, FigureSpec, make_result

#: the most samples a trajectory CSV holds (100 s at 100 kHz)
MAX_SAMPLES = 10_000_000


def move_document(profile, Ts: float | None = None, dwell_s: float = 0.0) -> dict:
    """The description of a planned move: its limits, boxes, phases, switch times and peaks.

    Parameters
    ----------
    profile : MoveProfile
        The move.
    Ts : float, optional
        The sample time it is sampled at, s.
    dwell_s : float
        Rest after the move, s.

    Returns
    -------
    dict
        JSON-ready; times in s, the peaks in the position unit per s^k.
    """
    lim = profile.limits
    names = ("v_max", "a_max", "j_max", "s_max")
    cv = profile.constant_velocity_s()
    return {"order": lim.order, "profile": "jerk-limited" if lim.order == 3 else "snap-limited", "shape": profile.shape,
            "distance_m": lim.distance_m, "limits": dict(zip(names, lim.limits, strict=False)),
            "move_time_s": profile.duration_s, "dwell_s": dwell_s, "Ts": Ts,
            "boxes_s": list(profile.boxes_s) if profile.boxes_s is not None else None,
            "phases_s": list(profile.phases_s), "switch_times_s": list(profile.switch_times_s),
            "constant_velocity_s": list(cv) if cv else None,
            "peaks": dict(zip(("velocity", "acceleration", "jerk", "snap"), profile.peaks, strict=False)),
            "limits_reached": {n: bool(p >= L * (1 - 1e-9)) for n, p, L in zip(names, profile.peaks, lim.limits,
                                                                                  strict=False)}}


def trajectory(options: TrajectoryOptions, name: str = "trajectory.csv") -> CommandResult:
    """``trajectory`` (computes): the move sampled at ``Ts`` into ``NAME``, described in ``<stem>.json``.

    Parameters
    ----------
    options : TrajectoryOptions
        Distance, limits, sample time and dwell.
    name : str
        The CSV's file name.

    Returns
    -------
    CommandResult
        ``<stem>.json`` (:func:`move_document`); ``data`` the :class:`~nanotune.motion.profile.MoveProfile`.
    """
    o = options
    try:
        profile = plan_move(MoveLimits(o.distance_m, o.v_max, o.a_max, o.j_max, o.s_max))
    except ModelError as exc:
        raise ConfigError(str(exc), "--distance-m") from None
    steps = (profile.duration_s + o.dwell_s) / o.ts
    if steps > MAX_SAMPLES:
        raise ConfigError(f"the move takes {profile.duration_s:.4g} s: {steps:.3g} samples at --ts {o.ts:g} "
                          f"(at most {MAX_SAMPLES:g})", "--ts")
    t, x = sample_move(profile, o.ts, o.dwell_s)
    cols = ("time_s",) + DERIVATIVES[:x.shape[0]]
    doc = {**move_document(profile, o.ts, o.dwell_s), "file": name, "samples": int(t.size), "columns": list(cols),
           "nanotune": "trajectory"}
    stem = Path(name).stem

    def write_csv(path: Path) -> None:
        np.savetxt(path, np.column_stack([t, *x]), delimiter=",", header=",".join(cols), comments="", fmt="%.17g")

    return make_result("trajectory", doc, f"{stem}.json", data=profile, artifacts=(Artifact(name, write_csv),),
                       tables=lambda r: [trajectory_table(r.document)],
                       figures=(FigureSpec(f"{stem}.png", "nanotune.report.motionplots:plot_trajectory",
                                           (t, x, profile.limits.limits)),))


def check_trajectory_out(dest: Path) -> None:
    """Refuse a ``trajectory --out`` that is not a ``.csv`` or would replace a file nanotune did not write.

    Parameters
    ----------
    dest : pathlib.Path
        The CSV to write (its ``.json`` and ``.png`` go beside it).

    Raises
    ------
    ConfigError
        A ``--out`` that is not a ``.csv``, is a folder, or would replace a user's file.
    """
    check_csv_out(dest, "trajectory", (dest.with_suffix(".json"), dest.with_suffix(".png")))


__all__ = ["check_trajectory_out", "move_document", "trajectory"]
