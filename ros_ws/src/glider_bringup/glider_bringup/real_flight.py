"""Real flight data end to end: Slocum logs in, speed through water out, scored against a
DVL and against gliderflight's models (``scripts/real_flight.sh``; docs/real_gliders.md).

Steps (one run):

1. fetch the pinned sdists of gliderflight 1.2.1 and dbdreader 0.6.3 (sha256-checked,
   cached in ``$GLIDER_DATA_CACHE`` or ``~/.cache/glider_ros``);
2. import the gliderflight data set and both dbdreader flights into bags
   (``python -m glider_bag import-slocum``);
3. calibrate each on the first half of its record by time, from the depth rate only
   (``calibrate_flight``: mass and drag for the gliderflight glider; for the North Sea
   logs, whose density the log does not hold, the hull referred to 1025 kg/m^3 first);
4. replay each bag through the flight observer node (``glider_estimator flight_observer``)
   with ``replay --lockstep``, as fast as it goes, and collect estimate/velocity;
5. calibrate and run gliderflight's steady-state and dynamic models the same way (first
   half, 10-35 dbar, ah 3.8, Cd1 10.5, rho0 1004; dynamic k1 0.2, k2 0.98, dt 1);
6. write ``speed_through_water.csv`` (time, speed, speed_std over the whole record),
   ``summary.json`` and ``speed_through_water.png``.

The DVL speed is read only to score (second half: held out; first half: calibration).

Usage: ``scripts/real_flight.sh [--out DIR] [--quick]`` (it runs ``python -m
glider_bringup.real_flight``, also ``ros2 run glider_bringup real_flight``; ``--quick``
reuses a cached gliderflight dynamic calibration of the same data and settings).
"""

import argparse
import csv
import hashlib
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from glider_bringup.launcher import LaunchGroup, NodeSpec
from glider_ros.signals import exit_status, signal_name, signals_as_interrupt

NS = 1_000_000_000
TOPIC_NS = '/glider'
#: The sensors the flight observer reads (the replay waits for a subscriber on each).
OBSERVER_SENSORS = ('pitch', 'buoyancy_change', 'density', 'depth')
GF_SETTINGS = dict(rho0=1004.0, ah=3.8, Cd1=10.5, k1=0.2, k2=0.98, dt=1.0,
                   mask_dbar=(10.0, 35.0), Cd0=0.15, mg=70.0, Vg=70.0 / 1004.0)


class FlightError(RuntimeError):
    """A step of flying a bag through the observer failed (its message says which)."""


def log(text):
    print(f'[real_flight] {text}', flush=True)


def run(cmd, **kw):
    log('$ ' + ' '.join(str(c) for c in cmd))
    proc = subprocess.run([str(c) for c in cmd], text=True, capture_output=True, **kw)
    for line in (proc.stdout + proc.stderr).strip().splitlines():
        print('    ' + line, flush=True)
    if proc.returncode != 0:
        raise SystemExit(f'real_flight: {cmd[0]} {cmd[1] if len(cmd) > 1 else ""} failed '
                         f'(exit {proc.returncode})')
    return proc


