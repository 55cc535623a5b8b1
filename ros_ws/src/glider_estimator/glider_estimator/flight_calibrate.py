"""``calibrate_flight``: fit a glider's trim constants to the depth rate of a calibration
window and write the calibrated vehicle file.

Usage::

    python -m glider_estimator.flight_calibrate BAG --out VEHICLE.yaml [OPTIONS]

The bag is an imported log (``python -m glider_bag import-slocum``): sensors/pitch,
sensors/buoyancy_change, sensors/density (optional) and sensors/depth. The flight model of
the flight observer (:mod:`glider_estimator.flight`) is run open loop over the window from
the measured pitch, buoyancy change and density (at rest at the surface, as the glider is)
and at most three trim constants are fitted so that its vertical speed through the water
matches the measured depth rate (least squares, Nelder-Mead) where the glider is between
the depth limits:

- ``mass``: the glider mass ``m_g`` (written as ``m_h = m_g - m_bar``) [kg];
- ``drag``: the parasitic drag ``K_D0 = 1/2 rho0 S Cd0`` [N (s/m)^2];
- ``volume``: the displaced mass ``m`` (hull volume ``m / rho0``) [kg];
- ``induced``: the induced drag ``K_D = 1/2 rho0 S Cd1`` [N (s/m)^2 / rad^2];
- ``lift``: the lift slope ``K_L = 1/2 rho0 S (aw + ah)`` [N (s/m)^2 / rad];
- ``compressibility``: the hull compressibility ``epsilon`` [1/Pa] (a start of 0 is
  replaced by gliderflight's 5e-10).

Only the depth rate is used: a speed sensor (DVL) in the log is never read.

Options::

    --out FILE             vehicle file to write (required)
    --vehicle FILE         starting vehicle (default: the shipped shallow Slocum)
    --fit NAME ...         trim constants to fit, at most three (default: mass drag)
    --window START END     calibration window [s from the first depth sample]
    --first-half           the first half of the record by time (the default)
    --depth-range MIN MAX  depths used for the fit [m] (default 10 35)
    --reference-density R  refer the vehicle to this density first [kg/m^3] (same hull;
                           'auto', the default: the median in-situ density of the window,
                           when it differs from the vehicle's rho0 by more than 5 kg/m^3;
                           'none': as the vehicle file is)
    --observer-params FILE also derive the flight observer's noise levels from the
                           window (noise_levels: depth_std from the depth's own spread,
                           accel_noise from the slow depth-rate residual; never from the
                           innovations) and write them as a ROS parameter file
    --ns NS                namespace of the topics (default /glider)

Exit status 0 when written, 2 with one line on stderr for bad usage or unusable data
(also when the fit stops at a limit of the vehicle file, such as a mass its tank could not
float: the vehicle, or its reference density, is not this glider's).
"""

import argparse
import dataclasses
import math
import os
import sys

import numpy as np
import yaml

from glider_dynamics import GliderError, load_vehicle, slocum_shallow_path
from glider_estimator.flight import FlightObserverConfig, Hull

PROG = 'calibrate_flight'
NS = 1_000_000_000
FIT_NAMES = ('mass', 'drag', 'volume', 'induced', 'lift', 'compressibility')
#: The vehicle key each trim constant sets.
FIT_KEYS = {'drag': 'K_D0', 'volume': 'm', 'induced': 'K_D', 'lift': 'K_L',
            'compressibility': 'epsilon'}


class CalibrationError(ValueError):
    """Bad usage or data that cannot be calibrated on: one line, exit status 2."""


