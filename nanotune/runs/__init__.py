"""The application layer: one module per command, ``X(loaded, options, progress=None) -> CommandResult``.

A command computes (designs, analyses) and returns what it would write (:mod:`.result`); it prints
nothing and decides no exit status. :func:`~nanotune.runs.result.write_result` writes a result into a
folder (the caller makes that folder atomic). The CLI computes, writes, renders the result's tables
and maps its ``status`` to an exit code; ``sweep`` runs the same in workers; the Python API computes
only. The typed option models of :mod:`nanotune.runs.options` are the one contract shared by the CLI
and sweep files; the command table (:mod:`.commands`) lists every command.

Layering: runs sit above the numerical stages and above ``report`` (figures
and tables from result objects) and ``export``, because a results folder
holds figures; ``sweep`` and ``cli`` sit above runs.
"""
