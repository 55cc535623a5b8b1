"""Real glider data (docs/real_gliders.md): the environment in the model, the Slocum vehicle
file, import of real logs, calibration, and the flight observer core and node, on small
slices of the data sets shipped in gliderflight's and dbdreader's sdists.

The sdists are fetched once into the cache (glider_bag.datasets; CI has PyPI). A failed
download fails these tests with its reason: they never skip. The full runs are
scripts/real_flight.sh and the benchmark (bench/real_data.py)."""

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ros_testing

NS = 1_000_000_000
G = 9.81


@pytest.fixture(scope='session')
def real_data():
    """``(gliderflight .npy path, dbdreader data dir)``, fetched once (sha256-checked)."""
    from glider_bag import datasets
    try:
        return datasets.gliderflight_data(), datasets.dbdreader_data()
    except datasets.DatasetError as exc:
        pytest.fail(f'the real data sets could not be fetched: {exc}')


@pytest.fixture(scope='session')
def gf_array(real_data):
    return np.load(real_data[0])


def one_dive(array):
    """Samples of the third dive and climb of the gliderflight data set (~11 min)."""
    t = array[0] - array[0][0]
    return array[:, (t >= 1900.0) & (t < 2560.0)]


def import_bag(args, tmp_path, name='out.mcap'):
    from glider_bag import slocum_import
    out = tmp_path / name
    assert slocum_import.main([*map(str, args), '--out', str(out)]) == 0
    return out


def bag_fields(bag, topic, fields):
    from glider_bag.reader import BagReader, decoder_for
    rows, stamps, decode = [], [], None
    for msg in BagReader(bag).messages(topics={topic}):
        decode = decode or decoder_for(msg.topic)
        m = decode(msg.data)
        stamps.append(msg.publish_time)
        rows.append([getattr(m, f) for f in fields])
    return np.array(stamps), np.array(rows, dtype=float)


# -- the environment in the model -------------------------------------------------------------
def test_net_buoyancy_is_gliderflights():
    import gliderflight

    from glider_dynamics import net_buoyancy
    gm = gliderflight.SteadyStateGliderModel(rho0=1004)
    gm.define(mg=70.0, Vg=70 / 1004)
    rho = np.array([1004.5, 1006.0, 1007.0])
    pressure = np.array([0.0, 2e5, 4e5])
    dv = np.array([-230e-6, 0.0, 231e-6])
    FB, _ = gm.compute_FB_and_Fg(pressure, rho, dv)
    assert np.allclose(net_buoyancy(rho, pressure, 70 / 1004, dv, 5e-10, 9.81), FB,
                       rtol=1e-14)


def test_model_without_environment_is_unchanged_and_with_reference_water_agrees():
    from glider_dynamics import Environment, GliderModel, rogue, steady_glide
    vehicle = rogue()
    eq = steady_glide(vehicle, math.radians(-30), speed=0.3)
    s, u = eq.state(), np.zeros(3)
    plain = GliderModel(vehicle)
    # Reference water (rho = rho0, rigid hull): the same model, through the slow path.
    same = GliderModel(vehicle, environment=Environment(vehicle.rho0, compressible=False))
    assert np.allclose(same.derivatives(s, u), plain.derivatives(s, u), atol=1e-12)
    assert np.allclose(same.step(s, u, 0.1), plain.step(s, u, 0.1), atol=1e-12)
    # 2 % denser water: m displaced and the forces 2 % larger, by eq. (24).
    from glider_dynamics.model import hydrodynamics
    dense = GliderModel(vehicle, environment=Environment(vehicle.rho0 * 1.02))
    alpha, _, D, L, _ = hydrodynamics(vehicle, eq.v1, eq.v3)
    m3 = vehicle.m_h + eq.mb + vehicle.m_f3
    expected = (-0.02 * vehicle.m * vehicle.g * math.cos(eq.theta)
                + 0.02 * (-L * math.cos(alpha) - D * math.sin(alpha))) / m3
    change = dense.derivatives(s, u) - plain.derivatives(s, u)
    assert change[5] == pytest.approx(expected, rel=1e-9)
    assert change[5] < 0.0                    # more buoyant: less sinking


def test_density_profile_pressure_is_the_hydrostatic_integral():
    from glider_dynamics import DensityProfile, Environment
    from glider_dynamics.environment import EnvironmentParameterError
    prof = DensityProfile((0.0, 20.0, 40.0), (1004.0, 1006.0, 1007.0))
    z = np.linspace(0, 50, 501)
    numeric = G * np.concatenate(([0.0], np.cumsum(0.5 * (prof(z[1:]) + prof(z[:-1]))
                                                   * np.diff(z))))
    assert np.allclose(prof.pressure(z), numeric, rtol=1e-12, atol=1e-6)
    env = Environment(prof)
    assert env.rho(30.0) == pytest.approx(1006.5)
    with pytest.raises(EnvironmentParameterError):
        DensityProfile((0.0, 0.0), (1004.0, 1005.0))
    with pytest.raises(ValueError):
        Environment(1500.0)