# -- data -------------------------------------------------------------------------------------
def read_series(bag, ns='/glider'):
    """``{name: (t [s], values)}`` of the flight sensors in an imported bag: pitch, volume,
    density, depth (the DVL is not in an imported bag, and nothing else is read)."""
    from glider_bag.reader import BagReader, BagReadError, decoder_for
    fields = {'pitch': ('sensors/pitch', 'theta'), 'volume': ('sensors/buoyancy_change',
                                                              'volume'),
              'density': ('sensors/density', 'rho'), 'depth': ('sensors/depth', 'z')}
    topics = {ns + '/' + topic: (name, field) for name, (topic, field) in fields.items()}
    out = {name: ([], []) for name in fields}
    decoders = {}
    try:
        reader = BagReader(bag)
        for msg in reader.messages(topics=set(topics)):
            name, field = topics[msg.topic.topic]
            if name not in decoders:
                decoders[name] = decoder_for(msg.topic)
            value = getattr(decoders[name](msg.data), field)
            out[name][0].append(msg.publish_time / NS)
            out[name][1].append(value)
    except BagReadError as exc:
        raise CalibrationError(str(exc)) from None
    series = {}
    for name, (t, v) in out.items():
        if t:
            t, v = np.asarray(t), np.asarray(v, dtype=float)
            order = np.argsort(t, kind='stable')
            series[name] = (t[order], v[order])
    missing = [name for name in ('pitch', 'volume', 'depth') if name not in series]
    if missing:
        raise CalibrationError(f'{bag}: no {", ".join(missing)} messages under {ns}/sensors '
                               '(import the log with python -m glider_bag import-slocum)')
    return series


def on_depth_stamps(series, rho0):
    """Arrays on the depth stamps: t [s], depth [m], pitch [rad], volume [m^3], density
    (inputs held from their last sample at or before each stamp)."""
    t, depth = series['depth']

    def held(name, default=None):
        if name not in series:
            return np.full(t.shape, default)
        ts, vs = series[name]
        k = np.searchsorted(ts, t, side='right') - 1
        return np.where(k >= 0, vs[np.maximum(k, 0)], vs[0])
    return t, depth, held('pitch'), held('volume'), held('density', rho0)


# -- model ------------------------------------------------------------------------------------
def simulate(config, t, depth, pitch, volume, density, body=False):
    """Open-loop vertical speed through the water [m/s, down] of the flight model at each
    sample: the velocity is integrated from sample to sample with the inputs held, the depth
    taken from the measurement, and set to rest at the surface. ``body``: also return the
    body velocities ``v1, v3`` [m/s] (three arrays)."""
    obs = config.build()
    step = obs._step
    surface = config.surface_depth
    max_gap = config.max_pitch_rate_gap
    w = np.zeros(t.shape)
    b1, b3 = np.zeros(t.shape), np.zeros(t.shape)
    v1 = v3 = 0.0
    tl, zl, pl, vl, rl = t.tolist(), depth.tolist(), pitch.tolist(), volume.tolist(), \
        density.tolist()
    for k in range(1, len(tl)):
        dt = tl[k] - tl[k - 1]
        if zl[k - 1] < surface or dt <= 0.0:
            v1 = v3 = 0.0
        else:
            q = 0.0                    # the rate of the previous interval, as the observer
            if k >= 2 and config.pitch_rate and 0.0 < tl[k - 1] - tl[k - 2] <= max_gap:
                q = (pl[k - 1] - pl[k - 2]) / (tl[k - 1] - tl[k - 2])
            _, v1, v3, _ = step([zl[k - 1], v1, v3, 0.0], dt, pl[k - 1], q, rl[k - 1],
                                vl[k - 1])
        th = pl[k]
        w[k] = -v1 * math.sin(th) + v3 * math.cos(th)
        b1[k], b3[k] = v1, v3
    return (w, b1, b3) if body else w


def depth_rate(t, depth):
    """Measured depth rate [m/s, down] (central differences, as gliderflight)."""
    return np.gradient(depth, t)


def apply_trim(vehicle, values):
    """The vehicle with trim constants ``{'mass': m_g, 'drag': K_D0, 'volume': m}``."""
    changes = {FIT_KEYS[name]: float(v) for name, v in values.items() if name != 'mass'}
    if 'mass' in values:
        changes['m_h'] = float(values['mass']) - vehicle.m_bar
    return vehicle.replace(**changes)


