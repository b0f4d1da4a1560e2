"""The application layer: one module per command, ``X_into(loaded, options, folder, *, progress=None) -> Outcome``.

A run designs, analyses and writes every result file of its command into a
folder it is given (the caller makes that folder atomic); it prints nothing
and decides no exit status. The CLI renders the outcome and maps its
``status`` to an exit code; ``sweep`` runs the same functions in workers.
The typed option models of :mod:`nanotune.runs.options` are the one contract
shared by the CLI and sweep files.

Layering: runs sit above the numerical stages and above ``report`` (figures
and tables from result objects) and ``export``, because a results folder
holds figures; ``sweep`` and ``cli`` sit above runs.
"""
