"""Design-analysis CLI: ``python -m glider_dynamics {equilibrium,spiral,reproduce} ...``.

Errors print one line naming the problem and exit with code 2.
"""

import argparse
import json
import math
import os
import signal
import sys

import numpy as np

from .control import PAPER_Q, PAPER_R, design_lqr
from .equilibrium import steady_glide
from .exceptions import GliderError
from .linearization import (
    PAPER_STATE_NAMES, ctrb_rank, linearize, obsv_rank, output_matrix)
from .vehicle import load_vehicle

PROG = 'glider_dynamics'
#: The longest ``reproduce`` experiment [s]: its runs are kept in memory at 50 samples/s
#: (an hour is 180 000 steps; 1e9 s would not fit, 1e300 s not even as an array size).
MAX_REPRODUCE_DURATION = 3600.0


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit code 2."""

    def error(self, message):
        raise _UsageError(message)


class _UsageError(Exception):
    pass


def build_parser():
    parser = _Parser(prog=PROG, description=' '.join(__doc__.split('\n\n')[0].split()))
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', parser_class=_Parser)
    sub.required = True
    eq = sub.add_parser(
        'equilibrium', help='steady glide, stability, controllability, observability, LQR',
        description='Compute a steady glide path (33)-(47) and analyse its linearization (48).')
    eq.add_argument('--vehicle', metavar='FILE',
                    help='vehicle YAML file, or a shipped name (rogue, seawing, slocum; '
                         'default: ROGUE)')
    eq.add_argument('--glide-angle', metavar='DEG', type=float, required=True,
                    help='glide path angle xi_d [deg], negative downward (e.g. -30)')
    how = eq.add_mutually_exclusive_group(required=True)
    how.add_argument('--speed', metavar='V', type=float, help='glide speed V_d [m/s]')
    how.add_argument('--ballast', metavar='MB', type=float, help='ballast mass m_b [kg]')
    eq.add_argument('--rp3', metavar='M', type=float,
                    help="vertical moving-mass position [m] (default: the vehicle's "
                         'actuators.rp3_nominal)')
    eq.add_argument('--lqr', action='store_true',
                    help="design the LQR gain with the paper's Q and R")
    eq.add_argument('--period', metavar='T', type=float,
                    help='control period [s] for a discrete-time LQR design (needs --lqr)')
    eq.add_argument('--json', action='store_true', help='print JSON instead of text')
    sp = sub.add_parser(
        'spiral', help='steady spiral of the 3-D model for actuator settings, or the inverse',
        description='Steady spiral (helical glide) of the 3-D model: from the actuator '
                    'settings (--roll-mass-angle or --rudder, --rp1, --ballast), or the '
                    'settings for a turning radius and glide angle (--radius, --glide-angle, '
                    'and --ballast or --speed). Reports the spiral, its stability with the '
                    'actuators fixed and the controllability rank of its linearization.')
    sp.add_argument('--vehicle', metavar='FILE',
                    help='vehicle YAML file with a three_d section, or a shipped name '
                         '(rogue, seawing, slocum; default: ROGUE)')
    turn = sp.add_mutually_exclusive_group()
    turn.add_argument('--roll-mass-angle', metavar='DEG', type=float,
                      help='rotation of the moving mass about e1 [deg], positive to starboard')
    turn.add_argument('--rudder', metavar='DEG', type=float,
                      help='rudder angle [deg], positive turns to starboard')
    sp.add_argument('--rp1', metavar='M', type=float, help='moving-mass position along e1 [m]')
    sp.add_argument('--rp3', metavar='M', type=float,
                    help="moving-mass offset below e1 [m] (default: the vehicle's rp3_nominal)")
    sp.add_argument('--ballast', metavar='MB', type=float, help='ballast mass m_b [kg]')
    sp.add_argument('--radius', metavar='R', type=float,
                    help='inverse: the turning radius [m] to fly')
    sp.add_argument('--glide-angle', metavar='DEG', type=float,
                    help='inverse: the glide angle [deg], negative downward')
    sp.add_argument('--speed', metavar='V', type=float,
                    help='inverse: the speed [m/s] (instead of --ballast)')
    sp.add_argument('--turn', choices=('roll_mass', 'rudder'),
                    help="inverse: the turning actuator (default: the vehicle's first)")
    sp.add_argument('--direction', choices=('starboard', 'port'), default='starboard',
                    help='inverse: the turn direction (default starboard)')
    sp.add_argument('--form', choices=('exact', 'paper'), default='exact',
                    help="moment equation: 'exact' (default) or the printed (18)")
    sp.add_argument('--json', action='store_true', help='print JSON instead of text')
    rep = sub.add_parser(
        'reproduce', help="regenerate Table II, the section IV experiment and the spirals",
        description='Regenerate Table II and the section IV experiment (45 deg down, LQR '
                    'for 30 deg down switched on at 5 s), and the Seawing spirals of Zhang et '
                    'al. (2013), writing CSV files and PNG figures.')
    rep.add_argument('--vehicle', metavar='FILE',
                     help='vehicle YAML file, or a shipped name (rogue, seawing, slocum; '
                          'default: ROGUE)')
    rep.add_argument('--out', metavar='DIR', required=True, help='output folder')
    rep.add_argument('--duration', metavar='S', type=float, default=120.0,
                     help='simulated time [s] (default 120)')
    return parser


def analyse(vehicle, eq, lqr=False, period=None):
    """The analysis the ``equilibrium`` command prints, as a JSON-ready mapping."""
    A, B = linearize(vehicle, eq)
    nine = list(PAPER_STATE_NAMES[1:])
    A9 = A[1:, 1:]
    out = {
        'vehicle': vehicle.name,
        'xi_deg': math.degrees(eq.xi),
        'theta_deg': math.degrees(eq.theta),
        'alpha_deg': math.degrees(eq.alpha),
        'speed': eq.speed,
        'v1': eq.v1, 'v3': eq.v3, 'rp1': eq.rp1, 'rp3': eq.rp3,
        'pp1': eq.pp1, 'pp3': eq.pp3, 'mb': eq.mb, 'm0': eq.m0,
        'limit_violations': eq.limit_violations(vehicle),
        'state_names': list(PAPER_STATE_NAMES),
        'open_loop_eigenvalues': _complex_list(np.linalg.eigvals(A)),
        'ctrb_rank': ctrb_rank(A, B),
        'obsv_rank_rp1_rp3_mb': obsv_rank(A9, output_matrix(('rp1', 'rp3', 'mb'), nine)),
        'obsv_rank_theta_rp1_mb': obsv_rank(A9, output_matrix(('theta', 'rp1', 'mb'), nine)),
    }
    if lqr:
        K, _, E = design_lqr(vehicle, eq, PAPER_Q, PAPER_R, period)
        if period is not None:
            E = np.log(E.astype(complex)) / period     # report s-plane values either way
        out['lqr_period'] = period
        out['lqr_gain'] = K.tolist()
        out['closed_loop_eigenvalues'] = _complex_list(E)
    return out


def _complex_list(values):
    values = sorted(np.asarray(values, dtype=complex), key=lambda c: (c.real, c.imag))
    return [[float(c.real), float(c.imag)] for c in values]


def _fmt_eigs(pairs):
    return ', '.join(f'{re:.4g}' + (f'{im:+.4g}j' if abs(im) > 1e-12 else '')
                     for re, im in pairs)


def format_text(res):
    """Human-readable report of :func:`analyse`."""
    lines = [
        f"Steady glide of {res['vehicle']} at xi = {res['xi_deg']:.2f} deg",
        f"  theta  {res['theta_deg']:9.3f} deg      alpha {res['alpha_deg']:9.3f} deg",
        f"  V      {res['speed']:9.4f} m/s      m_b   {res['mb']:9.4f} kg"
        f"   m_0 {res['m0']:.4f} kg",
        f"  v1     {res['v1']:9.4f} m/s      v3    {res['v3']:9.4f} m/s",
        f"  r_p1   {res['rp1'] * 100:9.3f} cm       r_p3  {res['rp3'] * 100:9.3f} cm",
        f"  P_p1   {res['pp1']:9.4f} kg m/s   P_p3  {res['pp3']:9.4f} kg m/s",
    ]
    if res['limit_violations']:
        lines.append('  outside the actuator limits: ' + '; '.join(res['limit_violations']))
    n = len(res['state_names'])
    lines += [
        'Open-loop eigenvalues [1/s]: ' + _fmt_eigs(res['open_loop_eigenvalues']),
        f"Controllability rank: {res['ctrb_rank']} of {n}",
        f"Observability rank of the 9-state model from (r_p1, r_p3, m_b): "
        f"{res['obsv_rank_rp1_rp3_mb']} of 9",
        f"Observability rank of the 9-state model from (theta, r_p1, m_b): "
        f"{res['obsv_rank_theta_rp1_mb']} of 9",
    ]
    if 'lqr_gain' in res:
        kind = ('continuous-time' if res['lqr_period'] is None
                else f"discrete-time, period {res['lqr_period']} s")
        lines.append(f"LQR gain K for u = -K dx ({kind}; paper's Q, R), "
                     'columns ' + ', '.join(res['state_names']) + ':')
        for name, row in zip(('u1', 'u3', 'u4'), res['lqr_gain']):
            lines.append(f'  {name}: ' + ' '.join(f'{k:9.4f}' for k in row))
        lines.append('Closed-loop eigenvalues [1/s]: '
                     + _fmt_eigs(res['closed_loop_eigenvalues']))
    return '\n'.join(lines)


def _fail(message):
    print(f'{PROG}: error: {message}', file=sys.stderr)
    return 2


def main(argv=None):
    """Entry point; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        return _fail(str(exc))
    try:
        # numpy's RuntimeWarnings of such values would be more lines than the one error
        with np.errstate(all='ignore'):
            if args.command == 'spiral':
                code = _spiral(args)
            elif args.command == 'equilibrium':
                code = _equilibrium(args, _vehicle(args.vehicle))
            else:
                code = _reproduce(args, _vehicle(args.vehicle))
            sys.stdout.flush()          # a closed pipe is found here, not at the exit
            return code
    except GliderError as exc:
        return _fail(str(exc))
    except BrokenPipeError:
        # The reader of the output is gone (``... | head``): what is left goes to /dev/null
        # (Python's advice), and the exit status is a shell tool's ended by SIGPIPE.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except OSError as exc:
        return _fail(f'{exc.filename or ""}: {exc.strerror}')
    except (ArithmeticError, np.linalg.LinAlgError) as exc:
        # A number so far out of the vehicle's range (a speed of 1e200 m/s, an r_p3 of
        # 1e300 m) that the model's arithmetic overflows: the values, not the model.
        return _fail(f'{args.command}: the model cannot be evaluated for these values '
                     f'({type(exc).__name__}): one of them is far out of range')