def rereference(vehicle, rho0):
    """The same hull referred to another density ``rho0`` [kg/m^3]: the displaced mass
    ``m``, the tank range and the force coefficients scale with ``rho0``, so that volumes
    and drag and lift coefficients stay what they are (a glider trimmed for the Baltic
    flown in the North Sea)."""
    k = float(rho0) / vehicle.rho0
    if k == 1.0:
        return vehicle
    act = vehicle.actuators
    limits = dataclasses.replace(act, mb_min=act.mb_min * k, mb_max=act.mb_max * k,
                                 u4_max=act.u4_max * k)
    return vehicle.replace(rho0=float(rho0), m=vehicle.m * k, K_D0=vehicle.K_D0 * k,
                           K_D=vehicle.K_D * k, K_L0=vehicle.K_L0 * k, K_L=vehicle.K_L * k,
                           K_M0=vehicle.K_M0 * k, K_M=vehicle.K_M * k, actuators=limits)


def trim_of(vehicle):
    """Current trim constants of a vehicle."""
    out = {name: getattr(vehicle, key) for name, key in FIT_KEYS.items()}
    out['mass'] = vehicle.m_h + vehicle.m_bar
    return out


def calibrate(vehicle, t, depth, pitch, volume, density, fit=('mass', 'drag'),
              window=None, depth_range=(10.0, 35.0), config=None):
    """Fit the trim constants ``fit`` to the depth rate within ``window`` (t0, t1) [s].

    Returns
    -------
    vehicle : Vehicle
        The calibrated vehicle.
    report : dict
        ``fitted`` values, ``initial`` values, ``rms_before`` and ``rms_after`` of the
        depth-rate residual [m/s], ``samples`` used, the ``window``.
    """
    from scipy.optimize import minimize
    fit = tuple(fit)
    if not fit or len(fit) > 3 or len(set(fit)) != len(fit) or \
            any(name not in FIT_NAMES for name in fit):
        raise CalibrationError(f'--fit takes one to three of {", ".join(FIT_NAMES)} '
                               f'(got {" ".join(fit)})')
    if window is None:
        window = (t[0], t[0] + 0.5 * (t[-1] - t[0]))
    inside = (t >= window[0]) & (t <= window[1])
    if inside.sum() < 10:
        raise CalibrationError(f'the window {window[0]:.0f}-{window[1]:.0f} s holds '
                               f'{int(inside.sum())} depth samples (need 10 or more)')
    t, depth, pitch, volume, density = (a[inside] for a in (t, depth, pitch, volume, density))
    measured = depth_rate(t, depth)
    use = (depth >= depth_range[0]) & (depth <= depth_range[1]) & np.isfinite(measured)
    if use.sum() < 10:
        raise CalibrationError(f'only {int(use.sum())} samples between {depth_range[0]} and '
                               f'{depth_range[1]} m in the window: nothing to calibrate on')
    config = config or FlightObserverConfig.from_parameters({}, strict=True, vehicle=vehicle)
    start = trim_of(vehicle)
    scale = np.array([start[name] or (5e-10 if name == 'compressibility' else 1.0)
                      for name in fit])

    def model(x):
        values = dict(zip(fit, x * scale))
        try:
            v = apply_trim(vehicle, values)
        except GliderError:
            return None, None
        cfg = dataclasses.replace(config, vehicle=v)
        return v, simulate(cfg, t, depth, pitch, volume, density)

    def cost(x):
        with np.errstate(all='ignore'):
            try:
                _, w = model(x)
            except (OverflowError, ValueError):
                return 1e9
            if w is None:
                return 1e9
            value = float(np.mean((w[use] - measured[use]) ** 2))
        return value if math.isfinite(value) else 1e9

    before = math.sqrt(cost(np.ones(len(fit))))
    result = minimize(cost, np.ones(len(fit)), method='Nelder-Mead',
                      options={'xatol': 1e-5, 'fatol': 1e-12, 'maxiter': 400})
    fitted, _ = model(result.x)
    if fitted is None:
        raise CalibrationError('the fit left the physical range of the vehicle')
    for i, name in enumerate(fit):      # a minimum against a wall of the vehicle's checks
        for step in (1e-3, -1e-3):
            x = result.x.copy()
            x[i] *= 1.0 + step
            try:
                apply_trim(vehicle, dict(zip(fit, x * scale)))
            except GliderError as exc:
                raise CalibrationError(
                    f'the fit stopped at a limit of the vehicle ({name} '
                    f'{float(result.x[i] * scale[i]):.5g}: {exc}): the vehicle file, or its '
                    f'reference density {vehicle.rho0:g} kg/m^3, is not this glider\'s '
                    '(--vehicle, --reference-density)') from None
    report = {'fitted': {name: float(v) for name, v in zip(fit, result.x * scale)},
              'initial': {name: float(start[name]) for name in fit},
              'rms_before': before, 'rms_after': math.sqrt(float(result.fun)),
              'samples': int(use.sum()), 'window': [float(window[0]), float(window[1])],
              'depth_range': [float(depth_range[0]), float(depth_range[1])],
              'iterations': int(result.nit)}
    return fitted, report


