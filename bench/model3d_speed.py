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

Both backends of the generated kernel run (glider_dynamics.kernel3d: ``kernel='c'``, the C
translation compiled into a shared library, and ``kernel='python'``, the Python source it is
translated from; the same results to the bit), interleaved run by run: the keys are the C
kernel's (what ``GliderModel3D`` runs by default), the ``..._python`` keys the Python
kernel's, and the details say which backend each flight ran. The C libraries' compilation
time (into a temporary cache) and the time to load one from the cache are measured first.

Measured: the process CPU time (``time.process_time``) of the integration calls only, best
of the repeats, the vehicles interleaved run by run. CPU time, not wall time, because the
machine is shared: wall time counts the time other processes hold the core, CPU time does
not (it still grows somewhat with contention for the core's caches, so the best of the runs
is kept). The wall times are in the details. Each vehicle gets ``<vehicle>`` keys of steps
per CPU second and the real-time factor (simulated seconds per CPU second); the target is
500x real time for every vehicle.
"""

import math
import os
import tempfile
import time

from bench.benchlib import fmt, median, spread

SIZES = {'full': (3600.0, 3), 'quick': (300.0, 3), 'smoke': (20.0, 1)}
TARGET_RTF = 500.0
VEHICLES = ('slocum', 'seawing', 'rogue')
PERIOD = 0.1
SUBSTEP = 0.02


KERNELS = ('c', 'python')


def _cases(kernel=None):
    """The flights: {vehicle: (model with the ``kernel`` backend, s0, u, servo, what)}. The
    spirals are solved on a Python-kernel model (the same bits; no C right-hand side to
    build for the solver)."""
    from glider_dynamics import GliderModel3D, paper_glides, rogue, shipped_vehicle
    from glider_dynamics.spiral import steady_spiral, straight_glide3d
    cases = {}
    vehicle = shipped_vehicle('slocum')
    slocum = GliderModel3D(vehicle, kernel=kernel)
    eq = steady_spiral(GliderModel3D(vehicle, kernel='python'), 0.01, 1.2,
                       rudder=math.radians(12.0))
    cases['slocum'] = (slocum, eq.state(), [0.0, 0.0, 0.0, 0.0, eq.rudder], slocum.servo(0.01),
                       'Slocum, rudder 12 deg, mass servo')
    vehicle = shipped_vehicle('seawing')
    seawing = GliderModel3D(vehicle, kernel=kernel)
    eq = steady_spiral(GliderModel3D(vehicle, kernel='python'), 0.4216, 0.8,
                       roll_angle=math.radians(-45.0))
    cases['seawing'] = (seawing, eq.state(), [0.0] * 5, seawing.servo(0.4216, eq.roll_angle),
                        'Seawing, roll mass -45 deg, general mass matrix, mass servo')
    rog = GliderModel3D(rogue(), form='paper', kernel=kernel)
    glide = paper_glides(rogue())[-30]
    eq = straight_glide3d(GliderModel3D(rogue(), form='paper', kernel='python'), glide.rp1,
                          glide.mb)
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


def _build_times(cases):
    """Compilation [s] of each case's C library into an empty temporary cache, then the load
    of the cached library as a new process does it (key, digest check, dlopen) [s]."""
    from glider_dynamics import kernel3d_c
    from glider_dynamics.model3d import GliderModel3D
    out = {}
    saved_env, saved = os.environ.get('GLIDER_KERNEL_CACHE'), dict(kernel3d_c._loaded)
    with tempfile.TemporaryDirectory(prefix='glider-kernel-') as tmp:
        os.environ['GLIDER_KERNEL_CACHE'] = tmp
        try:
            for name, (model, s0, u, servo, _) in cases.items():
                times = []
                gcc = kernel3d_c.STATS['compile_s']
                for _ in range(2):                       # compile, then load from the cache
                    kernel3d_c._loaded.clear()
                    fresh = GliderModel3D(model.vehicle, form=model.form, kernel='c')
                    t0 = time.perf_counter()
                    fresh.integrate(s0, u, PERIOD, SUBSTEP, servo)
                    times.append(time.perf_counter() - t0)
                out[name] = {'compile_s': times[0], 'cached_load_s': times[1],
                             'compiler_s': kernel3d_c.STATS['compile_s'] - gcc,
                             'kernel': sorted(set(fresh._kernel.backends().values()))}
        finally:
            if saved_env is None:
                os.environ.pop('GLIDER_KERNEL_CACHE', None)
            else:
                os.environ['GLIDER_KERNEL_CACHE'] = saved_env
            kernel3d_c._loaded.clear()
            kernel3d_c._loaded.update(saved)
    return out


def run(mode):
    duration, repeats = SIZES[mode]
    periods = int(round(duration / PERIOD))
    steps = periods * int(round(PERIOD / SUBSTEP))
    by_kernel = {k: _cases(k) for k in KERNELS}
    # (not at smoke size: three compilations would add seconds to the test suite's smoke run)
    builds = _build_times(by_kernel['c']) if mode != 'smoke' else {}
    runs = [(name, k) for name in VEHICLES for k in KERNELS]
    for name, k in runs:            # warm-up: each variant generated (and the C one loaded)
        model, s0, u, servo, _ = by_kernel[k][name]
        _fly(model, s0, u, servo, 1)
    cpus = {r: [] for r in runs}
    walls = {r: [] for r in runs}
    planar_cpu, planar_wall = [], []
    for _ in range(repeats):
        c, w = _fly_planar(periods)
        planar_cpu.append(c)
        planar_wall.append(w)
        for name, k in runs:
            model, s0, u, servo, _ = by_kernel[k][name]
            c, w, s = _fly(model, s0, u, servo, periods)
            cpus[(name, k)].append(c)
            walls[(name, k)].append(w)
            # The spiral is steady: the body state must not have moved (a wrong integration
            # would not be timed as a fast one).
            drift = max(abs(a - b) for a, b in zip(s[7:19], s0[7:19]))
            if drift > 1e-8:
                raise RuntimeError(f'model3d {name} ({k}): the steady spiral drifted by '
                                   f'{drift:.2e}')
    results = {k: {} for k in KERNELS}
    for name, k in runs:
        cpu = min(cpus[(name, k)])
        wall = walls[(name, k)]
        ran = sorted(set(by_kernel[k][name][0]._kernel.backends().values()))
        results[k][name] = {'cpu_s': cpu, 'cpu_s_all': cpus[(name, k)],
                            'wall_s': median(wall), 'wall_s_range': spread(wall),
                            'steps_per_s': steps / cpu, 'rtf': duration / cpu,
                            'wall_rtf': duration / median(wall), 'runs': len(wall),
                            'kernel': '+'.join(ran)}
    keys = {}
    for k in KERNELS:
        tail = '' if k == 'c' else '_python'
        keys[f'model3d_steps_per_s{tail}'] = results[k]['slocum']['steps_per_s']
        keys[f'model3d_rtf{tail}'] = results[k]['slocum']['rtf']
        for name in VEHICLES[1:]:
            keys[f'model3d_steps_per_s_{name}{tail}'] = results[k][name]['steps_per_s']
            keys[f'model3d_rtf_{name}{tail}'] = results[k][name]['rtf']
    rows = []
    for name in VEHICLES:
        r, p = results['c'][name], results['python'][name]
        met = 'met' if r['rtf'] >= TARGET_RTF else 'MISSED'
        rows.append((f'model3d: {name}, RK4 steps per CPU second', fmt(r['steps_per_s']),
                     f'{SUBSTEP} s substep, {by_kernel["c"][name][4]}; {r["kernel"]} kernel; '
                     f'{p["kernel"]} kernel {fmt(p["steps_per_s"])}'))
        rows.append((f'model3d: {name}, real-time factor (CPU)', fmt(r['rtf']),
                     f'target >= {TARGET_RTF:g}: {met}; {r["kernel"]} kernel, wall clock '
                     f'{fmt(r["wall_rtf"])}x; {p["kernel"]} kernel {fmt(p["rtf"])}x '
                     f'(x{r["rtf"] / p["rtf"]:.1f})'))
    for name in builds:
        b = builds[name]
        rows.append((f'model3d: {name}, C kernel build (s)', f'{b["compile_s"]:.2f}',
                     f'wall: translate, compile into an empty cache (the compiler '
                     f'{b["compiler_s"]:.2f} s), load, 1st period; from the cache (a new '
                     f'process) {1e3 * b["cached_load_s"]:.1f} ms'))
    planar = min(planar_cpu)
    ratio = results['c']['slocum']['cpu_s'] / planar
    rows.append(('model3d: step cost / planar model', fmt(ratio),
                 f'CPU, Slocum, C kernel; planar model {fmt(duration / planar)}x real time '
                 f'here'))
    notes = [f'model3d: {duration:g} s of a steady spiral per vehicle in {PERIOD} s periods, '
             f'best CPU time of {repeats} runs, C and Python kernels interleaved; Slocum '
             f'{fmt(results["c"]["slocum"]["cpu_s"])} s (C), '
             f'{fmt(results["python"]["slocum"]["cpu_s"])} s (Python).']
    return {'keys': keys, 'rows': rows,
            'details': {'duration_s': duration, 'periods': periods, 'repeats': repeats,
                        'clock': 'process CPU time, best of the runs',
                        'vehicles': results['c'], 'vehicles_python': results['python'],
                        'kernel': {n: results['c'][n]['kernel'] for n in VEHICLES},
                        'build': builds, 'planar_cpu_s': planar,
                        'planar_wall_s': median(planar_wall), 'cost_vs_planar': ratio},
            'notes': notes}