# -- flying a bag through the node ------------------------------------------------------------
def fly(bag, params_file, out_dir, name, timeout=1800.0, ns=TOPIC_NS, say=log, depths=None):
    """Replay ``bag`` (topics under ``ns``) through the flight observer node, with the
    parameter file ``params_file`` (None: the node's defaults) and the node logs in
    ``out_dir/logs/name``; ``depths``: the bag's number of depth messages, if the caller
    has scanned it already (None: scanned here).

    Returns
    -------
    tuple
        ``({stamp [ns]: (v1, v3, P11, P13, P33)}, {stamp [ns]: (z prior [m], its
        variance [m^2])}, wall time [s])``: the estimate and the depth prior per depth stamp.

    Raises
    ------
    FlightError
        When the replay fails.
    """
    import rclpy
    from geometry_msgs.msg import TwistWithCovarianceStamped
    from glider_msgs.msg import Depth
    from rclpy.qos import QoSProfile
    from rclpy.signals import SignalHandlerOptions

    from glider_ros.conversions import time_to_ns
    from glider_ros.node_tools import destroy_nodes
    from glider_ros.qos import DATA_QOS

    velocity, depth, heard = {}, {}, [0]
    context = rclpy.Context()
    # rclpy's handler would shut the context down under the spinner; a signal is left to
    # interruptible(), which stops the nodes on the way out.
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f'real_flight_{name}', context=context)

    # One estimate per depth message; one the node refused is stamped with the estimate's
    # time again: the first of each stamp is the depth's own.
    def on_velocity(msg):
        heard[0] += 1
        c = np.asarray(msg.twist.covariance).reshape(6, 6)
        velocity.setdefault(time_to_ns(msg.header.stamp), (
            msg.twist.twist.linear.x, msg.twist.twist.linear.z, c[0, 0], c[0, 2], c[2, 2]))

    def on_depth(msg):
        depth.setdefault(time_to_ns(msg.header.stamp), (msg.z, msg.variance))

    # A reader history as deep as the record: the collector may lag behind the lockstep.
    qos = QoSProfile(depth=1_000_000, reliability=DATA_QOS.reliability,
                     durability=DATA_QOS.durability)
    node.create_subscription(TwistWithCovarianceStamped, ns + '/estimate/velocity',
                             on_velocity, qos)
    node.create_subscription(Depth, ns + '/estimate/depth', on_depth, qos)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    stop = threading.Event()
    spinner = threading.Thread(
        target=lambda: [executor.spin_once(timeout_sec=0.1) for _ in iter(stop.is_set, True)],
        daemon=True)
    spinner.start()
    logs = Path(out_dir) / 'logs' / name
    expected = _depth_count(bag, ns) if depths is None else depths
    params = ['--params-file', str(params_file)] if params_file is not None else []
    observer = NodeSpec('glider_estimator', 'flight_observer',
                        ['--ros-args', *params, '-p', f'history_depth:={expected + 10}'])
    replay = NodeSpec('glider_bag', 'replay', [
        str(bag), '--topics', *[f'{ns}/sensors/{s}' for s in OBSERVER_SENSORS],
        '--rate', '1000000', '--wait-for-subscribers', '--lockstep', ns + '/estimate/velocity',
        '--lockstep-inputs', ns + '/sensors/depth'])
    start = time.monotonic()
    try:
        with LaunchGroup([observer], ns=ns, log_dir=str(logs),
                         echo=lambda line: None) as group:
            with LaunchGroup([replay], log_dir=str(logs), echo=lambda line: None) as player:
                code = player.wait_for_exit('replay', timeout=timeout)
                if code != 0:
                    raise FlightError(f'replay of {bag} failed ({code}):\n'
                                      + player.output('replay')[-2000:])
                summary = player.output('replay').strip().splitlines()[-1:]
            deadline = time.monotonic() + 30.0
            while heard[0] < expected and time.monotonic() < deadline:
                time.sleep(0.05)
            group.stop()
    finally:
        stop.set()
        spinner.join(timeout=5.0)
        executor.shutdown()
        destroy_nodes([node])
        rclpy.try_shutdown(context=context)
    wall = time.monotonic() - start
    say(f'{name}: {len(velocity)} estimates in {wall:.1f} s wall; replay: '
        + ' '.join(summary)[:200])
    return velocity, depth, wall


def _depth_count(bag, ns=TOPIC_NS):
    from glider_bag.reader import BagReader
    info = BagReader(bag).scan()
    topic = info.topics.get(ns + '/sensors/depth')
    return topic.count if topic else 0


def topic_series(bag, topic, fields, stamps=None):
    """``(t [s], {field: values})`` of one topic of a bag, decoded with its own schema;
    ``stamps``, a list, receives the exact publish times [ns] (a float of epoch seconds
    does not hold nanoseconds)."""
    from glider_bag.reader import BagReader, decoder_for
    t, values, decode = [], {f: [] for f in fields}, None
    for msg in BagReader(bag).messages(topics={topic}):
        decode = decode or decoder_for(msg.topic)
        m = decode(msg.data)
        t.append(msg.publish_time / NS)
        if stamps is not None:
            stamps.append(msg.publish_time)
        for f in fields:
            obj = m
            for part in f.split('.'):
                obj = getattr(obj, part)
            values[f].append(obj)
    return np.asarray(t), {f: np.asarray(v, dtype=float) for f, v in values.items()}


