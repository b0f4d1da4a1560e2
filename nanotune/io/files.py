"""Reading input files within bounds: only regular files, and no more than a documented size.

A config is at most :data:`MAX_CONFIG_BYTES`, a data file (PSD table, time
series, FRF) at most :data:`MAX_DATA_BYTES`. ``/dev/zero``, a FIFO or a folder
is refused with a one-line message instead of being read without end.
"""

from __future__ import annotations

from pathlib import Path

from nanotune.errors import ConfigError

MAX_CONFIG_BYTES = 4 * 2**20
MAX_DATA_BYTES = 64 * 2**20


def read_text(path: Path, limit: int = MAX_DATA_BYTES, encoding: str = "utf-8-sig",
              error: type[Exception] = ConfigError) -> str:
    """The text of a regular file no larger than ``limit`` bytes.

    Parameters
    ----------
    path : pathlib.Path
        The file.
    limit : int
        Largest accepted size in bytes.
    encoding : str
        Text encoding.
    error : type
        Exception raised (``ConfigError`` or ``FitError``), with the file named.

    Returns
    -------
    str
        The text.
    """
    file = str(path)

    def fail(msg: str):
        return error(msg, file) if error is ConfigError else error(f"{file}: {msg}")

    try:
        st = path.stat()
    except FileNotFoundError:
        raise fail("file not found") from None
    except OSError as exc:
        raise fail(f"cannot read the file ({exc.strerror or exc})") from None
    if path.is_dir():
        raise fail("is a folder, expected a file")
    if not path.is_file():
        raise fail("not a regular file")
    if st.st_size > limit:
        raise fail(f"file of {st.st_size / 2**20:.1f} MiB is larger than the limit of {limit / 2**20:.0f} MiB")
    try:
        return path.read_text(encoding=encoding)
    except UnicodeDecodeError as exc:
        raise fail(f"not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise fail(f"cannot read the file ({exc.strerror or exc})") from None
