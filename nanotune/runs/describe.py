"""``nanotune describe``: the plant of a config, its states in the order the weights use, poles, zeros, DC gains."""

from __future__ import annotations

from nanotune.plant.describe import PlantDescription, describe
from nanotune.system import build_plant


def describe_config(loaded) -> PlantDescription:
    """The description of a config's plant.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.

    Returns
    -------
    PlantDescription
        See :func:`nanotune.plant.describe.describe`.
    """
    return describe(build_plant(loaded.config.plant))