def _equilibrium(args, vehicle):
    if args.period is not None and not args.lqr:
        return _fail('--period needs --lqr')
    if args.period is not None and not (math.isfinite(args.period) and args.period > 0.0):
        return _fail(f'--period must be > 0 s and finite (got {args.period})')
    eq = steady_glide(vehicle, math.radians(args.glide_angle), speed=args.speed,
                      ballast=args.ballast, rp3=args.rp3)
    res = analyse(vehicle, eq, args.lqr, args.period)
    print(json.dumps(res, indent=2) if args.json else format_text(res))
    return 0


def _reproduce(args, vehicle):
    from . import paper, zhang2013
    if not (math.isfinite(args.duration) and 5.0 < args.duration <= MAX_REPRODUCE_DURATION):
        return _fail(f'--duration must be more than 5 s and at most '
                     f'{MAX_REPRODUCE_DURATION:g} s (got {args.duration})')
    for path in paper.write_outputs(vehicle, args.out, duration=args.duration):
        print(path)
    for path in zhang2013.write_outputs(args.out):
        print(path)
    return 0


def _vehicle(name):
    """The vehicle of ``--vehicle``: a file, or a shipped vehicle's name (a file of that
    name wins); None: ROGUE."""
    if not name:
        return load_vehicle(None)
    from .vehicle import SHIPPED_VEHICLES, shipped_vehicle
    if name in SHIPPED_VEHICLES and not os.path.exists(name):
        return shipped_vehicle(name)
    return load_vehicle(name)


