"""Benchmark 6: fast time, the demo's flights in one process without DDS.

``glider_sim.fast_time.fly`` on the configs of the demo (built once, as a campaign does),
the way a Monte Carlo campaign calls it: no file I/O. Measured:

* ``fast_time_rtf``: the section IV experiment (120 s; the linear observer), simulated time
  over the wall time of the flight loop, median of repeated runs (and, in the table and
  the details, over the loop's CPU time: on a shared machine the wall time includes the
  waits for a core);
* ``fast_time_rtf_sawtooth``: the 3-yo sawtooth (about 1270 s; the extended observer,
  integral action, the mission), the same way;
* the load: the RK4 kernel alone (``GliderModel.integrate`` over 0.1 s in 0.02 s substeps,
  as the model benchmark times it), measured just before each flight; its speed against
  :data:`IDLE_KERNEL_STEPS_PER_S` scales each figure to an idle-core equivalent, given
  beside the raw one (the raw one is the key);
* the same section IV flight with the outputs written (trajectory.csv and summary.json, as
  ``python -m glider_sim fly --out``), and the set-up cost of a flight (configs from the
  parameter files, and the cores built from them);
* what bounds it: a cProfile of one flight of each, the share of the loop's time in each
  part (the observer's prediction, split into its matrix exponential, the RK4 of the
  estimate and its Jacobian for the extended observer, the joint update of a stamp's
  measurements, the plant's RK4, the sensors, the controller), and the functions with the
  most own time.
"""

import cProfile
import io
import os
import pstats
import tempfile
import time

from bench.benchlib import fmt, median, spread

SIZES = {'full': {'section4': (120.0, 7), 'sawtooth': (3000.0, 3)},
         'quick': {'section4': (120.0, 5), 'sawtooth': (3000.0, 1)},
         'smoke': {'section4': (10.0, 1), 'sawtooth': (20.0, 1)}}
#: The RK4 kernel's speed on an idle core of this machine [substeps/s]: model_steps_per_s
#: of the model benchmark in bench/results/latest.json of the cores merge (190,988), with
#: the kernel before its stages were inlined (about 8 % slower), so the idle-equivalent
#: figures err low.
IDLE_KERNEL_STEPS_PER_S = 191_000.0
EST, SIM, CTL, DYN = ('glider_estimator/core.py', 'glider_sim/core.py',
                      'glider_control/core.py', 'glider_dynamics/model.py')


def _kernel_steps_per_s(calls=300):
    """Substeps per second of GliderModel.integrate(s, u, 0.1, 0.02) now (median of 3)."""
    import numpy as np

    from glider_dynamics import GliderModel, paper_glides, rogue
    vehicle = rogue()
    model = GliderModel(vehicle)
    s, u = paper_glides(vehicle)[-30].state(), np.zeros(3)
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(calls):
            model.integrate(s, u, 0.1, 0.02)
        walls.append(time.perf_counter() - t0)
    return 5 * calls / median(walls)


def _profile(fly, flight, duration):
    profile = cProfile.Profile()
    profile.enable()
    fly(flight, duration=duration)
    profile.disable()
    stats = pstats.Stats(profile).stats
    total = max(v[3] for k, v in stats.items() if k[2] == 'fly')

    def cum(path, *names):
        return sum(v[3] for (file, _, name), v in stats.items()
                   if file.endswith(path) and name in names)

    def under(path, name, caller_path, caller):
        """Cumulative time of path:name when called from caller_path:caller."""
        return sum(cv[3] for (file, _, fn), v in stats.items()
                   if file.endswith(path) and fn == name
                   for (cfile, _, cname), cv in v[4].items()
                   if cfile.endswith(caller_path) and cname == caller)

    predict, fusion = cum(EST, '_predict'), cum(EST, '_settle')
    expm = under(EST, 'van_loan', EST, '_predict')
    rk4 = under(DYN, '_rk4', EST, '_predict')
    jacobian = under(DYN, 'jacobian', EST, '_predict')
    parts = {
        'observer prediction: matrix exponential (van_loan)': expm,
        'observer prediction: RK4 of the estimate': rk4,
        'observer prediction: Jacobian': jacobian,
        'observer prediction: covariance, the rest': predict - expm - rk4 - jacobian,
        'observer: joint update of a stamp': fusion,
        'observer: checks, batching, inputs':
            cum(EST, 'update', 'x', 'P', 'velocity', 'set_input', 'reset_x') - predict - fusion,
        'plant: RK4 and limits (advance)': cum(SIM, 'advance'),
        'sensors (sample)': cum(SIM, 'sample', 'measure'),
        'controller (command)': cum(CTL, 'command'),
    }
    shares = {part: t / total for part, t in parts.items() if t > 0.0}
    shares['the loop itself and the rest'] = 1.0 - sum(shares.values())
    text = io.StringIO()
    pstats.Stats(profile, stream=text).sort_stats('tottime').print_stats(12)
    top = [line.strip() for line in text.getvalue().splitlines()
           if line.strip() and line.strip()[0].isdigit()][:12]
    return shares, top


