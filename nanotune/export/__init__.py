"""Export of a designed controller to a real-time target: realisation, ``controller.json``, C99, ``.mat``, python-control."""