def test_slocum_vehicle_is_gliderflights_parameters():
    import gliderflight

    from glider_dynamics import slocum_shallow
    from glider_estimator.flight import Hull
    v = slocum_shallow()
    gm = gliderflight.SteadyStateGliderModel(rho0=1004)
    gm.define(ah=3.8, Cd1=10.5, Cd0=0.15, mg=70.0, Vg=70 / 1004)
    half = 0.5 * v.rho0 * gm.S
    assert v.K_L == pytest.approx(half * (gm.aw + gm.ah), rel=1e-5)
    assert v.K_D == pytest.approx(half * gm.Cd1, rel=1e-6)
    assert v.K_D0 == pytest.approx(half * gm.Cd0, rel=1e-6)
    assert v.epsilon == gm.epsilon
    hull = Hull(v)
    assert hull.mg == pytest.approx(gm.mg) and hull.volume == pytest.approx(gm.Vg, rel=1e-9)
    assert v.m_f1 == pytest.approx(0.2 * 70) and v.m_f3 == pytest.approx(0.98 * 70)


# -- import ---------------------------------------------------------------------------------
def test_import_one_dive_of_the_gliderflight_data_in_si(gf_array, tmp_path):
    dive = one_dive(gf_array)
    src = tmp_path / 'dive.npy'
    np.save(src, dive)
    bag = import_bag([src], tmp_path)
    t, P, pitch, vb, rho, _ = dive
    stamps, depth = bag_fields(bag, '/glider/sensors/depth', ['z'])
    assert np.array_equal(stamps, np.round(t * NS).astype(np.int64))   # the log's clock
    assert np.allclose(depth[:, 0], P * 1e5 / (rho.mean() * G))
    _, vol = bag_fields(bag, '/glider/sensors/buoyancy_change', ['volume'])
    assert np.allclose(vol[:, 0], vb * 1e-6)
    _, th = bag_fields(bag, '/glider/sensors/pitch', ['theta'])
    assert np.array_equal(th[:, 0], pitch)
    _, dens = bag_fields(bag, '/glider/sensors/density', ['rho'])
    assert np.array_equal(dens[:, 0], rho)
    from glider_bag.reader import BagReader
    topics = set(BagReader(bag).scan().topics)
    assert not any('dvl' in name or 'truth' in name or 'estimate' in name for name in topics)


def test_import_a_dbdreader_log_with_gps_heading_and_battery(real_data, tmp_path):
    import dbdreader
    data = real_data[1]
    log = os.path.join(data, 'amadeus-2014-204-05-000.dbd')
    bag = import_bag([log, '--cache-dir', os.path.join(data, 'cac')], tmp_path)
    ref = dbdreader.DBD(log, cacheDir=os.path.join(data, 'cac'))
    try:
        tb, battpos = ref.get('m_battpos')
        tl, lat = ref.get('m_gps_lat')
        _, heading = ref.get('m_heading')
        tp, pressure = ref.get('m_pressure')
    finally:
        ref.close()
    stamps, rp1 = bag_fields(bag, '/glider/sensors/moving_mass', ['rp1'])
    assert np.allclose(rp1[:, 0], battpos * 0.0254)                       # inches -> m
    assert np.array_equal(stamps, np.round(tb * NS).astype(np.int64))
    _, fix = bag_fields(bag, '/glider/sensors/gps_fix', ['latitude', 'longitude'])
    assert len(fix) == len(tl) and np.allclose(fix[:, 0], lat)
    assert np.all((fix[:, 0] > 54) & (fix[:, 0] < 55) & (fix[:, 1] > 7) & (fix[:, 1] < 8))
    _, hd = bag_fields(bag, '/glider/sensors/heading', ['heading'])
    assert np.allclose(hd[:, 0], np.mod(heading, 2 * math.pi))
    _, z = bag_fields(bag, '/glider/sensors/depth', ['z'])
    assert np.allclose(z[:, 0], np.maximum(pressure, 0) * 1e5 / (1025.0 * G))   # bar -> m


def broken_inputs(data):
    """Every broken file of dbdreader's data, and the ways a file can be unusable."""
    cac = os.path.join(data, 'cac')
    return {
        'empty': ([os.path.join(data, 'empty-2014-204-05-000.dbd'), '--cache-dir', cac],
                  'empty'),
        'invalid encoding': ([os.path.join(data, 'invalid_encoding-2014-204-05-000.dbd'),
                              '--cache-dir', cac], 'encoding'),
        'cache file missing': ([os.path.join(data, 'amadeus-2014-204-05-000.dbd'),
                                '--cache-dir', os.path.join(data, 'cac_missing')],
                               'Cache file'),
        'no usable sensors': ([os.path.join(data, 'amadeus-2014-204-05-000.tbd'),
                               '--cache-dir', cac], 'no usable sensors'),
        'not a log': ([os.path.join(data, 'dbd2asc_output.txt')], 'not a Slocum'),
        'no such file': ([os.path.join(data, 'nothing-here.dbd')], 'no such file'),
        'no cache folder': ([os.path.join(data, 'amadeus-2014-204-05-000.dbd'),
                             '--cache-dir', os.path.join(data, 'nope')], 'does not exist'),
    }


