"""Real flight data: speed through the water against a DVL, held out (docs/real_gliders.md).

The gliderflight data set (a Baltic Slocum, 4.1 h at 1 Hz, DVL on the dives below 12 m) is
split by time; everything is calibrated on the first half from the depth rate only, and
the keys are the RMS against the DVL on the second half:

- ``real_speed_rms_observer_mps``: the flight observer node (glider_estimator
  flight_observer) replayed through the imported bag in lockstep;
- ``real_speed_rms_gliderflight_steady_mps`` and ``real_speed_rms_gliderflight_dynamic_mps``:
  gliderflight 1.2.1's models calibrated the same way in the same run (Cd0 and mg, mask
  10-35 dbar, ah 3.8, Cd1 10.5, rho0 1004; dynamic k1 0.2, k2 0.98, dt 1).

Full and quick run ``python -m glider_bringup.real_flight`` (what scripts/real_flight.sh
runs: the whole record, both dbdreader flights); ``quick`` reuses a cached gliderflight
dynamic calibration (it takes 5-30 minutes on 2 cores) when one of the same data and
settings exists. ``smoke`` checks the machinery on the
first 40 minutes, in process: the observer core against gliderflight's models at their
reference parameters (no calibration), so its numbers are not the benchmark's.
"""

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

KEYS = ('real_speed_rms_observer_mps', 'real_speed_rms_gliderflight_steady_mps',
        'real_speed_rms_gliderflight_dynamic_mps')
NS = 1_000_000_000


def _smoke():
    import gliderflight

    from glider_bag import datasets
    from glider_dynamics import slocum_shallow
    from glider_estimator.flight import FlightObserverConfig
    t, P, pitch, vb, rho, dvl = np.load(datasets.gliderflight_data())
    keep = t - t[0] < 2400.0
    t, P, pitch, vb, rho, dvl = (a[keep] for a in (t, P, pitch, vb, rho, dvl))
    second = t >= t[0] + 0.5 * (t[-1] - t[0])
    obs = FlightObserverConfig.from_parameters({}, strict=True, vehicle=slocum_shallow()).build()
    z = P * 1e5 / (rho.mean() * 9.81)
    speed = np.zeros(len(t))
    for k in range(len(t)):
        s = int(round(t[k] * NS))
        obs.set_pitch(s, pitch[k])
        obs.set_buoyancy_change(s, vb[k] * 1e-6)
        obs.set_density(s, rho[k])
        obs.update_depth(s, z[k], 1e-4)
        speed[k] = obs.speed()[0]
    data = dict(time=t, pressure=P, pitch=pitch, buoyancy_change=vb, density=rho)
    models = {'steady': gliderflight.SteadyStateGliderModel(rho0=1004),
              'dynamic': gliderflight.DynamicGliderModel(rho0=1004, k1=0.2, k2=0.98, dt=1,
                                                         max_CPUs=1)}
    U = {}
    for name, model in models.items():
        model.define(ah=3.8, Cd1=10.5, Cd0=0.15, mg=70.0, Vg=70 / 1004)
        model.solve({k: v.copy() for k, v in data.items()})
        U[name] = np.asarray(model.U, dtype=float)
    ok = second & np.isfinite(dvl)

    def rms(x):
        return float(np.sqrt(np.mean((x[ok] - dvl[ok]) ** 2)))
    keys = dict(zip(KEYS, (rms(speed), rms(U['steady']), rms(U['dynamic']))))
    rows = [(f'real: {k[len("real_speed_rms_"):-4]} (smoke, 40 min)',
             f'{100 * v:.2f} cm/s', 'not calibrated: machinery check only')
            for k, v in keys.items()]
    return {'keys': keys, 'rows': rows, 'notes': [], 'details': {'samples': int(ok.sum())}}


def run(mode):
    if mode == 'smoke':
        return _smoke()
    out = Path(tempfile.mkdtemp(prefix='bench_real_flight_'))
    cmd = [sys.executable, '-m', 'glider_bringup.real_flight', '--out', str(out)]
    if mode == 'quick':
        cmd.append('--quick')
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError('glider_bringup.real_flight failed: '
                           + (proc.stdout + proc.stderr)[-1500:])
    summary = json.loads((out / 'summary.json').read_text())
    keys = {k: summary['keys'][k] for k in KEYS}
    o = summary['observer']
    rows = []
    for label, name in (('observer', 'observer'), ('gliderflight steady', 'gliderflight_steady'),
                        ('gliderflight dynamic', 'gliderflight_dynamic')):
        s = summary[name]
        rows.append((f'real: speed RMS vs DVL, {label} (held-out half)',
                     f'{100 * s["second_half"]["rms_mps"]:.2f} cm/s',
                     f'first half {100 * s["first_half"]["rms_mps"]:.2f} cm/s; '
                     f'n = {s["second_half"]["n"]}'))
    rows.append(('real: DVL within +-2 sigma of the observer',
                 f'{100 * o["whole"]["within_2sigma"]:.1f} %',
                 f'second half {100 * o["second_half"]["within_2sigma"]:.1f} %, first half '
                 f'{100 * o["first_half"]["within_2sigma"]:.1f} %'))
    notes = [f'real: gliderflight (Baltic): depth NIS {summary["observer_nis_mean"]:.2f} with '
             'the noise levels derived from the calibration half (never fitted to the NIS)']
    for name, s in summary['dbdreader'].items():
        lo, hi = s['nis_band_95']
        notes.append(f'real: {name}: depth NIS {s["nis_mean"]:.2f} (95 % band {lo:.2f}-'
                     f'{hi:.2f}); vertical speed - depth rate RMS '
                     f'{100 * s["vertical_speed_vs_depth_rate"]["rms_mps"]:.1f} cm/s')
    if summary.get('gliderflight_dynamic_cached'):
        notes.append('real: gliderflight dynamic calibration reused from the cache (--quick)')
    return {'keys': keys, 'rows': rows, 'notes': notes, 'details': summary,
            'output_dir': str(out)}