def estimates(bag, velocity, depth_prior, surface, ns=TOPIC_NS, complete=True):
    """Arrays on the bag's depth stamps: the observer's speed, its std, vertical speed,
    horizontal speed and the depth innovations' normalized squares (:func:`fly`'s
    ``velocity`` and ``depth_prior``), and ``missing``, the number of depths without an
    estimate of their stamp (the node refused them): :class:`FlightError` when there are
    any and ``complete``, else the arrays hold only the stamps with one."""
    stamps = []
    t, d = topic_series(bag, ns + '/sensors/depth', ['z', 'variance'], stamps)
    tp, p = topic_series(bag, ns + '/sensors/pitch', ['theta'])
    have = np.array([s in velocity for s in stamps], dtype=bool)
    missing = int(len(stamps) - have.sum())
    if missing and (complete or not have.any()):
        raise FlightError(f'{missing} of {len(stamps)} depth samples of {bag} got no '
                          'estimate')
    stamps = [s for s, ok in zip(stamps, have) if ok]
    t, d = t[have], {k: v[have] for k, v in d.items()}
    k = np.clip(np.searchsorted(tp, t, side='right') - 1, 0, len(tp) - 1)
    pitch = p['theta'][k]
    v = np.array([velocity[s] for s in stamps])
    v1, v3, c11, c13, c33 = v.T
    speed = np.hypot(v1, v3)
    with np.errstate(invalid='ignore', divide='ignore'):
        j1, j3 = v1 / speed, v3 / speed
        std = np.sqrt(np.maximum(j1 * j1 * c11 + 2 * j1 * j3 * c13 + j3 * j3 * c33, 0.0))
    std = np.where(speed > 1e-9, std, np.sqrt(np.maximum(c11, 0.0)))
    prior = np.array([depth_prior.get(s, (np.nan, np.nan)) for s in stamps])
    nis = (d['z'] - prior[:, 0]) ** 2 / prior[:, 1]
    flying = (d['z'] > surface) & (prior[:, 0] > surface)
    return dict(t=t, depth=d['z'], pitch=pitch, speed=speed, speed_std=std,
                w=-v1 * np.sin(pitch) + v3 * np.cos(pitch),
                u=v1 * np.cos(pitch) + v3 * np.sin(pitch), nis=nis, flying=flying,
                missing=missing)


# -- gliderflight -----------------------------------------------------------------------------
def gliderflight_models(npy, first_half, cache_dir, quick):
    """gliderflight's steady-state and dynamic models calibrated on the first half (Cd0,
    mg) from the depth rate; returns ``{name: (U, fitted, seconds, cached)}``."""
    import gliderflight
    t, P, pitch, vb, rho, _dvl = np.load(npy)
    data = dict(time=t, pressure=P, pitch=pitch, buoyancy_change=vb, density=rho)
    s = GF_SETTINGS
    key = hashlib.sha256(json.dumps([s, hashlib.sha256(open(npy, 'rb').read()).hexdigest()],
                                    sort_keys=True).encode()).hexdigest()[:16]
    out = {}
    for name in ('steady', 'dynamic'):
        cache = Path(cache_dir) / f'gliderflight_{name}_{key}.json'
        start = time.monotonic()
        if name == 'steady':
            model = gliderflight.SteadyStateCalibrate(rho0=s['rho0'])
        else:
            model = gliderflight.DynamicCalibrate(rho0=s['rho0'], k1=s['k1'], k2=s['k2'],
                                                  dt=s['dt'])
        model.define(ah=s['ah'], Cd1=s['Cd1'])
        model.set_input_data(**{k: v.copy() for k, v in data.items()})
        model.OR(P * 10 < s['mask_dbar'][0])
        model.OR(P * 10 > s['mask_dbar'][1])
        model.OR(~first_half)
        model.define(Cd0=s['Cd0'], mg=s['mg'], Vg=s['Vg'])
        cached = quick and name == 'dynamic' and cache.exists()
        if cached:
            fitted = json.loads(cache.read_text())
        else:
            fitted = {k: float(v) for k, v in model.calibrate('Cd0', 'mg').items()}
            cache.parent.mkdir(parents=True, exist_ok=True)
            cache.write_text(json.dumps(fitted))
        model.define(**fitted)
        model.solve({k: v.copy() for k, v in data.items()})
        out[name] = (np.asarray(model.U, dtype=float), fitted, time.monotonic() - start, cached)
        log(f'gliderflight {name}: Cd0 {fitted["Cd0"]:.4f}, mg {fitted["mg"]:.4f} kg '
            f'({"cached calibration, " if cached else ""}{time.monotonic() - start:.0f} s)')
    return out


