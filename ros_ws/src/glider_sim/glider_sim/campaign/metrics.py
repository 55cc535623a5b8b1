"""A campaign run's metrics and success, and the statistics of the summary (no Dask).

:func:`flight_metrics` turns a :class:`~glider_sim.fast_time.FlightResult` into the metrics
of :data:`METRICS` (every one is computed; a spec's ``metrics`` chooses the columns kept);
:func:`judge` applies a spec's :class:`~glider_sim.campaign.spec.Success` to them. Glide
angles and speeds are the true vehicle's (the simulator's state): the glide angle
xi = theta - atan2(v3, v1) [deg], the speed V = hypot(v1, v3) [m/s]. The dead-reckoning
metrics are those of ``bench/dead_reckoning.py``: the observer's x estimate against the
true x, and the Slocum constant-angle-of-attack method
(:class:`glider_estimator.dead_reckoning.ConstantAoaDeadReckoning`) fed the same sensor
samples.
"""

import math
from typing import Dict, List, Optional

import numpy as np

from glider_dynamics import IX
from glider_estimator.dead_reckoning import ConstantAoaDeadReckoning

ALL, SINGLE, SAWTOOTH = 'all', 'single', 'sawtooth'
#: name -> (type: float, int, bool or str; missions: all, single (section4, glide_step) or
#: sawtooth; description with unit).
METRICS = {
    'glide_angle_deg': (float, ALL, 'final true glide angle [deg]'),
    'speed': (float, ALL, 'final true speed [m/s]'),
    'glide_error_deg': (float, SINGLE, 'largest |glide angle - target| from success.by to '
                                       'the end [deg] (NaN: not flown to the end)'),
    'speed_error': (float, SINGLE, 'largest |speed - target| from success.by to the end '
                                   '[m/s]'),
    'steady_glide_error_deg': (float, SINGLE, 'mean glide angle - target over the last '
                                              'success.window [deg]'),
    'steady_speed_error': (float, SINGLE, 'mean speed - target over the last window [m/s]'),
    'settle_time_s': (float, SINGLE, 'time from which the glide stays within the success '
                                     'tolerances to the end [s] (NaN: never)'),
    'leg_glide_error_deg': (float, SAWTOOTH, 'largest |mean glide angle of a leg\'s last '
                                             'window - the leg\'s angle| over the dives and '
                                             'climbs flown [deg]'),
    'leg_speed_error': (float, SAWTOOTH, 'likewise the speed [m/s]'),
    'yos_done': (int, SAWTOOTH, 'climbs completed'),
    'done': (bool, SAWTOOTH, 'the mission ended'),
    'pitch_range_deg': (float, ALL, 'max - min true pitch [deg] (a loop: > 180)'),
    'max_pump_rate': (float, ALL, 'largest |u4| commanded [kg/s]'),
    'sat_u1': (int, ALL, 'steps with u1 saturated at its limit'),
    'sat_u3': (int, ALL, 'steps with u3 saturated'),
    'sat_u4': (int, ALL, 'steps with the pump rate saturated'),
    'stop_rp1': (int, ALL, 'steps with the moving mass at an e1 travel stop'),
    'stop_rp3': (int, ALL, 'steps with the moving mass at an e3 travel stop'),
    'stop_mb': (int, ALL, 'steps with the ballast tank empty or full'),
    'estimate_glide_error_deg': (float, ALL, 'final |estimated - true glide angle| [deg]'),
    'dr_error_observer_m': (float, SINGLE, "|observer's x - true x| at the end [m]"),
    'dr_rms_observer_m': (float, SINGLE, 'its RMS over the run [m]'),
    'dr_error_slocum_m': (float, SINGLE, '|Slocum dead-reckoned x - true x| at the end [m]'),
    'dr_rms_slocum_m': (float, SINGLE, 'its RMS over the run [m]'),
    'dr_error_ratio': (float, SINGLE, 'dr_error_observer_m / dr_error_slocum_m (below 1: '
                                      'the observer is closer) [-]'),
    'x_travelled_m': (float, ALL, 'final true x [m]'),
    't_end': (float, ALL, 'simulated time flown [s]'),
    'lost': (str, ALL, "why the vehicle was lost ('' when it was not)"),
    'observer_resets': (int, ALL, "times the observer's estimate was unhealthy and reset "
                                  '(the flight goes on)'),
}
#: Metrics that need the sensor samples (the fly() measurement hook).
SLOCUM_METRICS = ('dr_error_slocum_m', 'dr_rms_slocum_m', 'dr_error_ratio')