def run_observer(config, series, t_end=None):
    """Feed a bag's series (:func:`read_series`) to the flight observer in stamp order
    (inputs before the depth of the same stamp); up to ``t_end`` [s] if given.

    Returns
    -------
    dict
        Arrays on the depth stamps: ``t``, ``depth``, ``nis`` (normalized squared depth
        innovation), ``speed``, ``speed_std``; ``flying`` marks depths below the surface.
    """
    order = {'pitch': 0, 'volume': 1, 'density': 2, 'depth': 3}
    events = []
    for name, (t, v) in series.items():
        keep = t <= t_end if t_end is not None else np.ones(t.shape, bool)
        events += [(int(round(a * NS)), order[name], b) for a, b in zip(t[keep], v[keep])]
    events.sort()
    obs = config.build()
    setters = (obs.set_pitch, obs.set_buoyancy_change, obs.set_density)
    out = {k: [] for k in ('t', 'depth', 'nis', 'speed', 'speed_std')}
    for stamp, kind, value in events:
        if kind < 3:
            try:
                setters[kind](stamp, value)
            except ValueError:
                pass
            continue
        y, S = obs.update_depth(stamp, value, 0.01 ** 2)
        speed, std = obs.speed()
        for key, v in (('t', stamp / NS), ('depth', value), ('nis', y * y / S),
                       ('speed', speed), ('speed_std', std)):
            out[key].append(v)
    out = {k: np.asarray(v) for k, v in out.items()}
    out['flying'] = out['depth'] > config.surface_depth
    return out