# -- scoring ----------------------------------------------------------------------------------
def score_speed(t, est, std, dvl, halves):
    from glider_estimator.flight_analysis import coverage, rms
    out = {}
    for label, sel in halves.items():
        ok = sel & np.isfinite(dvl)
        out[label] = {'rms_mps': rms(est[ok] - dvl[ok]), 'n': int(ok.sum())}
        if std is not None:
            out[label]['within_2sigma'] = coverage(est[ok], std[ok], dvl[ok])
    return out


def per_dive(t, depth, dvl, models, surface=0.5):
    from glider_estimator.flight_analysis import segments
    rows = []
    for i0, i1 in segments(depth > surface):
        ok = np.isfinite(dvl[i0:i1])
        if ok.sum() < 20:
            continue
        row = {'t_start': float(t[i0]), 'n_dvl': int(ok.sum()),
               'dvl_mean_mps': float(np.mean(dvl[i0:i1][ok]))}
        for name, est in models.items():
            row[f'{name}_bias_mps'] = float(np.mean(est[i0:i1][ok] - dvl[i0:i1][ok]))
        rows.append(row)
    return rows


def score_dbd(name, bag, est, cfg_surface):
    """Consistency, vertical speed and dead reckoning of one dbdreader flight."""
    from glider_estimator import flight_analysis as fa
    t, flying = est['t'], est['flying']
    nis = est['nis'][flying & np.isfinite(est['nis'])]
    lo, hi = fa.nis_band(len(nis))
    held = est['nis'][flying & np.isfinite(est['nis']) & (t >= t[0] + 0.5 * (t[-1] - t[0]))]
    lo2, hi2 = fa.nis_band(len(held))
    rate = np.gradient(est['depth'], t)
    w_err = (est['w'] - rate)[flying]
    tf, fix = topic_series(bag, TOPIC_NS + '/sensors/gps_fix', ['latitude', 'longitude'])
    th, hd = topic_series(bag, TOPIC_NS + '/sensors/heading', ['heading'])
    heading = hd['heading'][np.clip(np.searchsorted(th, t, side='right') - 1, 0, len(th) - 1)]
    u_obs = np.where(flying, np.abs(est['u']), 0.0)
    u_aoa = fa.constant_aoa_speed(t, est['depth'], est['pitch'])
    lat0, lon0 = fix['latitude'][0], fix['longitude'][0]
    east, north = fa.local_en(fix['latitude'], fix['longitude'], lat0, lon0)
    dives = []
    for t0, t1 in fa.dives_between_fixes(t, est['depth'], tf):
        a, b = np.searchsorted(tf, t0), np.searchsorted(tf, t1)
        gps = np.array([east[b] - east[a], north[b] - north[a]])
        row = {'t_start_fix': t0, 't_end_fix': t1, 'duration_s': t1 - t0,
               'gps_displacement_m': float(np.hypot(*gps))}
        for label, u in (('observer', u_obs), ('constant_aoa', u_aoa)):
            dr = np.array(fa.dead_reckon(t, u, heading, t0, t1))
            row[f'{label}_error_m'] = float(np.hypot(*(dr - gps)))
            row[f'{label}_distance_m'] = float(np.hypot(*dr))
            # What the difference implies: the depth-averaged current [m/s] (east, north).
            row[f'{label}_implied_current_mps'] = ((gps - dr) / (t1 - t0)).tolist()
        dives.append(row)
    current = slocum_current(name)
    return {'bag': str(bag), 'depth_samples': int(len(t)), 'flying_samples': int(flying.sum()),
            'slocum_water_velocity_mps': current,
            'nis_mean': float(np.mean(nis)), 'nis_band_95': [lo, hi],
            'nis_inside_band': bool(lo <= np.mean(nis) <= hi),
            'nis_mean_second_half': float(np.mean(held)), 'nis_band_95_second_half': [lo2, hi2],
            'nis_inside_band_second_half': bool(lo2 <= np.mean(held) <= hi2),
            'max_speed_mps': float(np.nanmax(est['speed'])),
            'vertical_speed_vs_depth_rate': {
                'rms_mps': fa.rms(w_err), 'bias_mps': float(np.nanmean(w_err)),
                'correlation': float(np.corrcoef(est['w'][flying], rate[flying])[0, 1])},
            'dead_reckoning': dives}


