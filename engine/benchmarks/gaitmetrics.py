"""The gait bench's measures of a pelvis and feet sampled at a fixed rate (docs/motion.md, "Measured").

>>> import numpy as np
>>> from penwalk.benchmarks.gaitmetrics import peak_vertical_acceleration, rise_and_fall
>>> t = np.arange(0, 2, 1 / 30)
>>> z = 0.02 * np.cos(2 * np.pi * t / 0.5)            # 2 cm, one cycle per 0.5 s step
>>> round(float(np.median(rise_and_fall(t, z, [0.0, 0.5, 1.0, 1.5]))), 3)
0.04
>>> round(peak_vertical_acceleration(z, 30.0), 1)     # 0.02 (2 pi / 0.5)^2 = 3.2, less the averaging
2.9

Every function takes plain arrays (times in seconds, metres, degrees) and returns numbers or
arrays of them; none knows where the samples came from, so the same code measures the human
capture and penwalk's motion (``penwalk.benchmarks.gait``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def moving_average3(z: np.ndarray) -> np.ndarray:
    """The 3-sample centred moving average (two samples shorter, aligned with ``z[1:-1]``)."""
    return np.convolve(np.asarray(z, dtype=np.float64), np.ones(3) / 3.0, mode="valid")


def vertical_acceleration(z: np.ndarray, fps: float) -> np.ndarray:
    """Second central differences of the 3-sample moving average, m/s² (aligned with ``z[2:-2]``)."""
    m = moving_average3(z)
    return (m[2:] - 2.0 * m[1:-1] + m[:-2]) * fps * fps


def peak_vertical_acceleration(z: np.ndarray, fps: float) -> float:
    """The largest magnitude of ``vertical_acceleration``, m/s²."""
    a = vertical_acceleration(z, fps)
    return float(np.max(np.abs(a))) if len(a) else float("nan")


def _steps(t: np.ndarray, strikes: Sequence[float], closed: bool = True) -> list[np.ndarray]:
    """The sample indices of each step, from one heel strike to the next (included when ``closed``)."""
    last = 1e-9 if closed else -1e-9
    return [np.flatnonzero((t >= a - 1e-9) & (t <= b + last)) for a, b in zip(strikes, strikes[1:], strict=False)]


def rise_and_fall(t: np.ndarray, z: np.ndarray, strikes: Sequence[float]) -> np.ndarray:
    """Per step (heel strike to heel strike, any foot), the highest less the lowest ``z``."""
    return np.array([float(np.ptp(z[i])) for i in _steps(t, strikes) if len(i) > 1])


def low_times(t: np.ndarray, z: np.ndarray, strikes: Sequence[float]) -> np.ndarray:
    """Per step, the seconds from the nearest heel strike to the lowest ``z`` of the step.

    Positive after the strike that begins the step, negative before the one that ends it
    (a low in the step's second half): a pelvis lowest at double support is near 0 either way.
    """
    out = []
    for (a, b), i in zip(zip(strikes, strikes[1:], strict=False), _steps(t, strikes, closed=False), strict=True):
        if len(i) > 1:
            after = float(t[i[np.argmin(z[i])]] - a)
            out.append(after if after <= 0.5 * (b - a) else after - (b - a))
    return np.array(out)


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson's correlation of two equally sampled curves (NaN if either is constant)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if len(a) < 2 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def forward_of(heading_deg: float | np.ndarray) -> np.ndarray:
    """The forward unit vector of a heading (penwalk's convention): ``(-sin h, cos h)``."""
    h = np.radians(heading_deg)
    return np.stack([-np.sin(h), np.cos(h)], axis=-1)


def along_path_offsets(pelvis_xy: np.ndarray, footprint_xy: np.ndarray, headings_deg: np.ndarray) -> np.ndarray:
    """Per footprint, how far the pelvis (at that footprint's mid-stance) is ahead of it, metres."""
    return np.einsum("ij,ij->i", np.asarray(pelvis_xy) - np.asarray(footprint_xy), forward_of(headings_deg))


def sway_offsets(pelvis_xy: np.ndarray, footprint_xy: np.ndarray) -> np.ndarray:
    """Per inner footprint of an alternating sequence, the pelvis's offset toward it from the walking line.

    The walking line at footprint ``k`` runs through the midpoint between it and the mean of its
    neighbours ``k - 1`` and ``k + 1`` (the other foot), along ``fp[k+1] - fp[k-1]``; the offset
    is measured at the footprint's mid-stance, positive toward the stance foot. Twice the mean
    is the side-to-side sway, peak to peak.
    """
    p = np.asarray(pelvis_xy, dtype=np.float64)
    f = np.asarray(footprint_xy, dtype=np.float64)
    out = []
    for k in range(1, len(f) - 1):
        centre = 0.5 * (f[k] + 0.5 * (f[k - 1] + f[k + 1]))
        d = f[k + 1] - f[k - 1]
        norm = float(np.hypot(*d))
        if norm == 0:
            continue
        lateral = np.array([d[1], -d[0]]) / norm
        toward = np.sign(lateral @ (f[k] - centre)) or 1.0
        out.append(float(toward * (lateral @ (p[k] - centre))))
    return np.array(out)


def swing_rises(t: np.ndarray, z: np.ndarray, contacts: Sequence[tuple[float, float]]) -> np.ndarray:
    """Per swing of one foot (between two of its contacts), the highest ``z`` above its stance level.

    The stance level is ``z`` at the middle of the contact the swing leaves.
    """
    out = []
    for (s0, e0), (s1, _) in zip(contacts, contacts[1:], strict=False):
        swing = (t > e0) & (t < s1)
        if not swing.any():
            continue
        level = float(np.interp(0.5 * (s0 + e0), t, z))
        out.append(float(np.max(z[swing]) - level))
    return np.array(out)
