"""Benchmark: speed of the 3-D model's RK4 (glider_dynamics.model3d) at the simulator's 0.02 s
substep.

The run the key measures: the Slocum (rudder, moving mass held by the mass servo at its
setting) flying a steady spiral with the rudder at 12 deg, integrated in 0.1 s control
periods of five 0.02 s steps (``GliderModel3D.integrate``), as a simulator would with
commands held over a period: the configuration the heading controller of the navigation
issue flies. The other rows, for comparison, are ROGUE in the force form (the planar
restriction's inputs, no servo; restarted at its glide every period, since a free moving
mass drifts off an open-loop glide) and Seawing (hull offset and added-mass cross term: the
general 6 x 6 mass matrix) with its roll mass held by the servo. The planar model
(``GliderModel.integrate``, ROGUE on its -30 deg glide) runs interleaved with them: the ratio
of the step costs does not depend on how loaded the machine is, the real-time factors do.

Timed: only the integration calls. Figures are medians over repeated runs, the vehicles
interleaved run by run.
"""

import math
import time

from bench.benchlib import fmt, median, spread

SIZES = {'full': (3600.0, 3), 'quick': (600.0, 3), 'smoke': (20.0, 1)}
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
    clock = time.perf_counter
    t0 = clock()
    for _ in range(periods):
        s = model.integrate(s, (0.0, 0.0, 0.0), PERIOD, SUBSTEP)
    return clock() - t0


def _fly(model, s0, u, servo, periods):
    s = s0
    clock = time.perf_counter
    restart = servo is None
    t0 = clock()
    for _ in range(periods):
        s = model.integrate(s0 if restart else s, u, PERIOD, SUBSTEP, servo)
    return clock() - t0, s


def run(mode):
    duration, repeats = SIZES[mode]
    periods = int(round(duration / PERIOD))
    steps = periods * int(round(PERIOD / SUBSTEP))
    cases = _cases()
    walls = {name: [] for name in cases}
    planar = []
    for _ in range(repeats):
        planar.append(_fly_planar(periods))
        for name, (model, s0, u, servo, _) in cases.items():
            wall, s = _fly(model, s0, u, servo, periods)
            walls[name].append(wall)
            # The spiral is steady: the body state must not have moved (a wrong integration
            # would not be timed as a fast one).
            drift = max(abs(a - b) for a, b in zip(s[7:19], s0[7:19]))
            if drift > 1e-8:
                raise RuntimeError(f'model3d {name}: the steady spiral drifted by {drift:.2e}')
    results = {}
    for name in cases:
        wall = median(walls[name])
        results[name] = {'wall_s': wall, 'wall_s_range': spread(walls[name]),
                         'steps_per_s': steps / wall, 'rtf': duration / wall,
                         'runs': len(walls[name])}
    key = results['slocum']
    keys = {'model3d_steps_per_s': key['steps_per_s'], 'model3d_rtf': key['rtf']}
    rows = [
        ('model3d: RK4 steps per second', fmt(keys['model3d_steps_per_s']),
         f'GliderModel3D.integrate, {SUBSTEP} s substep, {cases["slocum"][4]}'),
        ('model3d: real-time factor', fmt(keys['model3d_rtf']), 'target >= 500'),
    ]
    for name in ('rogue', 'seawing'):
        rows.append((f'model3d: real-time factor, {name}', fmt(results[name]['rtf']),
                     cases[name][4]))
    ratio = key['wall_s'] / median(planar)
    rows.append(('model3d: step cost / planar model', fmt(ratio),
                 f'interleaved; planar model {fmt(duration / median(planar))}x real time here'))
    notes = [f'model3d: {duration / 3600:g} h of a steady spiral per vehicle in '
             f'{PERIOD} s periods, median of {repeats} runs; Slocum {fmt(key["wall_s"])} s.']
    return {'keys': keys, 'rows': rows,
            'details': {'duration_s': duration, 'periods': periods, 'repeats': repeats,
                        'vehicles': results, 'planar_wall_s': median(planar),
                        'cost_vs_planar': ratio},
            'notes': notes}