@pytest.mark.parametrize('case', ['empty', 'invalid encoding', 'cache file missing',
                                  'no usable sensors', 'not a log', 'no such file',
                                  'no cache folder'])
def test_a_bad_file_gets_one_line_and_exit_2(real_data, tmp_path, capsys, case):
    from glider_bag import slocum_import
    args, words = broken_inputs(real_data[1])[case]
    out = tmp_path / 'x.mcap'
    assert slocum_import.main([*args, '--out', str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('import-slocum: ') and words in err[0], err
    assert not out.exists()


def damaged(data, tmp_path, name, change):
    """A copy of the amadeus .dbd as ``name`` in ``tmp_path``, its bytes changed by
    ``change(bytearray)``; returns (path, cache folder)."""
    blob = bytearray(open(os.path.join(data, 'amadeus-2014-204-05-000.dbd'), 'rb').read())
    change(blob)
    path = tmp_path / name
    path.write_bytes(bytes(blob))
    return str(path), os.path.join(data, 'cac')


def retagged(text):
    def change(blob):
        at = blob.index(b'num_ascii_tags:    14')
        blob[at:at + 21] = text
    return change


@pytest.mark.timeout(120)
@pytest.mark.parametrize('case', ['cut in line 2', 'cut in line 5', 'tags 1', 'tags xx',
                                  'no tags'])
def test_a_log_cut_in_its_header_gets_one_line_and_exit_2(real_data, tmp_path, capsys, case):
    """dbdreader reads header lines until num_ascii_tags of them, and empty lines at the end
    of the file for ever: these hung the import (the pytest timeout is the failure)."""
    from glider_bag import slocum_import
    change, words = {
        'cut in line 2': (lambda b: b.__delitem__(slice(10, None)), 'cut short in its header'),
        'cut in line 5': (lambda b: b.__delitem__(slice(100, None)),
                          'cut short in its header (line 5 of 14)'),
        'tags 1': (retagged(b'num_ascii_tags:    1 '), 'num_ascii_tags 1 in line 3'),
        'tags xx': (retagged(b'num_ascii_tags:    xx'), 'num_ascii_tags xx in line 3'),
        'no tags': (retagged(b'num_ascii_togs:    14'), 'no end of its header'),
    }[case]
    path, cac = damaged(real_data[1], tmp_path, 'cut-2014-204-05-000.dbd', change)
    out = tmp_path / 'x.mcap'
    assert slocum_import.main([path, '--cache-dir', cac, '--out', str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f'import-slocum: {path}: ') and words in err[0]
    assert not out.exists()


def test_a_damaged_log_imports_the_samples_of_its_time_and_says_what_it_left_out(
        real_data, tmp_path, capsys):
    """Bytes changed in the binary part (a damaged transfer) read as values and times of any
    size (1e-111 to 1e307 s): the import raised OverflowError or SystemError tracebacks, or
    (times near 0) wrote a bag of 44 years. The samples outside the log's own time (a day
    before its header's fileopen_time to 30 days after) are left out, counted and said."""
    import random

    from glider_bag import slocum_import
    from glider_bag.reader import BagReader

    def change(blob):
        rng = random.Random(1)
        for _ in range(20):
            blob[rng.randrange(len(blob))] = rng.randrange(256)

    path, cac = damaged(real_data[1], tmp_path, 'damaged-2014-204-05-000.dbd', change)
    record = slocum_import.read([path], cac)
    opened = 1406221382.0                               # Thu_Jul_24_17:03:02_2014 (UTC)
    assert record.time_range == (opened - 86400.0, opened + 30 * 86400.0)
    assert record.bad_time and all(n > 0 for n in record.bad_time.values())
    for t, _ in record.series.values():
        assert np.all((t >= opened - 86400.0) & (t < opened + 30 * 86400.0))
    out = tmp_path / 'damaged.mcap'
    assert slocum_import.main([path, '--cache-dir', cac, '--out', str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'left out, with a time outside 2014-07-23 17:03 to 2014-08-23' \
        in err[0] and f'{record.bad_time["depth"]} depth' in err[0], err
    info = BagReader(out).scan()
    assert info.finished and opened - 86400 <= info.start_time / NS
    assert info.end_time / NS < opened + 30 * 86400
    # The log as shipped has every sample within its time: nothing left out.
    clean = slocum_import.read([os.path.join(real_data[1], 'amadeus-2014-204-05-000.dbd')],
                               cac)
    assert clean.bad_time == {} and clean.time_range == record.time_range


def test_the_command_line_exits_2_without_a_traceback(real_data, tmp_path, ros_env):
    args, _ = broken_inputs(real_data[1])['empty']
    proc = subprocess.run([sys.executable, '-m', 'glider_bag', 'import-slocum', *args,
                           '--out', str(tmp_path / 'x.mcap')], capture_output=True,
                          text=True, env=ros_env, timeout=120)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and 'Traceback' not in proc.stderr
    proc = subprocess.run([sys.executable, '-m', 'glider_bag', 'no-such-tool'],
                          capture_output=True, text=True, env=ros_env, timeout=120)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1


# -- calibration ----------------------------------------------------------------------------
def test_calibration_on_ten_minutes_matches_gliderflights_steady_fit(gf_array, tmp_path):
    """Mass and drag from the depth rate of one dive and climb (11 min), against
    gliderflight's steady-state calibration of the same window (an independent model)."""
    import gliderflight
    import yaml

    from glider_estimator import flight_calibrate
    dive = one_dive(gf_array)
    src = tmp_path / 'dive.npy'
    np.save(src, dive)
    bag = import_bag([src], tmp_path)
    out, params = tmp_path / 'calibrated.yaml', tmp_path / 'observer.yaml'
    assert flight_calibrate.main([str(bag), '--out', str(out), '--window', '0', '660',
                                  '--fit', 'mass', 'drag', '--observer-params',
                                  str(params)]) == 0
    fitted = yaml.safe_load(out.read_text())
    noise = yaml.safe_load(params.read_text())['/**/flight_observer']['ros__parameters']
    assert noise['vehicle_file'] == str(out) and \
        {'depth_std', 'accel_noise', 'trim_noise'} <= set(noise)
    assert 'NIS' not in params.read_text()
    mass = fitted['m_h'] + fitted['m_bar']
    cd0 = fitted['K_D0'] / (0.5 * fitted['rho0'] * 0.1)
    t, P, pitch, vb, rho, _ = dive
    gm = gliderflight.SteadyStateCalibrate(rho0=1004)
    gm.define(ah=3.8, Cd1=10.5)
    gm.set_input_data(time=t, pressure=P, pitch=pitch, buoyancy_change=vb, density=rho)
    gm.OR(P * 10 < 10)
    gm.OR(P * 10 > 35)
    gm.define(Cd0=0.15, mg=70, Vg=70 / 1004)
    ref = gm.calibrate('Cd0', 'mg')
    assert mass == pytest.approx(ref['mg'], abs=0.03)      # 30 g of 70 kg
    assert cd0 == pytest.approx(ref['Cd0'], rel=0.15)
    assert 'fitted: mass' in out.read_text().splitlines()[2]


def test_calibration_refuses_more_than_three_constants_and_empty_windows(
        gf_array, tmp_path, capsys):
    from glider_estimator import flight_calibrate
    src = tmp_path / 'dive.npy'
    np.save(src, one_dive(gf_array))
    bag = import_bag([src], tmp_path)
    for args, words in ((['--fit', 'mass', 'drag', 'volume', 'mass'], 'at most three'),
                        (['--window', '5000', '6000'], 'holds 0 depth samples'),
                        (['--fit', 'pitch'], 'one to three of')):
        code = flight_calibrate.main([str(bag), '--out', str(tmp_path / 'v.yaml'), *args])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1, err
    assert not (tmp_path / 'v.yaml').exists()


def test_calibration_with_an_output_it_cannot_write_writes_nothing(gf_array, tmp_path, capsys):
    """An --observer-params (or --out) that cannot be written is found before the fit: one
    line, exit 2, and no vehicle file left behind by a run that failed."""
    from glider_estimator import flight_calibrate
    src = tmp_path / 'dive.npy'
    np.save(src, one_dive(gf_array))
    bag = import_bag([src], tmp_path)
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    out = tmp_path / 'v.yaml'
    for args, words in (
            (['--out', str(out), '--observer-params', str(blocker / 'o.yaml')],
             f'--observer-params {blocker / "o.yaml"}: Not a directory'),
            (['--out', str(tmp_path)], f'--out {tmp_path}: a folder')):
        code = flight_calibrate.main([str(bag), '--window', '0', '660', *args])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and not out.exists(), err
        assert len(err) == 1 and words in err[0], err


def test_calibration_refers_the_hull_to_the_logs_water_or_says_it_hit_a_limit(
        real_data, tmp_path, capsys):
    """A North Sea log (1025 kg/m^3) calibrated from the Baltic Slocum (1004 kg/m^3): by
    default the hull is referred to the log's water first and the fit is the glider's
    (within 0.2 kg of the 71.3 kg the North Sea run finds); held to the file's 1004 kg/m^3
    the mass runs into the tank limit of the vehicle file (it used to write that vehicle,
    and then raise a traceback from the noise levels): one line naming the limit and the
    options, exit 2, nothing written."""
    import yaml

    from glider_estimator import flight_calibrate
    _, dbd = real_data
    bag = import_bag([os.path.join(dbd, 'amadeus-2014-204-05-000.dbd'), '--cache-dir',
                      os.path.join(dbd, 'cac')], tmp_path)
    out, params = tmp_path / 'v.yaml', tmp_path / 'o.yaml'
    for extra in ([], ['--observer-params', str(params)]):
        code = flight_calibrate.main([str(bag), '--out', str(out), '--reference-density',
                                      'none', *extra])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1, err
        assert 'limit of the vehicle (mass' in err[0] and '--reference-density' in err[0]
        assert not out.exists() and not params.exists()
    assert flight_calibrate.main([str(bag), '--out', str(out), '--observer-params',
                                  str(params)]) == 0
    fitted = yaml.safe_load(out.read_text())
    assert fitted['rho0'] == pytest.approx(1025.0, abs=0.5)
    assert fitted['m_h'] + fitted['m_bar'] == pytest.approx(71.3, abs=0.2)


def test_noise_levels_recover_a_known_depth_noise_and_never_read_innovations(gf_array):
    """The observer's noise from the calibration window's own evidence: on one real dive
    replaced by the model's own depth plus white noise of 5 cm (a known answer), the depth
    spread gives depth_std 5 cm and the depth-rate residual, now only the differenced
    noise, a small accel_noise; on the real dive the levels are those of the record."""
    from glider_dynamics import slocum_shallow
    from glider_estimator import flight_calibrate as fc
    from glider_estimator.flight import FlightObserverConfig
    t, P, pitch, vb, rho, _ = one_dive(gf_array)
    z = P * 1e5 / (rho.mean() * G)
    config = FlightObserverConfig.from_parameters({}, strict=True, vehicle=slocum_shallow())
    inputs = (pitch, vb * 1e-6, rho)
    w = fc.simulate(config, t, z, *inputs)
    model_z = z[0] + np.concatenate(([0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))))
    noisy = model_z + np.random.default_rng(1).normal(0.0, 0.05, t.shape)
    window = (t[0], t[-1])
    known = fc.noise_levels(config, t, noisy, *inputs, window=window, sensor_variance=0.0)
    assert known['depth_std'] == pytest.approx(0.05, rel=0.15)
    assert known['accel_noise'] < 1e-3
    real = fc.noise_levels(config, t, z, *inputs, window=window)
    assert 0.02 < real['depth_std'] < 0.1 and 3e-4 < real['accel_noise'] < 1e-2
    assert real['spread_samples'] > 100 and real['slow_pairs'] > 100 and real['legs'] == 2
    assert 1e-5 < real['trim_noise'] < 1e-2


# -- the flight observer ---------------------------------------------------------------------
def imported_depth(array):
    """The depths [m] of a slice of the gliderflight array as its import holds them (the
    pressure by the mean density)."""
    _, P, _, _, rho, _ = array
    return P * 1e5 / (rho.mean() * G)


def fed_core(dive, config=None, **params):
    """The core of ``config`` (default: built from ``params``) fed a slice of the
    gliderflight array as its imported bag holds it (1 cm stated depth noise), in stamp
    order; yields ``(stamp [ns], core)`` after each depth."""
    from glider_estimator.flight import FlightObserverConfig
    config = config or FlightObserverConfig.from_parameters(params, strict=True)
    assert all(getattr(config, k) == v for k, v in params.items())
    obs = config.build()
    t, _, pitch, vb, rho, _ = dive
    z = imported_depth(dive)
    for k in range(len(t)):
        s = int(round(t[k] * NS))
        obs.set_pitch(s, pitch[k])
        obs.set_buoyancy_change(s, vb[k] * 1e-6)
        obs.set_density(s, rho[k])
        obs.update_depth(s, z[k], 0.01 ** 2)
        yield s, obs


def run_core(config, array):
    """Speed, its std and the depth NIS after each sample, and the depths."""
    rows = np.array([(*obs.speed(), obs.last_innovation[0] ** 2 / obs.last_innovation[1])
                     for _, obs in fed_core(array, config)])
    return rows[:, 0], rows[:, 1], rows[:, 2], imported_depth(array)


def test_flight_observer_core_on_the_first_hour_against_the_dvl(gf_array):
    """The shipped configuration on the first hour of the Baltic data set (part of the
    calibration half; the held-out score is the benchmark's)."""
    from glider_estimator.flight import FlightObserverConfig
    first = gf_array[:, gf_array[0] - gf_array[0][0] < 3600.0]
    config = FlightObserverConfig.from_parameters({}, strict=True)
    speed, std, nis, z = run_core(config, first)
    dvl = first[5]
    ok = np.isfinite(dvl)
    rms = math.sqrt(np.mean((speed[ok] - dvl[ok]) ** 2))
    assert rms < 0.03, rms
    assert 0.85 <= np.mean(np.abs(speed[ok] - dvl[ok]) <= 2 * std[ok]) <= 1.0
    # Not diverging; not consistent either: the noise comes from the record's own evidence
    # (noise_levels), not from the innovations, and surface waves make the depth noise
    # coloured, which a white R does not hold (2.1 here; docs/real_gliders.md).
    assert 0.5 < np.mean(nis[z > 1.0]) < 4.0
    assert np.all(speed < 0.6)


def test_at_the_surface_the_speed_along_the_body_is_unknown_and_across_it_small():
    """Floating, the glider is at rest, but it may leave the surface at any moment at a speed
    between rest and its glide: v1 carries ``surface_speed_std`` (0.3 / sqrt(3) m/s), v3
    (the angle of attack's part) stays within 1 cm/s; the first prediction in flight then
    starts from that."""
    from glider_estimator.flight import FlightObserverConfig
    config = FlightObserverConfig.from_parameters({}, strict=True)
    assert config.surface_speed_std == pytest.approx(0.3 / math.sqrt(3.0), abs=0.005)
    obs = config.build()
    obs.set_pitch(0, math.radians(-25.0))
    obs.set_buoyancy_change(0, -230e-6)
    for k, z in enumerate((0.2, 0.3, 0.4)):
        obs.update_depth(k * NS, z)
        assert obs.x[1] == obs.x[2] == 0.0
    assert obs.P[1, 1] == pytest.approx(config.surface_speed_std ** 2)
    assert obs.P[2, 2] == pytest.approx(0.01 ** 2)
    assert obs.P[1, 2] == 0.0 and obs.P[0, 1] == 0.0
    obs.update_depth(3 * NS, 0.6)               # the prior is still shallow: z alone
    obs.update_depth(4 * NS, 0.8)               # flying: the velocity is corrected
    assert obs.x[1] > 0.0 and obs.P[1, 1] < config.surface_speed_std ** 2


def test_an_uncalibrated_vehicle_on_a_north_sea_log_stays_finite(real_data, tmp_path):
    """The shipped Baltic Slocum (1004 kg/m^3) flown, uncalibrated, through a North Sea
    log at 1025 kg/m^3: the model is 1.3 kg off. With the speed along the body uncertain at
    the surface, the estimate of a steep dive start went backwards (v1 < 0, where K_D
    alpha^2 is huge) and then NaN in RK4 steps of 1 s. The steps follow the state's
    stiffness, so it stays finite; the poor calibration shows in the innovations."""
    from glider_estimator.flight import FlightObserverConfig
    from glider_estimator.flight_calibrate import read_series, run_observer
    gf, dbd = real_data
    bag = import_bag([os.path.join(dbd, 'amadeus-2014-204-05-000.dbd'), '--cache-dir',
                      os.path.join(dbd, 'cac'), '--density', '1025'], tmp_path)
    series = read_series(bag)
    config = FlightObserverConfig.from_parameters({}, strict=True)
    out = run_observer(config, series, t_end=series['depth'][0][0] + 1800.0)
    assert np.all(np.isfinite(out['speed'])) and np.all(np.isfinite(out['nis']))
    assert np.max(out['speed']) < 1.5
    assert np.mean(out['nis'][out['flying']]) > 5.0      # the calibration is missing


def test_a_prediction_that_is_not_finite_restarts_the_velocity_from_rest(monkeypatch):
    from glider_estimator.flight import FlightObserverConfig
    config = FlightObserverConfig.from_parameters({}, strict=True)
    obs = config.build()
    obs.set_pitch(0, math.radians(-25.0))
    obs.set_buoyancy_change(0, -230e-6)
    for k in range(30):
        obs.update_depth(k * NS, 1.0 + 0.1 * k)
    assert obs.x[1] > 0.1 and obs.restarts == 0
    monkeypatch.setattr(obs, '_step', lambda x, *a: [math.nan, math.inf, 0.0, 0.0])
    y, S = obs.update_depth(30 * NS, 4.0)
    assert obs.restarts == 1
    assert math.isfinite(y) and math.isfinite(S) and np.all(np.isfinite(obs.P))
    assert obs.x[1] == obs.x[2] == 0.0 and obs.x[0] == pytest.approx(4.0, abs=0.2)


def test_flight_observer_config_defaults_and_checks():
    from glider_estimator.flight import FlightConfigError, FlightObserverConfig
    c = FlightObserverConfig.from_parameters({'depth_std': -1.0, 'bogus': 1})
    assert c.depth_std == 0.052 and len(c.problems) == 2
    assert any('bogus' in p for p in c.problems)
    with pytest.raises(FlightConfigError, match='depth_std'):
        FlightObserverConfig.from_parameters({'depth_std': -1.0}, strict=True)
    c = FlightObserverConfig.from_parameters({'vehicle_file': '/nonexistent.yaml'})
    assert c.vehicle.name == 'slocum_shallow' and 'vehicle_file' in c.problems[0]
    obs = c.build()
    with pytest.raises(ValueError):
        obs.update_depth(0, math.nan)
    with pytest.raises(ValueError):
        obs.set_density(0, 2000.0)


def test_flight_observer_node_replays_a_dive_as_the_core_computes(
        gf_array, tmp_path, launch, ros_node, wait_until):
    """The node under replay --lockstep publishes one estimate per depth, the very numbers
    of the core fed the same messages (arrival order within a stamp does not matter)."""
    from geometry_msgs.msg import TwistWithCovarianceStamped

    from glider_bringup import launcher
    from glider_ros.qos import DATA_QOS
    dive = one_dive(gf_array)[:, :150]
    src = tmp_path / 'dive.npy'
    np.save(src, dive)
    bag = import_bag([src], tmp_path)
    got = {}
    node = ros_node('flight_listener')
    node.create_subscription(TwistWithCovarianceStamped, '/glider/estimate/velocity',
                             lambda m: got.__setitem__(
                                 m.header.stamp.sec * NS + m.header.stamp.nanosec,
                                 (m.twist.twist.linear.x, m.twist.twist.linear.z)), DATA_QOS)
    spin = ros_testing.BackgroundSpin(node)
    try:
        launch(launcher.NodeSpec('glider_estimator', 'flight_observer'), ns='/glider')
        group = launch(launcher.NodeSpec('glider_bag', 'replay', [
            str(bag), '--topics', *[f'/glider/sensors/{n}' for n in
                                    ('pitch', 'buoyancy_change', 'density', 'depth')],
            '--rate', '1000000',
            '--wait-for-subscribers', '--lockstep', '/glider/estimate/velocity',
            '--lockstep-inputs', '/glider/sensors/depth']))
        assert group.wait_for_exit('replay', timeout=120) == 0
        wait_until(lambda: len(got) >= dive.shape[1], timeout=30,
                   message='an estimate per depth')
    finally:
        spin.stop()
    for k, (s, obs) in enumerate(fed_core(dive)):
        assert got[s] == pytest.approx((obs.x[1], obs.x[2]), abs=1e-12), k


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_signal_while_real_flight_replays_stops_its_nodes_with_one_line(
        gf_array, tmp_path, ros_env, ros_workspace, ros_node, wait_until, sig):
    """scripts/real_flight.sh stopped by Ctrl-C or SIGTERM while a bag is replayed through
    the observer: one line, exit 128 + the signal, no traceback, and neither the observer
    nor the replay it launched is left running (a SIGTERM used to leave them)."""
    from geometry_msgs.msg import TwistWithCovarianceStamped

    from glider_ros.qos import DATA_QOS
    src = tmp_path / 'dive.npy'
    np.save(src, one_dive(gf_array))
    bag = import_bag([src], tmp_path)
    params = tmp_path / 'observer.yaml'
    params.write_text('/**/flight_observer:\n  ros__parameters:\n    depth_std: 0.052\n')
    got = []
    node = ros_node('real_flight_listener')
    node.create_subscription(TwistWithCovarianceStamped, '/glider/estimate/velocity',
                             got.append, DATA_QOS)
    spin = ros_testing.BackgroundSpin(node)
    driver = ('import sys; from glider_bringup import real_flight as r; '
              'sys.exit(r.interruptible(r.fly, *sys.argv[1:]))')
    proc = subprocess.Popen([sys.executable, '-c', driver, str(bag), str(params),
                             str(tmp_path / 'out'), 'dive'], env=ros_env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=ros_testing.terminal_sigint)
    try:
        # The replay is under way (one estimate of its 660 lockstep steps is out).
        wait_until(lambda: got or proc.poll() is not None, timeout=120,
                   message='the first estimate of the replay')
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        spin.stop()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + sig, (stdout, stderr)
    assert 'Traceback' not in stdout + stderr, stderr
    assert stderr.strip().splitlines() == [
        f'real_flight: stopped by {signal.Signals(sig).name}; the nodes it started were '
        'stopped and its outputs are incomplete']
    left = []
    for cmdline in Path('/proc').glob('[0-9]*/cmdline'):
        try:
            if str(tmp_path).encode() in cmdline.read_bytes():
                left.append(cmdline.parent.name)
        except OSError:             # a process that ended while it was read
            pass
    assert not left, f'processes of the run still alive: {left}'


# -- the speed through the water of your own log as a CSV -------------------------------------
def test_speed_through_water_writes_the_node_estimate_of_each_depth_to_a_csv(
        gf_array, tmp_path, ros_env, ros_workspace):
    """``python -m glider_bringup.speed_through_water`` (the README's command for your own
    logs) flies an imported dive through the node with the parameter file given: a row per
    depth on the data's own clock, speed and speed_std those of the core fed the same
    samples with the same parameters (one the node would reject is refused before it starts:
    test_speed_through_water_bad_input_gets_one_line_and_exit_2)."""
    import csv

    dive = one_dive(gf_array)[:, :150]
    src = tmp_path / 'dive.npy'
    np.save(src, dive)
    bag = import_bag([src], tmp_path)
    params = tmp_path / 'observer.yaml'
    params.write_text('/**/flight_observer:\n  ros__parameters:\n    depth_std: 0.07\n'
                      '    start_type_description_service: true\n'
                      '    use_sim_time: false\n')
    out = tmp_path / 'speed.csv'
    proc = subprocess.run([sys.executable, '-m', 'glider_bringup.speed_through_water',
                           str(bag), '--out', str(out), '--observer-params', str(params)],
                          env=ros_env, text=True, capture_output=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'Traceback' not in proc.stderr
    complaints = [line for line in proc.stderr.splitlines() if 'flight_observer' in line]
    assert not complaints, proc.stderr
    with open(out, newline='') as stream:
        rows = list(csv.reader(stream))
    assert rows[0] == ['time', 'speed', 'speed_std']
    got = np.array(rows[1:], dtype=float)
    assert got.shape == (dive.shape[1], 3)
    np.testing.assert_allclose(got[:, 0], dive[0], rtol=0, atol=6e-4)
    want = [obs.speed() for _, obs in fed_core(dive, depth_std=0.07)]
    np.testing.assert_allclose(got[:, 1:], np.array(want), rtol=0, atol=6e-6)
    assert got[-1, 1] > 0.2          # flying: the dive's speed, not the surface's rest


def _bad_speed_inputs(tmp, bag):
    (tmp / 'folder').mkdir()
    (tmp / 'not_a_bag.mcap').write_text('time,speed\n')
    (tmp / 'broken.yaml').write_text('a: [1\n')
    (tmp / 'list.yaml').write_text('- 1\n')
    (tmp / 'flat.yaml').write_text('depth_std: 0.05\n')
    (tmp / 'other.yaml').write_text('/**/observer:\n  ros__parameters:\n    x: 1\n')
    (tmp / 'unknown.yaml').write_text('/**/flight_observer:\n  ros__parameters:\n'
                                      '    vehicle: x.yaml\n')
    (tmp / 'wrong_type.yaml').write_text('/**/flight_observer:\n  ros__parameters:\n'
                                         '    depth_std: abc\n')
    (tmp / 'refused.yaml').write_text('/**/flight_observer:\n  ros__parameters:\n'
                                      '    depth_std: 0.07\n    accel_noise: -1.0\n')
    (tmp / 'no_vehicle.yaml').write_text('/**/flight_observer:\n  ros__parameters:\n'
                                         f'    vehicle_file: {tmp / "nope.yaml"}\n')
    out = str(tmp / 'speed.csv')
    return {
        'params of a wrong type': ([bag, '--out', out, '--observer-params',
                                    str(tmp / 'wrong_type.yaml')],
                                   "depth_std='abc': must be a number"),
        'params with a value it refuses': ([bag, '--out', out, '--observer-params',
                                            str(tmp / 'refused.yaml')],
                                           'accel_noise=-1.0: must be a number >= 0 '
                                           'whose square is finite'),
        'params with a missing vehicle': ([bag, '--out', out, '--observer-params',
                                           str(tmp / 'no_vehicle.yaml')],
                                          'vehicle_file: cannot read vehicle file'),
        'no bag': ([str(tmp / 'nope.mcap'), '--out', out], 'nope.mcap: no such file'),
        'a folder': ([str(tmp / 'folder'), '--out', out], 'a folder, not a bag'),
        'not a bag': ([str(tmp / 'not_a_bag.mcap'), '--out', out], 'no MCAP magic'),
        'other namespace': ([bag, '--out', out, '--ns', '/other'],
                            'no messages on /other/sensors/pitch'),
        'relative namespace': ([bag, '--out', out, '--ns', 'glider'], 'absolute namespace'),
        'no out': ([bag], '--out'),
        'no out folder': ([bag, '--out', str(tmp / 'none' / 'x.csv')], 'no folder'),
        'out a folder': ([bag, '--out', str(tmp / 'folder')], 'a folder (give the CSV'),
        'no params': ([bag, '--out', out, '--observer-params', str(tmp / 'p.yaml')],
                      'p.yaml: no such file'),
        'params not yaml': ([bag, '--out', out, '--observer-params', str(tmp / 'broken.yaml')],
                            'not valid YAML'),
        'params not a mapping': ([bag, '--out', out, '--observer-params',
                                  str(tmp / 'list.yaml')], 'not a ROS parameter file'),
        'params not a parameter file': ([bag, '--out', out, '--observer-params',
                                         str(tmp / 'flat.yaml')], 'not a ROS parameter file'),
        'params for another node': ([bag, '--out', out, '--observer-params',
                                     str(tmp / 'other.yaml')],
                                    'no parameters for /glider/flight_observer'),
        'params unknown to it': ([bag, '--out', out, '--observer-params',
                                  str(tmp / 'unknown.yaml')], 'has no parameter vehicle '),
        'log dir a file': ([bag, '--out', out, '--log-dir', bag], 'a file, not a folder'),
        'log dir in a file': ([bag, '--out', out, '--log-dir', bag + '/logs'],
                              'Not a directory'),
    }


def test_speed_through_water_bad_input_gets_one_line_and_exit_2(gf_array, tmp_path, capsys):
    """Every bad command line or input file is refused before a node starts: one line
    naming it, exit 2, no CSV."""
    from glider_bringup import speed_through_water
    src = tmp_path / 'dive.npy'
    np.save(src, one_dive(gf_array)[:, :20])
    bag = str(import_bag([src], tmp_path))
    capsys.readouterr()
    for name, (argv, words) in _bad_speed_inputs(tmp_path, bag).items():
        assert speed_through_water.main(argv) == 2, name
        err = capsys.readouterr().err
        assert err.count('\n') == 1 and err.startswith('speed_through_water: '), (name, err)
        assert words in err, (name, err)
        assert not (tmp_path / 'speed.csv').exists(), name