def metric_names(mission: str) -> tuple:
    """The metrics of a mission, in :data:`METRICS` order."""
    kind = SAWTOOTH if mission == 'sawtooth' else SINGLE
    return tuple(k for k, (_, m, _) in METRICS.items() if m in (ALL, kind))


class SlocumTrack:
    """The Slocum method fed by fly()'s measurement hook; :meth:`at` gives its x at the
    steps."""

    def __init__(self, alpha: float):
        self.dr = ConstantAoaDeadReckoning(alpha)
        self.t_ns: List[int] = []
        self.x: List[float] = []

    def __call__(self, t_ns, name, values):
        if name == 'pitch':
            self.dr.pitch(values[0])
            return
        if name == 'depth':
            self.dr.depth(values[0])
        elif name == 'position_fix':
            self.dr.fix(values[0])
        else:
            return
        if self.t_ns and self.t_ns[-1] == t_ns:
            self.x[-1] = self.dr.x
        else:
            self.t_ns.append(t_ns)
            self.x.append(self.dr.x)

    def at(self, t: np.ndarray) -> np.ndarray:
        """x [m] after the samples of each time ``t`` [s] (NaN before the first)."""
        if not self.t_ns:
            return np.full(len(t), math.nan)
        k = np.searchsorted(np.asarray(self.t_ns), np.round(t * 1e9).astype(np.int64),
                            side='right') - 1
        x = np.asarray(self.x)[np.maximum(k, 0)]
        return np.where(k >= 0, x, math.nan)


def _glide_deg(states):
    return np.degrees(states[:, IX['theta']] - np.arctan2(states[:, IX['v3']],
                                                          states[:, IX['v1']]))


def _speed(states):
    return np.hypot(states[:, IX['v1']], states[:, IX['v3']])


def _errors(estimate, truth):
    e = estimate - truth
    ok = np.isfinite(e)
    if not ok.any():
        return math.nan, math.nan
    e = e[ok]
    return float(abs(e[-1])), float(np.sqrt(np.mean(e ** 2)))