def _spiral(args):
    from .model3d import GliderModel3D
    from .spiral import spiral_for, steady_spiral
    inverse = args.radius is not None or args.glide_angle is not None
    if inverse:
        if args.radius is None or args.glide_angle is None:
            return _fail('the inverse needs both --radius and --glide-angle')
        for flag, value in (('--rp1', args.rp1), ('--roll-mass-angle', args.roll_mass_angle),
                            ('--rudder', args.rudder)):
            if value is not None:
                return _fail(f'{flag} is a setting: give it without --radius/--glide-angle')
        if (args.ballast is None) == (args.speed is None):
            return _fail('the inverse needs exactly one of --ballast and --speed')
    else:
        if args.speed is not None or args.turn is not None:
            return _fail('--speed and --turn are for the inverse (--radius, --glide-angle)')
        if args.roll_mass_angle is None and args.rudder is None:
            return _fail('give --roll-mass-angle or --rudder (or --radius and --glide-angle)')
        for flag, value in (('--rp1', args.rp1), ('--ballast', args.ballast)):
            if value is None:
                return _fail(f'{flag} is required with --roll-mass-angle or --rudder')
    for flag in ('rp1', 'rp3', 'ballast', 'radius', 'glide_angle', 'speed', 'roll_mass_angle',
                 'rudder'):
        value = getattr(args, flag)
        if value is not None and not math.isfinite(value):
            return _fail(f'--{flag.replace("_", "-")} must be finite (got {value})')
    vehicle = _vehicle(args.vehicle)
    model = GliderModel3D(vehicle, form=args.form)
    if inverse:
        eq = spiral_for(model, args.radius, math.radians(args.glide_angle), mb=args.ballast,
                        speed=args.speed, turn=args.turn,
                        direction=1 if args.direction == 'starboard' else -1, rp3=args.rp3)
    else:
        eq = steady_spiral(model, args.rp1, args.ballast,
                           roll_angle=math.radians(args.roll_mass_angle or 0.0),
                           rudder=math.radians(args.rudder or 0.0), rp3=args.rp3)
    res = analyse_spiral(model, eq)
    print(json.dumps(res, indent=2) if args.json else format_spiral(res))
    return 0


