"""nanotune: controller tuning and dynamic error budgets for nanopositioning stages.

The Python API (:mod:`nanotune.api`) is importable from here, loaded on first use so that
``import nanotune`` (and the command line's ``--help``) stays light::

    import nanotune as nt
    r = nt.budget("configs/pechgraber2024.yaml")
"""

import importlib
import sys
import types

__version__ = "0.1.0"

#: the names of :mod:`nanotune.api` available as ``nanotune.NAME``
API = ("BudgetResult", "OptimizeResult", "Result", "budget", "export", "fit", "load_config", "optimize", "robust",
       "run", "simulate", "trajectory")
__all__ = ["__version__", *API]


def __getattr__(name: str):
    if name in API:
        return getattr(importlib.import_module("nanotune.api"), name)
    raise AttributeError(f"module 'nanotune' has no attribute {name!r}")


class _Package(types.ModuleType):
    """``nanotune`` itself: its API functions are never replaced by the subpackages of the same name.

    Importing ``nanotune.fit`` (which running :func:`nanotune.fit` does) would bind the subpackage to
    the attribute ``fit``, and a second ``nt.fit(...)`` would call a module. The subpackages stay in
    ``sys.modules`` (``from nanotune.fit import modal`` works as ever); only the attribute is kept.
    """

    def __setattr__(self, name: str, value) -> None:
        if name in API and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