def flight_metrics(result, flight, spec, slocum: Optional[SlocumTrack] = None) -> Dict:
    """Every metric of :data:`METRICS` for the mission of ``spec`` from one flight.

    Parameters
    ----------
    result : FlightResult
    flight : Flight
        The flight flown (its controller's glide path, or its plan, is the target).
    spec : CampaignSpec
    slocum : SlocumTrack, optional
        The Slocum method fed during the flight (NaN metrics without).
    """
    t, T, E, U = result.t, result.truth, result.estimate, result.command
    glide, speed = _glide_deg(T), _speed(T)
    out = {'glide_angle_deg': float(glide[-1]), 'speed': float(speed[-1]),
           'pitch_range_deg': float(np.ptp(np.degrees(T[:, IX['theta']]))),
           'x_travelled_m': float(T[-1, IX['x']]), 't_end': float(t[-1]),
           'lost': result.lost or '', 'observer_resets': int(result.resets)}
    pump = np.abs(U[:, 2])
    out['max_pump_rate'] = float(np.nanmax(pump)) if np.isfinite(pump).any() else math.nan
    for name in ('u1', 'u3', 'u4'):
        out[f'sat_{name}'] = int(result.saturation.get(name, 0))
    for name in ('rp1', 'rp3', 'mb'):
        out[f'stop_{name}'] = int(result.saturation.get(name, 0))
    has = np.isfinite(E[:, 0])
    if has.any():
        last = np.flatnonzero(has)[-1]
        # the pitches unwrapped: an estimate whole turns from the truth is the same glide
        out['estimate_glide_error_deg'] = abs(math.remainder(
            float(_glide_deg(E[last:last + 1])[0] - glide[last]), 360.0))
    else:
        out['estimate_glide_error_deg'] = math.nan
    success = spec.success
    if spec.single_path:
        xi, v_d = math.degrees(flight.controller.glide_path[0]), flight.controller.glide_path[1]
        eg, ev = glide - xi, speed - v_d
        step = flight.simulator.step
        to_end = not result.lost and t[-1] >= spec.duration - 0.5 * step
        after = t >= success.by - 1e-9
        if to_end and after.any():
            out['glide_error_deg'] = float(np.max(np.abs(eg[after])))
            out['speed_error'] = float(np.max(np.abs(ev[after])))
        else:
            out['glide_error_deg'] = out['speed_error'] = math.nan
        window = t >= t[-1] - success.window - 1e-9
        out['steady_glide_error_deg'] = float(np.mean(eg[window]))
        out['steady_speed_error'] = float(np.mean(ev[window]))
        inside = (np.abs(eg) <= success.glide_within) & (np.abs(ev) <= success.speed_within)
        if to_end and inside[-1]:
            outside = np.flatnonzero(~inside)
            out['settle_time_s'] = float(t[outside[-1] + 1]) if len(outside) else float(t[0])
        else:
            out['settle_time_s'] = math.nan
        out['dr_error_observer_m'], out['dr_rms_observer_m'] = _errors(E[:, IX['x']],
                                                                       T[:, IX['x']])
        if slocum is not None:
            out['dr_error_slocum_m'], out['dr_rms_slocum_m'] = _errors(slocum.at(t),
                                                                       T[:, IX['x']])
        else:
            out['dr_error_slocum_m'] = out['dr_rms_slocum_m'] = math.nan
        slocum_error = out['dr_error_slocum_m']
        out['dr_error_ratio'] = (out['dr_error_observer_m'] / slocum_error
                                 if slocum_error > 0.0 else math.nan)
    else:
        plan = flight.plan.plan
        targets = {'dive': plan.dive_angle, 'climb': plan.climb_angle}
        errors_g, errors_v = [], []
        climbs = 0
        for (t0, name, _), (t1, _, _) in zip(result.legs, result.legs[1:]):
            if name not in targets:
                continue
            climbs += name == 'climb'
            sel = (t >= max(t0, t1 - success.window) - 1e-9) & (t < t1 - 1e-9)
            if sel.any():
                errors_g.append(abs(float(np.mean(glide[sel])) - targets[name]))
                errors_v.append(abs(float(np.mean(speed[sel])) - plan.speed))
        out['leg_glide_error_deg'] = max(errors_g) if errors_g else math.nan
        out['leg_speed_error'] = max(errors_v) if errors_v else math.nan
        out['yos_done'] = climbs
        out['done'] = bool(result.done)
    return out


def judge(metrics: Dict, spec) -> List[str]:
    """The criteria of ``spec.success`` that a run's ``metrics`` fail (``[]``: a success):
    ``lost``, ``stops``, ``glide``, ``speed``, ``done``."""
    s = spec.success
    failed = []
    if s.no_loss and metrics['lost']:
        failed.append('lost')
    if s.no_actuator_stops and (metrics['stop_rp1'] + metrics['stop_rp3']
                                + metrics['stop_mb']) > 0:
        failed.append('stops')
    if spec.single_path:
        glide, speed = metrics['glide_error_deg'], metrics['speed_error']
    else:
        glide, speed = metrics['leg_glide_error_deg'], metrics['leg_speed_error']
    if not glide <= s.glide_within:
        failed.append('glide')
    if not speed <= s.speed_within:
        failed.append('speed')
    if s.mission_done and not metrics['done']:
        failed.append('done')
    return failed


# -- statistics --------------------------------------------------------------------------------
def wilson_interval(successes: int, n: int, confidence: float = 0.95):
    """The Wilson score interval ``(lo, hi)`` of a success rate (``(nan, nan)`` for n = 0)."""
    if n <= 0:
        return math.nan, math.nan
    from scipy.special import ndtri
    z = float(ndtri(0.5 + confidence / 2.0))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


PERCENTILES = (5, 25, 50, 75, 95)


def describe(values) -> Dict:
    """``{n, mean, min, p5, p25, p50, p75, p95, max}`` of the finite values (n = 0: only
    n)."""
    v = np.asarray([x for x in values if x is not None], dtype=float)
    v = v[np.isfinite(v)]
    out = {'n': int(len(v))}
    if len(v):
        out.update(mean=float(v.mean()), min=float(v.min()), max=float(v.max()))
        out.update({f'p{q}': float(x) for q, x in zip(PERCENTILES, np.percentile(v, PERCENTILES))})
    return out