def slocum_current(name):
    """The Slocum's own depth-averaged current estimate (m_water_vx, m_water_vy, east and
    north [m/s]) as its log records them: ``[[t, vx, vy], ...]`` (read with dbdreader; not
    an input of anything here, a comparison only)."""
    import dbdreader

    from glider_bag import datasets
    data = Path(datasets.dbdreader_data())
    log_file = next(data / f for f in datasets.DBD_FLIGHTS if f.startswith(name))
    dbd = dbdreader.DBD(str(log_file), cacheDir=str(data / 'cac'))
    try:
        tx, vx = dbd.get('m_water_vx')
        _, vy = dbd.get('m_water_vy')
    finally:
        dbd.close()
    return [[float(a), float(b), float(c)] for a, b, c in zip(tx, vx, vy)]


def _observer_noise(path):
    """The noise levels calibrate_flight derived for a log (its observer parameter file)."""
    import yaml
    params = yaml.safe_load(Path(path).read_text())['/**/flight_observer']['ros__parameters']
    return {k: params[k] for k in ('depth_std', 'accel_noise', 'trim_noise') if k in params}


# -- outputs ----------------------------------------------------------------------------------
def write_csv(path, t, speed, std):
    """``time`` [s, the data's epoch], ``speed`` and ``speed_std`` [m/s], a row each."""
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(['time', 'speed', 'speed_std'])
        for row in zip(t.tolist(), speed.tolist(), std.tolist()):
            writer.writerow([f'{row[0]:.3f}', f'{row[1]:.5f}', f'{row[2]:.5f}'])


def plot(path, t, est, std, gf, dvl, t_half):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    hours = (t - t[0]) / 3600.0
    fig, axes = plt.subplots(2, 1, figsize=(13, 8))
    for ax, window in zip(axes, (None, (2.2, 2.7))):
        ax.fill_between(hours, est - 2 * std, est + 2 * std, color='C0', alpha=0.2,
                        lw=0, label='observer +-2 sigma')
        ax.plot(hours, est, 'C0', lw=0.8, label='flight observer')
        ax.plot(hours, gf['steady'][0], 'C1', lw=0.6, label='gliderflight steady')
        ax.plot(hours, gf['dynamic'][0], 'C2', lw=0.6, label='gliderflight dynamic')
        ax.plot(hours, dvl, 'k.', ms=1.5, label='DVL (reference)')
        ax.axvline((t_half - t[0]) / 3600.0, color='0.5', ls='--', lw=1)
        ax.set_ylabel('speed through water [m/s]')
        ax.set_ylim(0, 0.6)
        if window:
            ax.set_xlim(*window)
        ax.grid(alpha=0.3)
    axes[0].set_title('gliderflight data set (Baltic Slocum): calibration on the first half '
                      '(left of the dashed line), held out on the second')
    axes[0].legend(loc='upper right', ncol=5, fontsize=8)
    axes[1].set_xlabel('hours since start')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- main -------------------------------------------------------------------------------------
