"""C3D parameters as ezc3d returns them, and the units they name.

ezc3d gives the parameters as ``params[GROUP][NAME]["value"]``; long lists are continued in
``NAME2``, ``NAME3``, ... (``LABELS2``, ``SCALE2``). These helpers read them with defaults, so
the readers of :mod:`.c3d`, :mod:`.c3d_force_plates` and :mod:`.c3d_long` share one way.
"""

from __future__ import annotations

import numpy as np

#: Metres per unit of the length units C3D files use.
LENGTH_UNITS = {"mm": 1e-3, "cm": 1e-2, "dm": 0.1, "m": 1.0, "in": 0.0254, "inch": 0.0254}
#: Newton-metres per unit of moment channels.
MOMENT_UNITS = {"nmm": 1e-3, "n.mm": 1e-3, "n mm": 1e-3, "nm": 1.0, "n.m": 1.0, "n m": 1.0}
#: Newtons per unit of force channels.
FORCE_UNITS = {"n": 1.0, "kn": 1e3}


def param_value(params, group: str, name: str, default=None):
    """``GROUP:NAME``'s value, or ``default`` where the file has no such parameter."""
    try:
        return params[group][name]["value"]
    except KeyError:
        return default


def first_number(params, group: str, name: str) -> float | None:
    """The first number of a numeric parameter; None if absent, empty or text."""
    value = param_value(params, group, name)
    if value is None:
        return None
    array = np.asarray(value, dtype=float).ravel() if not isinstance(value, list) else None
    if array is None or array.size == 0:
        return None
    return float(array[0])


def first_text(params, group: str, name: str) -> str | None:
    """The first string of a text parameter, stripped; None if absent or blank."""
    value = param_value(params, group, name)
    if isinstance(value, list) and value:
        text = str(value[0]).strip()
        return text or None
    return None


def per_channel(params, name: str, n: int, default: float) -> np.ndarray:
    """``ANALOG:NAME`` (with ``NAME2``, ... continued) for ``n`` channels, shape (n,);
    channels past the end of the list get ``default``."""
    values: list[float] = []
    suffix = ""
    index = 1
    while True:
        chunk = param_value(params, "ANALOG", name + suffix)
        if chunk is None:
            break
        values.extend(np.asarray(chunk, dtype=float).ravel().tolist())
        index += 1
        suffix = str(index)
    out = np.full(n, default)
    out[: min(n, len(values))] = values[:n]
    return out


def param_labels(params, group: str, count: int) -> list[str]:
    """``GROUP:LABELS`` (with ``LABELS2``, ... continued), stripped, padded to ``count``
    with ``unlabelled_<i>``."""
    labels: list[str] = []
    suffix, index = "", 1
    while True:
        chunk = param_value(params, group, "LABELS" + suffix)
        if chunk is None:
            break
        labels.extend(str(x).strip() for x in chunk)
        index += 1
        suffix = str(index)
    labels = labels[:count]
    labels += [f"unlabelled_{i + 1}" for i in range(len(labels), count)]
    return labels