def noise_levels(config, t, depth, pitch, volume, density, window, depth_range=(10.0, 35.0),
                 sensor_variance=0.01 ** 2, spread_window=30.0, slow_window=30.0):
    """The flight observer's ``depth_std`` and ``accel_noise`` from evidence of the
    calibration window alone (never from the innovations they will be judged by, nor from
    a speed sensor):

    - ``depth_std``: the high-frequency spread of the depth signal itself, the RMS of each
      depth about a quadratic in time fitted to the samples within ``spread_window`` / 2
      [s] of it (at least 5, corrected for the 3 fitted parameters), where the glider
      flies steadily (pitch within 1 deg, pump within 1 cc over the window, deeper than
      2 m): sensor, timing jitter and the heave of surface waves, which the model does not
      hold. The ``sensor_variance`` each depth message carries is subtracted (the observer
      adds it back).
    - ``accel_noise``: the slow part of the open-loop depth-rate residual of the calibrated
      model (``measured - modelled``, within ``depth_range``), its running mean over
      ``slow_window`` [s] (which leaves the wave band to ``depth_std``), read as the
      stationary error of a velocity the model itself damps (Gauss-Markov):
      ``accel_noise^2 = 2 sigma^2 / tau``, sigma the standard deviation of that running
      mean (its mean is a trim, the ``dm`` state's) and tau the
      model's relaxation time of the speed along the path, ``(m_g + m_f1) / (2 (K_D0 + K_D
      alpha^2) V rho / rho0)`` (median over the same samples). (Read as a random walk over
      ``T`` = ``slow_window``, ``<(r(t + T) - r(t))^2> / T``, reported as
      ``random_walk_accel_noise``, it would ignore that damping.)
    - ``trim_noise``: the trim each dive or climb leg's residual asks for
      (:func:`leg_trims`), read as a random walk from leg to leg:
      ``trim_noise^2 = <(dm_(i+1) - dm_i)^2 / (t_(i+1) - t_i)>``.

    Returns
    -------
    dict
        ``depth_std`` [m], ``accel_noise`` [m/s/sqrt(s)], ``trim_noise`` [kg/sqrt(s)] and
        the evidence: ``legs`` and ``leg_trim_rms`` [kg], ``spread_std``
        [m] and its ``spread_samples``, ``residual_rms`` and ``slow_residual_rms`` [m/s],
        ``slow_pairs``.
    """
    inside = (t >= window[0]) & (t <= window[1])
    t, depth, pitch, volume, density = (a[inside] for a in (t, depth, pitch, volume, density))
    squares = []
    for k in np.flatnonzero(depth > 2.0):
        sel = np.abs(t - t[k]) <= 0.5 * spread_window
        n = int(sel.sum())
        if n < 5 or np.any(depth[sel] < 2.0) or np.ptp(pitch[sel]) > math.radians(1.0) or \
                np.ptp(volume[sel]) > 1e-6:
            continue
        tt = t[sel] - t[k]
        coef = np.polyfit(tt, depth[sel], 2)
        squares.append((depth[k] - np.polyval(coef, 0.0)) ** 2 * n / (n - 3))
    if len(squares) < 10:
        raise CalibrationError(f'only {len(squares)} depths in steady flight in the window: '
                               'too few for the depth noise')
    spread = math.sqrt(float(np.mean(squares)))
    depth_std = math.sqrt(max(spread ** 2 - sensor_variance, 1e-6))
    modelled, v1, v3 = simulate(config, t, depth, pitch, volume, density, body=True)
    residual = depth_rate(t, depth) - modelled
    use = (depth >= depth_range[0]) & (depth <= depth_range[1]) & np.isfinite(residual)
    slow = np.full(t.shape, np.nan)
    half = 0.5 * slow_window
    starts = np.searchsorted(t, t - half, side='left')
    ends = np.searchsorted(t, t + half, side='right')
    for k in np.flatnonzero(use):
        if t[k] - t[starts[k]] >= 0.7 * half and t[ends[k] - 1] - t[k] >= 0.7 * half and \
                use[starts[k]:ends[k]].all():
            slow[k] = float(np.mean(residual[starts[k]:ends[k]]))
    later = np.searchsorted(t, t + slow_window, side='left')
    ok = (later < len(t)) & np.isfinite(slow)
    ok[ok] &= np.isfinite(slow[later[ok]])
    if ok.sum() < 10:
        raise CalibrationError('the window holds too little steady flight within the depth '
                               'range for the process noise')
    lag = t[later[ok]] - t[ok]
    increments = slow[later[ok]] - slow[ok]
    random_walk = math.sqrt(float(np.mean(increments ** 2)) / float(np.mean(lag)))
    hull = Hull(config.vehicle)
    speed = np.hypot(v1, v3)
    alpha = np.arctan2(v3, v1)
    flying = use & (speed > 0.05)
    tau = float(np.median(hull.m1 / (2.0 * (hull.K_D0 + hull.K_D * alpha[flying] ** 2)
                                     * speed[flying] * density[flying] / hull.rho0)))
    sigma = float(np.std(slow[np.isfinite(slow)]))     # its mean is the trim's
    accel_noise = math.sqrt(2.0 * sigma ** 2 / tau)
    trim = leg_trims(config, t, depth, pitch, volume, density, residual, use)
    if len(trim) < 2:
        raise CalibrationError(f'the window holds {len(trim)} dive or climb legs within the '
                               'depth range: too few for the trim noise')
    trim_t, trim_dm = np.array(trim).T
    trim_noise = math.sqrt(float(np.mean(np.diff(trim_dm) ** 2 / np.diff(trim_t))))
    return {'depth_std': depth_std, 'accel_noise': accel_noise, 'trim_noise': trim_noise,
            'relaxation_time': tau, 'random_walk_accel_noise': random_walk,
            'legs': len(trim), 'leg_trim_rms': float(np.sqrt(np.mean(trim_dm ** 2))),
            'spread_std': spread,
            'spread_samples': len(squares), 'residual_rms': float(np.sqrt(np.mean(
                residual[use] ** 2))), 'slow_residual_rms': float(np.sqrt(np.nanmean(
                    slow[np.isfinite(slow)] ** 2))), 'slow_pairs': int(ok.sum())}


