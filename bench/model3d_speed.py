"""Benchmark: speed of the 3-D model's RK4 (glider_dynamics.model3d) at the simulator's 0.02 s
substep, in process CPU time.

The runs: each vehicle on a steady spiral, integrated in 0.1 s control periods of five 0.02 s
steps (``GliderModel3D.integrate``), as a simulator would with commands held over a period.
The key configuration is the Slocum (rudder at 12 deg, moving mass held by the mass servo at
its setting): the one the heading controller of the navigation issue flies. Seawing (hull
offset and added-mass cross term: the general 6 x 6 mass matrix) has its roll mass at -45
deg held by the servo; ROGUE flies in the force form (the planar restriction's inputs, no
servo; restarted at its glide every period, since a free moving mass drifts off an open-loop
glide). The planar model (``GliderModel.integrate``, ROGUE on its -30 deg glide) runs
interleaved with them, for the ratio of the step costs.

Measured: the process CPU time (``time.process_time``) of the integration calls only, best
of the repeats, the vehicles interleaved run by run. CPU time, not wall time, because the
machine is shared: wall time counts the time other processes hold the core, CPU time does
not (it still grows somewhat with contention for the core's caches, so the best of the runs
is kept). The wall times are in the details. Each vehicle gets ``<vehicle>`` keys of steps
per CPU second and the real-time factor (simulated seconds per CPU second); the target is
500x real time for every vehicle.
"""

import math
import time

from bench.benchlib import fmt, median, spread

SIZES = {'full': (3600.0, 3), 'quick': (300.0, 3), 'smoke': (20.0, 1)}
TARGET_RTF = 500.0
VEHICLES = ('slocum', 'seawing', 'rogue')
PERIOD = 0.1
SUBSTEP = 0.02


def _cases():
    from glider_dynamics import GliderModel3D, paper_glides, rogue, shipped_vehicle
    from glider_dynamics.spiral import steady_spiral, straight_glide3d
    cases = {}
    slocum = GliderModel3D(shipped_vehicle('slocum'))
    eq = steady_spiral(slocum, 0.01, 1.2, rudder=math.radians(12.0))
    cases['slocum'] = (slocum, eq.state(), [0.0, 0.0, 0.0, 0.0, eq.rudder], slocum.servo(0.01),
                       'Slocum, rudder 12 deg, mass servo')
    seawing = GliderModel3D(shipped_vehicle('seawing'))
    eq = steady_spiral(seawing, 0.4216, 0.8, roll_angle=math.radians(-45.0))
    cases['seawing'] = (seawing, eq.state(), [0.0] * 5, seawing.servo(0.4216, eq.roll_angle),
                        'Seawing, roll mass -45 deg, general mass matrix, mass servo')
    rog = GliderModel3D(rogue(), form='paper')
    glide = paper_glides(rogue())[-30]
    eq = straight_glide3d(rog, glide.rp1, glide.mb)
    cases['rogue'] = (rog, eq.state(), [0.0] * 5, None,
                      'ROGUE, force form, no servo (restarted each period)')
    return cases


def _fly_planar(periods):
    from glider_dynamics import GliderModel, paper_glides, rogue
    model = GliderModel(rogue())
    s = paper_glides(rogue())[-30].state()
    cpu, wall = time.process_time, time.perf_counter
    c0, w0 = cpu(), wall()
    for _ in range(periods):
        s = model.integrate(s, (0.0, 0.0, 0.0), PERIOD, SUBSTEP)
    return cpu() - c0, wall() - w0


def _fly(model, s0, u, servo, periods):
    """CPU and wall time [s] of ``periods`` 0.1 s periods, and the final state."""
    s = s0
    cpu, wall = time.process_time, time.perf_counter
    restart = servo is None
    c0, w0 = cpu(), wall()
    for _ in range(periods):
        s = model.integrate(s0 if restart else s, u, PERIOD, SUBSTEP, servo)
    return cpu() - c0, wall() - w0, s


def run(mode):
    duration, repeats = SIZES[mode]
    periods = int(round(duration / PERIOD))
    steps = periods * int(round(PERIOD / SUBSTEP))
    cases = _cases()
    cpus = {name: [] for name in cases}
    walls = {name: [] for name in cases}
    planar_cpu, planar_wall = [], []
    for _ in range(repeats):
        c, w = _fly_planar(periods)
        planar_cpu.append(c)
        planar_wall.append(w)
        for name, (model, s0, u, servo, _) in cases.items():
            c, w, s = _fly(model, s0, u, servo, periods)
            cpus[name].append(c)
            walls[name].append(w)
            # The spiral is steady: the body state must not have moved (a wrong integration
            # would not be timed as a fast one).
            drift = max(abs(a - b) for a, b in zip(s[7:19], s0[7:19]))
            if drift > 1e-8:
                raise RuntimeError(f'model3d {name}: the steady spiral drifted by {drift:.2e}')
    results = {}
    for name in cases:
        cpu = min(cpus[name])
        results[name] = {'cpu_s': cpu, 'cpu_s_all': cpus[name], 'wall_s': median(walls[name]),
                         'wall_s_range': spread(walls[name]), 'steps_per_s': steps / cpu,
                         'rtf': duration / cpu, 'wall_rtf': duration / median(walls[name]),
                         'runs': len(cpus[name])}
    keys = {'model3d_steps_per_s': results['slocum']['steps_per_s'],
            'model3d_rtf': results['slocum']['rtf']}
    for name in VEHICLES[1:]:
        keys[f'model3d_steps_per_s_{name}'] = results[name]['steps_per_s']
        keys[f'model3d_rtf_{name}'] = results[name]['rtf']
    rows = []
    for name in VEHICLES:
        r = results[name]
        met = 'met' if r['rtf'] >= TARGET_RTF else 'MISSED'
        rows.append((f'model3d: {name}, RK4 steps per CPU second', fmt(r['steps_per_s']),
                     f'{SUBSTEP} s substep, {cases[name][4]}'))
        rows.append((f'model3d: {name}, real-time factor (CPU)', fmt(r['rtf']),
                     f'target >= {TARGET_RTF:g}: {met}; wall clock {fmt(r["wall_rtf"])}x'))
    planar = min(planar_cpu)
    ratio = results['slocum']['cpu_s'] / planar
    rows.append(('model3d: step cost / planar model', fmt(ratio),
                 f'CPU, Slocum; planar model {fmt(duration / planar)}x real time here'))
    notes = [f'model3d: {duration:g} s of a steady spiral per vehicle in {PERIOD} s periods, '
             f'best CPU time of {repeats} runs; Slocum {fmt(results["slocum"]["cpu_s"])} s.']
    return {'keys': keys, 'rows': rows,
            'details': {'duration_s': duration, 'periods': periods, 'repeats': repeats,
                        'clock': 'process CPU time, best of the runs',
                        'vehicles': results, 'planar_cpu_s': planar,
                        'planar_wall_s': median(planar_wall), 'cost_vs_planar': ratio},
            'notes': notes}
