"""A resolved config that loads from any folder: its data files inlined (``config.resolved.yaml``, ``tuned.yaml``)."""

from __future__ import annotations

import copy

from nanotune.kinds import psd_points


def portable_data(loaded) -> dict:
    """The resolved config mapping with its data files inlined, loadable from any folder.

    Parameters
    ----------
    loaded : LoadedConfig
        A validated config.

    Returns
    -------
    dict
        A copy of ``loaded.data`` whose ``noise[*].table`` files are inlined as
        points, and whose ``timeseries`` sources are replaced by their Welch PSD
        as a table (the description says so).
    """
    data = copy.deepcopy(loaded.data)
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
