"""A move as the reference (``reference: {kind: move, ...}``) and the feedforward from its derivatives."""

from __future__ import annotations

from typing import Literal, Union

from pydantic import Field, model_validator

from nanotune.config.base import NonNegativeFloat, Param, PositiveFloat, Real, Spec

#: the feedforward terms, in the order of the derivative they multiply
FEEDFORWARD_TERMS = {"position": 0, "velocity": 1, "acceleration": 2, "jerk": 3, "snap": 4}


class MoveSpec(Spec):
    """A time-optimal rest-to-rest move (jerk-limited, or snap-limited with ``s_max``).

    Its setpoint enters the loop as the reference; the budget adds its tracking error as a source of
    its own, and ``simulate --reference move`` runs it. Lengths are in the config's position unit.
    """

    kind: Literal["move"] = Field(description="move: a time-optimal rest-to-rest setpoint")
    distance_m: Real = Field(description="distance of the move (signed), position unit")
    v_max: PositiveFloat = Field(description="velocity limit, position unit per s")
    a_max: PositiveFloat = Field(description="acceleration limit, per s^2")
    j_max: PositiveFloat = Field(description="jerk limit, per s^3")
    s_max: PositiveFloat | None = Field(None, description="snap limit, per s^4: a fourth-order profile")
    dwell_s: NonNegativeFloat = Field(0.2, description="rest after the move before it is run back, s (the "
                                                       "budget and simulate run it there and back)")

    @model_validator(mode="after")
    def _moves(self) -> MoveSpec:
        if self.distance_m == 0 or abs(self.distance_m) > 1e6:
            raise ValueError("distance_m must be non-zero (and at most 1e6)")
        return self


FeedforwardGain = Union[Real, Literal["auto"], Param]


class FeedforwardSpec(Spec):
    """Feedforward from the setpoint and its derivatives: ``u_ff = k_p r + k_v v + k_a a + k_j j + k_s s``.

    A gain is a number (input unit per position unit per s^k), ``auto`` (from the model: the
    coefficient of ``s^k`` of the plant's inverse, hold and delay included -- a spring's stiffness for
    position, the damping for velocity, the rigid body's mass for acceleration, the modes' static
    compliance for snap) or
    ``{value, vary}``: ``optimize`` sets the varied gains to the least-squares minimum of the
    tracking error over the move (it is linear in them).
    """

    position: FeedforwardGain = Field(0.0, description="gain on the position, input unit per position unit (a "
                                                       "stage on a spring: its stiffness)")
    velocity: FeedforwardGain = Field(0.0, description="gain on the velocity, input unit per (position unit/s)")
    acceleration: FeedforwardGain = Field(0.0, description="gain on the acceleration, per (position unit/s^2)")
    jerk: FeedforwardGain = Field(0.0, description="gain on the jerk, per (position unit/s^3)")
    snap: FeedforwardGain = Field(0.0, description="gain on the snap, per (position unit/s^4)")

    def gains(self) -> dict:
        """``{term: gain}`` as written (numbers, ``"auto"`` or :class:`Param`)."""
        return {t: getattr(self, t) for t in FEEDFORWARD_TERMS}


__all__ = ["FEEDFORWARD_TERMS", "FeedforwardSpec", "MoveSpec"]