def analyse_spiral(model, eq):
    """The analysis the ``spiral`` command prints, as a JSON-ready mapping."""
    from .spiral import SPIRAL_STATE_NAMES, linearize_spiral, locked_linearization, spiral_modes
    A, B = linearize_spiral(model, eq)
    A8, B8 = locked_linearization(model, eq, heading=True)
    modes = spiral_modes(model, eq)
    out = {
        'vehicle': eq.vehicle, 'form': eq.form,
        'rp1': eq.rp1, 'roll_mass_angle_deg': math.degrees(eq.roll_angle),
        'rudder_deg': math.degrees(eq.rudder), 'mb': eq.mb, 'rp3': eq.rp3, 'm0': eq.m0,
        'speed': eq.speed, 'alpha_deg': math.degrees(eq.alpha),
        'beta_deg': math.degrees(eq.beta), 'roll_deg': math.degrees(eq.roll),
        'pitch_deg': math.degrees(eq.pitch), 'turn_rate_deg_s': math.degrees(eq.turn_rate),
        'radius': eq.radius if math.isfinite(eq.radius) else None,
        'glide_angle_deg': math.degrees(eq.glide_angle), 'descent_rate': eq.descent_rate,
        'period': eq.period if math.isfinite(eq.period) else None,
        'limit_violations': eq.limit_violations(model.vehicle),
        'modes_actuators_fixed': _complex_list(modes),
        'stable': bool(np.all(modes.real < 0.0)),
        'state_names': list(SPIRAL_STATE_NAMES),
        'ctrb_rank': ctrb_rank(A, B),
        'ctrb_rank_settings_with_heading': ctrb_rank(A8, B8),
    }
    return out


def format_spiral(res):
    """Human-readable report of :func:`analyse_spiral`."""
    turn = ('straight' if res['radius'] is None else
            f"{'starboard' if res['turn_rate_deg_s'] > 0 else 'port'}, radius "
            f"{res['radius']:.4g} m, one turn in {res['period']:.4g} s")
    lines = [
        f"Steady spiral of {res['vehicle']} ({res['form']} form): {turn}",
        f"  settings: rp1 {res['rp1'] * 100:.3f} cm, roll-mass angle "
        f"{res['roll_mass_angle_deg']:.3f} deg, rudder {res['rudder_deg']:.3f} deg, m_b "
        f"{res['mb']:.4f} kg (m_0 {res['m0']:.4f} kg), rp3 {res['rp3'] * 100:.3f} cm",
        f"  V      {res['speed']:9.4f} m/s      glide angle {res['glide_angle_deg']:9.3f} deg"
        f"   descent {res['descent_rate']:.4f} m/s",
        f"  alpha  {res['alpha_deg']:9.3f} deg      beta  {res['beta_deg']:9.3f} deg",
        f"  roll   {res['roll_deg']:9.3f} deg      pitch {res['pitch_deg']:9.3f} deg"
        f"   turn rate {res['turn_rate_deg_s']:.4f} deg/s",
    ]
    if res['limit_violations']:
        lines.append('  outside the actuator limits: ' + '; '.join(res['limit_violations']))
    lines += [
        'Eigenvalues with the actuators fixed [1/s]: ' + _fmt_eigs(res['modes_actuators_fixed'])
        + (' (stable)' if res['stable'] else ' (UNSTABLE)'),
        f"Controllability rank (15 states, inputs u1 u2 u3 u4 delta): {res['ctrb_rank']} of 15",
        f"Controllability rank (9 states with heading, inputs rp1 roll-mass rudder m_b): "
        f"{res['ctrb_rank_settings_with_heading']} of 9",
    ]
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
