"""Moves: time-optimal jerk- and snap-limited setpoints and the tracking error they leave.

:mod:`nanotune.motion.profile` plans the setpoints; :mod:`nanotune.motion.tracking` takes a move
through the loop and its feedforward.
"""
