"""Where a noise source enters the loop, and its units: one table, so that no location exists without units.

Each location has the unit of its one-sided PSD and the unit of its error
sensitivity (position error per unit of the source). The names are those of
``noise[*].location`` in a config (a test checks that the schema's list is
this table's) and of :func:`nanotune.analysis.loop.close_loop`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Location:
    """A loop location of a noise source.

    Attributes
    ----------
    name : str
        Config name.
    psd_unit : str
        Unit of the source's one-sided PSD.
    sensitivity_unit : str
        Unit of the error sensitivity (position error per source unit).
    description : str
        Where the source enters.
    """

    name: str
    psd_unit: str
    sensitivity_unit: str
    description: str


LOCATION_TABLE = {loc.name: loc for loc in (
    Location("output_disturbance", "m^2/Hz", "1", "d_ext, added to the position (output disturbance)"),
    Location("position_sensor", "m^2/Hz", "1", "n_x, added to the position measurement"),
    Location("current_sensor", "A^2/Hz", "m/A", "n_i, added to the current measurement (eq. 24)"),
    Location("input_voltage", "V^2/Hz", "m/V", "added to the actuator input after the hold"),
    Location("reference", "m^2/Hz", "1", "the set-point signal x_d itself (tracking error)"),
)}

#: the location names, in table order
LOCATIONS = tuple(LOCATION_TABLE)
#: PSD unit by location
UNITS = {k: v.psd_unit for k, v in LOCATION_TABLE.items()}
#: error-sensitivity unit by location
SENSITIVITY_UNITS = {k: v.sensitivity_unit for k, v in LOCATION_TABLE.items()}
