"""Scores of a flight observer run on a real log (ROS-free): errors against a reference
speed, the consistency of the depth innovations, dead reckoning between GPS fixes."""

import math

import numpy as np

EARTH_RADIUS = 6_371_000.0


def rms(error):
    """Root mean square of the finite values [same unit]; NaN when there are none."""
    error = np.asarray(error, dtype=float)
    error = error[np.isfinite(error)]
    return float(np.sqrt(np.mean(error ** 2))) if error.size else math.nan


def coverage(estimate, std, reference, k=2.0):
    """Fraction of finite reference values within ``estimate +- k std``."""
    ok = np.isfinite(reference) & np.isfinite(estimate) & np.isfinite(std)
    if not ok.any():
        return math.nan
    return float(np.mean(np.abs(estimate[ok] - reference[ok]) <= k * std[ok]))


def nis_band(n, probability=0.95):
    """Two-sided band of the average of ``n`` normalized squared innovations of a
    consistent filter (chi-square with n degrees of freedom, divided by n)."""
    from scipy.stats import chi2
    tail = 0.5 * (1.0 - probability)
    return float(chi2.ppf(tail, n) / n), float(chi2.ppf(1.0 - tail, n) / n)


def segments(flag):
    """``[(start, end)]`` index ranges (end exclusive) of the runs where ``flag`` is True."""
    flag = np.asarray(flag, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], flag.astype(int), [0]))))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def local_en(lat, lon, lat0, lon0):
    """East and north [m] of (lat, lon) [deg] from (lat0, lon0) (equirectangular; the
    longitude difference wrapped to [-180, 180) deg, so across the antimeridian too)."""
    dlon = (np.asarray(lon, dtype=float) - lon0 + 180.0) % 360.0 - 180.0
    east = np.radians(dlon) * EARTH_RADIUS * math.cos(math.radians(lat0))
    north = np.radians(np.asarray(lat) - lat0) * EARTH_RADIUS
    return east, north


def dead_reckon(t, speed, heading, t0, t1):
    """East and north [m] travelled over [t0, t1] at horizontal ``speed`` [m/s] on
    ``heading`` [rad from north], both held from each sample to the next."""
    t = np.asarray(t, dtype=float)
    k = (t >= t0) & (t < t1)
    if not k.any():
        return 0.0, 0.0
    tt = np.append(t[k], t1)
    first = np.flatnonzero(k)[0]
    if t[first] > t0 and first > 0:             # the interval before the first sample
        tt = np.insert(tt, 0, t0)
        idx = np.insert(np.flatnonzero(k), 0, first - 1)
    else:
        idx = np.flatnonzero(k)
    dt = np.diff(tt)
    s, h = np.asarray(speed)[idx], np.asarray(heading)[idx]
    return float(np.sum(s * np.sin(h) * dt)), float(np.sum(s * np.cos(h) * dt))


def dives_between_fixes(t, depth, fix_t, surface=1.0):
    """``[(t_start_fix, t_end_fix)]`` between consecutive surfacings with GPS: from the last
    fix before the glider leaves the surface (deeper than ``surface`` [m]) to the first fix
    after it is back. Yos that turn below the surface without a fix are one leg."""
    out = []
    fix_t = np.asarray(fix_t, dtype=float)
    for i0, i1 in segments(np.asarray(depth) > surface):
        before = fix_t[fix_t <= t[i0]]
        after = fix_t[fix_t >= t[i1 - 1]]
        if before.size and after.size and i1 - i0 > 5:
            leg = (float(before[-1]), float(after[0]))
            if not out or leg[0] >= out[-1][1]:
                out.append(leg)
            elif leg[1] > out[-1][1]:
                out[-1] = (out[-1][0], leg[1])
    return out


def constant_aoa_speed(t, depth, pitch, alpha=math.radians(3.0), min_pitch=0.17,
                       surface=1.0):
    """Horizontal speed of the Slocum-style dead reckoning: the depth rate over
    ``tan(|pitch| + alpha)`` while flying (|pitch| > ``min_pitch``), else 0 [m/s]."""
    w = np.gradient(np.asarray(depth, dtype=float), np.asarray(t, dtype=float))
    pitch = np.asarray(pitch, dtype=float)
    flying = (np.abs(pitch) > min_pitch) & (np.asarray(depth) > surface)
    u = np.abs(w) / np.tan(np.abs(pitch) + alpha)
    return np.where(flying, u, 0.0)
