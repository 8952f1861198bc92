"""Trial edges: how the off-line filters extend a finite record (see ilc_core.filters)."""

from __future__ import annotations

import numpy as np

from .trial import ILCInputError

PADDINGS = ("constant", "reflect", "reflect_odd", "zero", "periodic")
DEFAULT_PADDING = "constant"
_NP_PAD = {"constant": dict(mode="edge"), "reflect": dict(mode="reflect", reflect_type="even"),
           "reflect_odd": dict(mode="reflect", reflect_type="odd"), "zero": dict(mode="constant"),
           "periodic": dict(mode="wrap")}


def check_padding(padding: str) -> str:
    if padding not in PADDINGS:
        raise ILCInputError(f"padding must be one of {PADDINGS}, got {padding!r}")
    return padding


def check_series(series, name: str = "series") -> np.ndarray:
    array = np.asarray(series, dtype=float)
    if array.ndim not in (1, 2) or array.shape[0] == 0:
        raise ILCInputError(f"{name}: expected shape (n_samples,) or (n_samples, n_joints), got "
                            f"{array.shape}")
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        raise ILCInputError(f"{name}: non-finite value at sample {bad[0]}")
    return array


def check_n_samples(n_samples) -> int:
    if isinstance(n_samples, bool) or int(n_samples) != n_samples or int(n_samples) <= 0:
        raise ILCInputError(f"n_samples must be a positive whole number, got {n_samples!r}")
    return int(n_samples)


def pad_series(series: np.ndarray, before: int, after: int, padding: str) -> np.ndarray:
    n_samples = series.shape[0]
    if padding in ("reflect", "reflect_odd") and max(before, after) >= n_samples:
        raise ILCInputError(
            f"a trial of {n_samples} samples is too short for {padding!r} padding of "
            f"{max(before, after)} samples")
    widths = [(before, after)] + [(0, 0)] * (series.ndim - 1)
    return np.pad(series, widths, **_NP_PAD[padding])


def _pad_weights(index: int, n_samples: int, padding: str):
    """The padded value at out-of-record ``index`` as [(record index, weight), ...]."""
    last = n_samples - 1
    if padding == "zero":
        return []
    if padding == "constant":
        return [(0 if index < 0 else last, 1.0)]
    if padding == "periodic":
        return [(index % n_samples, 1.0)]
    mirrored = -index if index < 0 else 2 * last - index
    if padding == "reflect":
        return [(mirrored, 1.0)]
    edge = 0 if index < 0 else last
    return [(edge, 2.0), (mirrored, -1.0)]