def isolate_domain():
    """A ROS domain of this run's own, unless ``$ROS_DOMAIN_ID`` is set: a free one, claimed
    as the demo claims its own (:func:`glider_bringup.demo.free_domain`, in 1..101, so Fast
    DDS's ports stay below Linux's ephemeral range), and discovery on this host only. (It
    was 102 + pid % 100, unprobed: two runs could share one, and their ports lay in the
    ephemeral range.)"""
    if 'ROS_DOMAIN_ID' not in os.environ:
        from glider_bringup.demo import free_domain
        os.environ['ROS_DOMAIN_ID'] = str(free_domain(os.getpid()))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def interruptible(func, *args, prog='real_flight'):
    """``func(*args)`` with SIGINT and SIGTERM raised as an interrupt
    (:func:`glider_ros.signals.signals_as_interrupt`), so that each LaunchGroup and
    subprocess on the way out stops what it started (a plain SIGTERM would end this process
    and leave the nodes running). Further signals during that cleanup are ignored.

    Returns
    -------
    int
        ``func``'s return value, 1 after ``prog: `` and the message of a
        :class:`FlightError`, or 128 + the signal number after one line on stderr.
    """
    with signals_as_interrupt():
        try:
            return func(*args)
        except FlightError as exc:
            print(f'{prog}: {exc}', file=sys.stderr, flush=True)
            return 1
        except KeyboardInterrupt as exc:
            print(f'{prog}: stopped by {signal_name(exc)}; the nodes it started were stopped '
                  'and its outputs are incomplete', file=sys.stderr, flush=True)
            return exit_status(exc)


def main(argv=None):
    parser = argparse.ArgumentParser(prog='real_flight',
                                     description=' '.join(__doc__.split('\n\n')[0].split()))
    parser.add_argument('--out', default=None)
    parser.add_argument('--quick', action='store_true',
                        help='reuse a cached gliderflight dynamic calibration')
    args = parser.parse_args(argv)
    return interruptible(_run, args)