def leg_trims(config, t, depth, pitch, volume, density, residual, use, delta=0.01):
    """``[(t [s], dm [kg])]``: the net-buoyancy trim each dive or climb leg's depth-rate
    ``residual`` asks for (samples ``use``, at least 10 a leg), by least squares on the
    model's sensitivity ``dw/dm`` (the open-loop model with ``delta`` [kg] more mass)."""
    from glider_estimator.flight_analysis import segments
    heavier = dataclasses.replace(config, vehicle=apply_trim(
        config.vehicle, {'mass': trim_of(config.vehicle)['mass'] + delta}))
    sensitivity = (simulate(heavier, t, depth, pitch, volume, density)
                   - simulate(config, t, depth, pitch, volume, density)) / delta
    out = []
    for i0, i1 in segments(use):
        for sign in (pitch[i0:i1] < 0.0, pitch[i0:i1] >= 0.0):
            for j0, j1 in segments(sign):
                if j1 - j0 >= 10:
                    k = slice(i0 + j0, i0 + j1)
                    dm = float(np.sum(residual[k] * sensitivity[k])
                               / np.sum(sensitivity[k] ** 2))
                    out.append((float(np.mean(t[k])), dm))
    return sorted(out)


def write_observer_parameters(path, noise, source, vehicle_file=''):
    """A ROS parameter file for the flight observer node with the noise levels of
    :func:`noise_levels` (and ``vehicle_file``, the calibrated vehicle)."""
    params = {'vehicle_file': str(vehicle_file), 'depth_std': float(noise['depth_std']),
              'accel_noise': float(noise['accel_noise']),
              'trim_noise': float(noise['trim_noise'])}
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(f'# Flight observer noise for {source}, from the calibration window: '
                     f'depth_std from the depth spread {noise["spread_std"]:.4f} m about '
                     f'30-s quadratics ({noise["spread_samples"]} samples), accel_noise '
                     f'from the 30-s depth-rate residual (RMS '
                     f'{noise["slow_residual_rms"]:.4f} m/s, relaxation time '
                     f'{noise["relaxation_time"]:.1f} s), trim_noise from the trims of '
                     f'{noise["legs"]} legs (RMS {noise["leg_trim_rms"]:.4f} kg)\n')
        yaml.safe_dump({'/**/flight_observer': {'ros__parameters': params}}, stream,
                       sort_keys=False)


def write_vehicle(vehicle, path, report, source):
    """Write the calibrated vehicle file with a header saying how it was calibrated."""
    lines = [f'# Calibrated by {PROG} on {source}',
             f'# window {report["window"][0]:.0f}-{report["window"][1]:.0f} s (epoch), depths '
             f'{report["depth_range"][0]:g}-{report["depth_range"][1]:g} m, '
             f'{report["samples"]} samples; depth-rate RMS {report["rms_before"]:.4f} -> '
             f'{report["rms_after"]:.4f} m/s',
             '# fitted: ' + ', '.join(f'{k} {v:.5g}' for k, v in report['fitted'].items())]
    data = vehicle.to_mapping()
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines) + '\n')
        yaml.safe_dump(data, stream, sort_keys=False)


# -- command line -----------------------------------------------------------------------------
def check_writable(path, flag):
    """Raise :class:`CalibrationError` unless the file ``path`` can be written (checked
    before the fit, so that a failed run writes neither the vehicle nor the observer's
    parameters; a file that did not exist is not left behind)."""
    if os.path.isdir(path):
        raise CalibrationError(f'{flag} {path}: a folder (give the file to write)')
    existed = os.path.exists(path)
    try:
        with open(path, 'a', encoding='utf-8'):
            pass
    except OSError as exc:
        raise CalibrationError(f'{flag} {path}: {exc.strerror}') from None
    if not existed:
        os.remove(path)


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise CalibrationError(message)


