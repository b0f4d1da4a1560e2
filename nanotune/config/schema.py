"""Typed, frozen configuration specs (pure data: no file access, no model building).

The specs live by concern -- :mod:`.base` (numbers, parameters), :mod:`.plant`, :mod:`.noise`,
:mod:`.controllers`, :mod:`.targets`, :mod:`.fitting` (fit and robust) and :mod:`.model` (the whole
:class:`Config` and its cross checks); this module gathers them under one name. Units are SI
throughout and given per field (``Field(description=...)``, from which ``docs/configuration.md``
is generated). A library user can build these objects in Python and run the whole pipeline
without a YAML file.
"""

from nanotune.config.base import *  # noqa: F403
from nanotune.config.base import _integer, _number  # noqa: F401
from nanotune.config.controllers import *  # noqa: F403
from nanotune.config.fitting import *  # noqa: F403
from nanotune.config.loopshaping import *  # noqa: F403
from nanotune.config.model import *  # noqa: F403
from nanotune.config.noise import *  # noqa: F403
from nanotune.config.plant import *  # noqa: F403
from nanotune.config.targets import *  # noqa: F403