def _run(args):
    out = Path(args.out or Path('runs') / time.strftime('real_flight-%Y%m%d-%H%M%S'))
    out.mkdir(parents=True, exist_ok=True)
    isolate_domain()
    started = time.monotonic()
    from glider_bag import datasets
    npy = datasets.gliderflight_data()
    dbd_dir = Path(datasets.dbdreader_data())
    log(f'data: {npy}, {dbd_dir}')
    py = sys.executable
    bags = {'gliderflight': out / 'gliderflight.mcap'}
    run([py, '-m', 'glider_bag', 'import-slocum', npy, '--out', bags['gliderflight'],
         '--overwrite'])
    for f in datasets.DBD_FLIGHTS:
        name = f.split('-')[0]
        bags[name] = out / f'{name}.mcap'
        run([py, '-m', 'glider_bag', 'import-slocum', dbd_dir / f, '--out', bags[name],
             '--cache-dir', dbd_dir / 'cac', '--overwrite'])
    vehicles, observer_params = {}, {}
    for name, bag in bags.items():
        vehicles[name] = out / f'{name}_calibrated.yaml'
        observer_params[name] = out / f'{name}_observer.yaml'
        extra = (['--fit', 'mass', 'drag', '--depth-range', '10', '35']
                 if name == 'gliderflight' else
                 ['--fit', 'mass', 'drag', '--depth-range', '5', '35',
                  '--reference-density', 'auto'])
        run([py, '-m', 'glider_estimator.flight_calibrate', bag, '--first-half', '--out',
             vehicles[name], '--observer-params', observer_params[name], *extra])

    from glider_estimator.flight import FlightObserverConfig
    surface = FlightObserverConfig.from_parameters({}).surface_depth
    flown = {}
    for name, bag in bags.items():
        velocity, prior, wall = fly(bag, observer_params[name], out, name)
        flown[name] = (estimates(bag, velocity, prior, surface), wall)

    # The gliderflight data set: the DVL scores; gliderflight's models beside the observer.
    t, P, _, _, _, dvl = np.load(npy)
    est = flown['gliderflight'][0]
    assert np.allclose(est['t'], t), 'the bag has the stamps of the data set'
    t_half = t[0] + 0.5 * (t[-1] - t[0])
    halves = {'first_half': t < t_half, 'second_half': t >= t_half, 'whole': t == t}
    gf = gliderflight_models(npy, t < t_half, datasets.cache_dir(), args.quick)
    write_csv(out / 'speed_through_water.csv', t, est['speed'], est['speed_std'])
    plot(out / 'speed_through_water.png', t, est['speed'], est['speed_std'], gf, dvl, t_half)
    nis = est['nis'][est['flying']]
    summary = {
        'data': {'gliderflight': npy, 'dbdreader': str(dbd_dir)},
        'split_time': float(t_half),
        'observer': score_speed(t, est['speed'], est['speed_std'], dvl, halves),
        'gliderflight_steady': score_speed(t, gf['steady'][0], None, dvl, halves),
        'gliderflight_dynamic': score_speed(t, gf['dynamic'][0], None, dvl, halves),
        'gliderflight_fitted': {k: v[1] for k, v in gf.items()},
        'gliderflight_dynamic_cached': gf['dynamic'][3],
        'observer_nis_mean': float(np.mean(nis)),
        'per_dive': per_dive(t, est['depth'], dvl, {
            'observer': est['speed'], 'steady': gf['steady'][0],
            'dynamic': gf['dynamic'][0]}),
        'replay_wall_s': {k: v[1] for k, v in flown.items()},
        'dbdreader': {k: score_dbd(k, bags[k], flown[k][0], surface)
                      for k in bags if k != 'gliderflight'},
        'vehicles': {k: str(v) for k, v in vehicles.items()},
        'observer_noise': {k: _observer_noise(v) for k, v in observer_params.items()},
        'wall_s': time.monotonic() - started,
    }
    keys = {'real_speed_rms_observer_mps': summary['observer']['second_half']['rms_mps'],
            'real_speed_rms_gliderflight_steady_mps':
                summary['gliderflight_steady']['second_half']['rms_mps'],
            'real_speed_rms_gliderflight_dynamic_mps':
                summary['gliderflight_dynamic']['second_half']['rms_mps']}
    summary['keys'] = keys
    (out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    for label in ('first_half', 'second_half', 'whole'):
        o = summary['observer'][label]
        log(f'{label:12s} RMS vs DVL: observer {100 * o["rms_mps"]:.2f} cm/s '
            f'({100 * o["within_2sigma"]:.1f} % within 2 sigma), gliderflight steady '
            f'{100 * summary["gliderflight_steady"][label]["rms_mps"]:.2f}, dynamic '
            f'{100 * summary["gliderflight_dynamic"][label]["rms_mps"]:.2f} cm/s '
            f'(n = {o["n"]})')
    log(f'gliderflight: depth NIS {summary["observer_nis_mean"]:.2f} (noise levels from the '
        'calibration half: ' + ', '.join(f'{k} {v:.3g}' for k, v in
                                         summary['observer_noise']['gliderflight'].items())
        + ')')
    for name, s in summary['dbdreader'].items():
        dr = s['dead_reckoning']
        log(f'{name}: NIS {s["nis_mean"]:.2f} (95 % band {s["nis_band_95"][0]:.2f}-'
            f'{s["nis_band_95"][1]:.2f}; second half {s["nis_mean_second_half"]:.2f}, band '
            f'{s["nis_band_95_second_half"][0]:.2f}-{s["nis_band_95_second_half"][1]:.2f}), '
            f'vertical speed - depth rate RMS '
            f'{100 * s["vertical_speed_vs_depth_rate"]["rms_mps"]:.1f} cm/s, DR error at '
            f'{len(dr)} surfacings: observer '
            + ', '.join(f'{d["observer_error_m"]:.0f}' for d in dr) + ' m; constant AoA '
            + ', '.join(f'{d["constant_aoa_error_m"]:.0f}' for d in dr) + ' m; implied current '
            + ', '.join('({:.2f}, {:.2f})'.format(*d['observer_implied_current_mps'])
                        for d in dr)
            + ' m/s (E, N); Slocum m_water_vx/vy '
            + ', '.join(f'({c[1]:.2f}, {c[2]:.2f})' for c in s['slocum_water_velocity_mps']
                        if c[1] or c[2]))
    log(f'outputs: {out}/ (speed_through_water.csv, summary.json, speed_through_water.png, '
        f'bags, calibrated vehicles) in {summary["wall_s"]:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