def _bound(shares):
    """The table's bound: the observer's share and the three largest parts."""
    observer = sum(s for p, s in shares.items() if p.startswith('observer'))
    top = sorted(((s, p.split(' (')[0]) for p, s in shares.items()), reverse=True)[:3]
    return f'observer {observer:.0%}', '; '.join(f'{p} {s:.0%}' for s, p in top)


def run(mode):
    from glider_sim import fast_time
    sizes = SIZES[mode]
    keys, rows, details, notes = {}, [], {}, []
    t0 = time.perf_counter()
    flights = {name: fast_time.load_flight(name) for name in sizes}
    setup_s = (time.perf_counter() - t0) / len(flights)
    for name, (duration, repeats) in sizes.items():
        flight = flights[name]
        fast_time.fly(flight, duration=min(duration, 10.0))         # warm caches, imports
        runs, kernel, load = [], [], []
        for _ in range(repeats):
            kernel.append(_kernel_steps_per_s())
            load.append(os.getloadavg()[0])
            runs.append(fast_time.fly(flight, duration=duration))
        rtf = [r.real_time_factor for r in runs]
        cpu_rtf = [r.t[-1] / r.cpu_s for r in runs if r.cpu_s > 0]
        idle = [f * IDLE_KERNEL_STEPS_PER_S / k for f, k in zip(rtf, kernel)]
        key = 'fast_time_rtf' if name == 'section4' else 'fast_time_rtf_sawtooth'
        keys[key] = median(rtf)
        shares, top = _profile(fast_time.fly, flight, duration)
        lo, hi = spread(rtf)
        simulated = runs[0].t[-1]
        target = ' (target >= 1000: ' + ('met' if keys[key] >= 1000 else 'missed') + ')' \
            if name == 'section4' else ''
        rows.append((f'fast time {name}: real-time factor', fmt(keys[key]),
                     f'{simulated:.0f} s simulated, {len(runs)} runs, {fmt(lo)}-{fmt(hi)}'
                     f'{target}; load average {median(load):.1f}'))
        rows.append((f'fast time {name}: per CPU second', fmt(median(cpu_rtf)),
                     'simulated time over the CPU time of the loop'))
        rows.append((f'fast time {name}: idle-core equivalent', fmt(median(idle)),
                     f'the wall figure scaled by the RK4 kernel\'s speed now '
                     f'({fmt(median(kernel))} substeps/s) against idle '
                     f'({fmt(IDLE_KERNEL_STEPS_PER_S)})'))
        rows.append((f'fast time {name}: bound', *_bound(shares)))
        details[name] = {'rtf': rtf, 'cpu_rtf': cpu_rtf, 'idle_equivalent_rtf': idle,
                         'kernel_steps_per_s': kernel, 'load_average_1min': load,
                         'simulated_s': simulated, 'profile_shares': shares,
                         'profile_top_tottime': top, 'done': runs[0].done,
                         'lost': runs[0].lost}
    # The outputs (as the command line writes them) and the set-up of a flight.
    flight = flights['section4']
    duration = sizes['section4'][0]
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        run_out = fast_time.fly(flight, duration=duration, out_dir=out)
        with_files = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(3):
        flight.simulator.build(), flight.observer.build(), flight.controller.build()
    build_s = (time.perf_counter() - t0) / 3
    rows.append(('fast time section4 with outputs', fmt(run_out.t[-1] / with_files),
                 'real-time factor with trajectory.csv and summary.json written'))
    rows.append(('fast time set-up of a flight', f'{build_s * 1e3:.1f} ms',
                 f'the cores built from the configs; configs from the files '
                 f'{setup_s * 1e3:.0f} ms (once per campaign)'))
    details.update(with_outputs_rtf=run_out.t[-1] / with_files, build_s=build_s,
                   load_flight_s=setup_s)
    notes.append('fast time: glider_sim.fast_time.fly in one process, no DDS, no file I/O '
                 '(the campaign API); the same trajectories as the graph bit for bit '
                 '(tests/test_fast_time.py). Bound: the profile shares of the loop (cProfile '
                 'inflates the small calls). Per step of section IV: the plant\'s RK4 (five '
                 'substeps of Python float arithmetic), then the observer (one prediction '
                 'and one joint Kalman update of the stamp\'s five values, about 25 numpy '
                 'calls on 11 x 11 matrices, call overhead more than arithmetic), the '
                 'controller and the sensors; the sawtooth\'s extended observer adds a '
                 'Jacobian, a 25 x 25 matrix exponential (F, G and Qd at once) and its own '
                 'RK4 of the estimate at every prediction. The idle-core equivalent assumes '
                 'the whole loop slows down with load as the RK4 kernel does.')
    return {'keys': keys, 'rows': rows, 'details': details, 'notes': notes}
