"""A resolved config that runs from where it is written (``config.resolved.yaml``, ``tuned.yaml``, ``fitted.yaml``).

Noise tables, recorded noise and encoder harmonics are inlined; every other file it names (a
measured plant's FRFs, ``targets.measured_frf``, an exported ``controller.json``,
``fit.measurements``) is named relative to the folder the config is written into (absolute where
no relative path leads there), so that the written config finds the same files as the original.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path

from nanotune.config.resolve import file_references
from nanotune.kinds import psd_points


def rebase_files(data: dict, base: Path | None, folder: Path) -> None:
    """Name every relative file of a raw config mapping relative to ``folder`` instead of ``base``, in place.

    Parameters
    ----------
    data : dict
        The raw mapping (its names relative to ``base``).
    base : pathlib.Path or None
        The folder they are relative to now (``None``: the working directory).
    folder : pathlib.Path
        The folder the mapping will be written into (a sibling of the final results folder
        names the files as the final folder does).
    """
    base = Path(os.path.abspath(base if base is not None else Path.cwd()))
    for container, key in file_references(data):
        if not Path(container[key]).is_absolute():
            container[key] = relative_name(base / container[key], folder)


def relative_name(path, folder: Path) -> str:
    """``path`` named relative to ``folder`` (POSIX separators; absolute where no relative path leads there).

    Parameters
    ----------
    path : str or pathlib.Path
        A file (relative names are relative to the working directory).
    folder : pathlib.Path
        The folder to name it from.

    Returns
    -------
    str
        The name.
    """
    target = os.path.normpath(os.path.abspath(path))
    try:
        return Path(os.path.relpath(target, os.path.abspath(folder))).as_posix()
    except ValueError:  # another drive
        return target


def portable_data(loaded, folder: Path | None = None) -> dict:
    """The resolved config mapping with its data files inlined or named from ``folder``.

    Parameters
    ----------
    loaded : LoadedConfig
        A validated config.
    folder : pathlib.Path, optional
        The folder the mapping is written into: its remaining file names are rewritten relative to
        it (:func:`rebase_files`). ``None`` keeps them as the config wrote them.

    Returns
    -------
    dict
        A copy of ``loaded.data`` whose ``noise[*].table`` files are inlined as
        points, and whose ``timeseries`` sources are replaced by their Welch PSD
        as a table (the description says so).
    """
    data = copy.deepcopy(loaded.data)
    if folder is not None:
        rebase_files(data, loaded.base, folder)
    for i, src in enumerate(data.get("noise") or []):
        spec = loaded.config.noise[i]
        if spec.periodic is not None and isinstance(src.get("periodic"), dict) and "from" in src["periodic"]:
            per = src["periodic"]
            note = f"harmonics inlined from {per.pop('from')}"
            per.pop("corrected", None)
            per["harmonics_m"] = list(spec.periodic.harmonics_m)
            src["description"] = f"{src['description']} ({note})" if src.get("description") else note
            continue
        if spec.timeseries is None and not isinstance(src.get("table"), dict):
            continue
        pts = psd_points(spec)
        if spec.timeseries is not None:
            pts = pts[pts[:, 1] > 0]
            del src["timeseries"]
            note = f"Welch PSD of {spec.timeseries.file} inlined"
        else:
            note = f"table inlined from {spec.table.file}"
        src["table"] = pts.tolist()
        src["description"] = f"{src['description']} ({note})" if src.get("description") else note
    return data