def parse_args(argv):
    parser = _Parser(prog=PROG, description=' '.join(__doc__.split('\n\n')[0].split()))
    parser.add_argument('bag')
    parser.add_argument('--out', required=True)
    parser.add_argument('--vehicle', default='')
    parser.add_argument('--fit', nargs='+', default=['mass', 'drag'])
    group = parser.add_mutually_exclusive_group()
    group.add_argument('--window', nargs=2, type=float, metavar=('START', 'END'))
    group.add_argument('--first-half', action='store_true')
    parser.add_argument('--depth-range', nargs=2, type=float, default=[10.0, 35.0],
                        metavar=('MIN', 'MAX'))
    parser.add_argument('--reference-density', default='auto')
    parser.add_argument('--observer-params', default=None, metavar='FILE')
    parser.add_argument('--ns', default='/glider')
    args = parser.parse_args(argv)
    if args.reference_density not in ('none', 'auto'):
        try:
            value = float(args.reference_density)
        except ValueError:
            value = math.nan
        if not 900.0 <= value <= 1100.0:
            raise CalibrationError("--reference-density takes 'none', 'auto' or a density "
                                   f'in 900-1100 kg/m^3 (got {args.reference_density})')
    if args.window and not args.window[0] < args.window[1]:
        raise CalibrationError('--window needs START < END')
    if not args.depth_range[0] < args.depth_range[1]:
        raise CalibrationError('--depth-range needs MIN < MAX')
    return args


def main(argv=None):
    """Command line; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = parse_args(argv)
        try:
            vehicle = load_vehicle(args.vehicle or slocum_shallow_path())
        except GliderError as exc:
            raise CalibrationError(str(exc)) from None
        if not os.path.exists(args.bag):
            raise CalibrationError(f'{args.bag}: no such file')
        check_writable(args.out, '--out')
        if args.observer_params:
            check_writable(args.observer_params, '--observer-params')
        series = read_series(args.bag, args.ns)
        arrays = on_depth_stamps(series, vehicle.rho0)
        t = arrays[0]
        window = None
        if args.window:
            window = (t[0] + args.window[0], t[0] + args.window[1])
        if args.reference_density != 'none':
            if args.reference_density == 'auto':
                w = window or (t[0], t[0] + 0.5 * (t[-1] - t[0]))
                rho = float(np.median(arrays[4][(t >= w[0]) & (t <= w[1])]))
                if abs(rho - vehicle.rho0) > 5.0:
                    vehicle = rereference(vehicle, round(rho, 1))
            else:
                vehicle = rereference(vehicle, float(args.reference_density))
        fitted, report = calibrate(vehicle, *arrays, fit=args.fit, window=window,
                                   depth_range=tuple(args.depth_range))
        write_vehicle(fitted, args.out, report, os.path.basename(args.bag))
        if args.observer_params:
            config = FlightObserverConfig.from_parameters({}, strict=True, vehicle=fitted)
            noise = noise_levels(config, *arrays, window=report['window'],
                                 depth_range=tuple(args.depth_range))
            write_observer_parameters(args.observer_params, noise, os.path.basename(args.bag),
                                      os.path.abspath(args.out))
            report['noise'] = noise
    except (CalibrationError, GliderError, OSError) as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2
    print(f'{PROG}: {args.out}: ' + ', '.join(f'{k} {v:.5g}' for k, v in
                                              report['fitted'].items())
          + f'; depth-rate RMS {report["rms_before"]:.4f} -> {report["rms_after"]:.4f} m/s '
          f'on {report["samples"]} samples'
          + (f'; observer depth_std {report["noise"]["depth_std"]:.4f} m, accel_noise '
             f'{report["noise"]["accel_noise"]:.2e} m/s/sqrt(s), trim_noise '
             f'{report["noise"]["trim_noise"]:.2e} kg/sqrt(s)' if 'noise' in report else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
