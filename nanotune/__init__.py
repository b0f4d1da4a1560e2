"""nanotune: controller tuning and dynamic error budgets for nanopositioning stages.

The Python API (:mod:`nanotune.api`) is importable from here, loaded on first use so that
``import nanotune`` (and the command line's ``--help``) stays light::

    import nanotune as nt
    r = nt.budget("configs/pechgraber2024.yaml")
"""

import importlib

__version__ = "0.1.0"

#: the names of :mod:`nanotune.api` available as ``nanotune.NAME``
API = ("BudgetResult", "OptimizeResult", "Result", "budget", "export", "fit", "load_config", "optimize", "robust",
       "run", "simulate")
__all__ = ["__version__", *API]


def __getattr__(name: str):
    if name in API:
        return getattr(importlib.import_module("nanotune.api"), name)
    raise AttributeError(f"module 'nanotune' has no attribute {name!r}")
