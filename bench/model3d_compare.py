"""Before and after: the 3-D model's RK4 of another checkout against this one's, in one process.

``python -m bench.model3d_compare --before /work/main/ros_ws/src/glider_dynamics/glider_dynamics``
loads that ``glider_dynamics`` package under another name, builds the configurations of
bench/model3d_speed.py with each package and times them alternately (process CPU time of
300 s simulated per vehicle, best of ``--repeats``): on a shared machine the two kernels then
see the same load, which separate runs do not (docs/model3d.md, Speed). Not part of
``bench.run``.
"""

import argparse
import importlib.util
import math
import pathlib
import sys
import time

from bench.model3d_speed import PERIOD, SUBSTEP


def _load(path, name='glider_dynamics_before'):
    path = pathlib.Path(path)
    spec = importlib.util.spec_from_file_location(name, path / '__init__.py',
                                                  submodule_search_locations=[str(path)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _cases(gd):
    """bench.model3d_speed's configurations built with the package ``gd``."""
    from importlib import import_module
    spiral = import_module(gd.__name__ + '.spiral')
    out = {}
    slocum = gd.GliderModel3D(gd.shipped_vehicle('slocum'))
    eq = spiral.steady_spiral(slocum, 0.01, 1.2, rudder=math.radians(12.0))
    out['slocum'] = (slocum, eq.state(), [0.0, 0.0, 0.0, 0.0, eq.rudder], slocum.servo(0.01))
    seawing = gd.GliderModel3D(gd.shipped_vehicle('seawing'))
    eq = spiral.steady_spiral(seawing, 0.4216, 0.8, roll_angle=math.radians(-45.0))
    out['seawing'] = (seawing, eq.state(), [0.0] * 5, seawing.servo(0.4216, eq.roll_angle))
    rog = gd.GliderModel3D(gd.rogue(), form='paper')
    glide = gd.paper_glides(gd.rogue())[-30]
    out['rogue'] = (rog, spiral.straight_glide3d(rog, glide.rp1, glide.mb).state(), [0.0] * 5,
                    None)
    return out


def _time(model, s0, u, servo, periods):
    s = s0
    c0 = time.process_time()
    for _ in range(periods):
        s = model.integrate(s0 if servo is None else s, u, PERIOD, SUBSTEP, servo)
    return time.process_time() - c0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--before', required=True, metavar='DIR',
                        help='the glider_dynamics package directory of the other checkout')
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--duration', type=float, default=300.0, help='simulated s per run')
    args = parser.parse_args(argv)
    if not (pathlib.Path(args.before) / 'model3d.py').is_file():
        print(f'model3d_compare: no glider_dynamics package in {args.before}', file=sys.stderr)
        return 2
    import glider_dynamics
    sets = {'before': _cases(_load(args.before)), 'after': _cases(glider_dynamics)}
    periods = int(round(args.duration / PERIOD))
    steps = periods * int(round(PERIOD / SUBSTEP))
    cpu = {}
    for _ in range(args.repeats):
        for name in sets['after']:
            for which in ('before', 'after'):
                cpu.setdefault((name, which), []).append(_time(*sets[which][name], periods))
    for name in sets['after']:
        b, a = min(cpu[(name, 'before')]), min(cpu[(name, 'after')])
        print(f'{name:8s} before {args.duration / b:5.0f}x ({steps / b:6.0f} steps/s)   '
              f'after {args.duration / a:5.0f}x ({steps / a:6.0f} steps/s)   '
              f'speed-up {b / a:.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
