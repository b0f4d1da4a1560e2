"""nanotune: controller tuning and dynamic error budgets for nanopositioning stages."""

__version__ = "0.1.0"
