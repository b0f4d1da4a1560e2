r"""Text from files and configs made safe to show: the one place that decides what may be printed or drawn.

A name from a config, a column of a CSV header or a message quoting either is data. Before it reaches a
terminal or a figure, its control characters -- an escape sequence that would clear the screen or
retitle the window, a carriage return that overwrites the line, a bidirectional override that reorders
it -- are shown as their escapes, ``\xNN`` or ``\uNNNN`` (:func:`clean`).
"""

from __future__ import annotations

import re

#: characters never shown as they are: C0 and C1 controls but newline and tab, and the Unicode
#: bidirectional marks, embeddings, overrides and isolates
_UNSAFE = re.compile("[\\x00-\\x08\\x0b-\\x1f\\x7f-\\x9f\\u061c\\u200e\\u200f\\u202a-\\u202e\\u2066-\\u2069]")


def _escape(m: re.Match) -> str:
    c = ord(m.group())
    return f"\\x{c:02x}" if c < 0x100 else f"\\u{c:04x}"


def clean(text: str) -> str:
    r"""``text`` with every control character shown as its escape (``\x1b``, ``\u202e``).

    Parameters
    ----------
    text : str
        Any text.

    Returns
    -------
    str
        The text, safe to write to a terminal or draw.
    """
    return _UNSAFE.sub(_escape, text)


__all__ = ["clean"]
