"""Design-analysis CLI: ``python -m glider_dynamics {equilibrium,reproduce} ...``.

Errors print one line naming the problem and exit with code 2.
"""

import argparse
import json
import math
import sys

import numpy as np

from .control import PAPER_Q, PAPER_R, design_lqr
from .equilibrium import steady_glide
from .exceptions import GliderError
from .linearization import (
    PAPER_STATE_NAMES, ctrb_rank, linearize, obsv_rank, output_matrix)
from .vehicle import load_vehicle

PROG = 'glider_dynamics'


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit code 2."""

    def error(self, message):
        raise _UsageError(message)


class _UsageError(Exception):
    pass


def build_parser():
    parser = _Parser(prog=PROG, description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', parser_class=_Parser)
    sub.required = True
    eq = sub.add_parser(
        'equilibrium', help='steady glide, stability, controllability, observability, LQR',
        description='Compute a steady glide path (33)-(47) and analyse its linearization (48).')
    eq.add_argument('--vehicle', metavar='FILE', help='vehicle YAML file (default: ROGUE)')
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
    rep = sub.add_parser(
        'reproduce', help="regenerate Table II and the section IV experiment",
        description='Regenerate Table II and the section IV experiment (45 deg down, LQR '
                    'for 30 deg down switched on at 5 s), writing CSV files and PNG figures.')
    rep.add_argument('--vehicle', metavar='FILE', help='vehicle YAML file (default: ROGUE)')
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
        vehicle = load_vehicle(args.vehicle)
        if args.command == 'equilibrium':
            return _equilibrium(args, vehicle)
        return _reproduce(args, vehicle)
    except GliderError as exc:
        return _fail(str(exc))
    except OSError as exc:
        return _fail(f'{exc.filename or ""}: {exc.strerror}')


def _equilibrium(args, vehicle):
    if args.period is not None and not args.lqr:
        return _fail('--period needs --lqr')
    if args.period is not None and not (math.isfinite(args.period) and args.period > 0.0):
        return _fail(f'--period must be > 0 s (got {args.period})')
    eq = steady_glide(vehicle, math.radians(args.glide_angle), speed=args.speed,
                      ballast=args.ballast, rp3=args.rp3)
    res = analyse(vehicle, eq, args.lqr, args.period)
    print(json.dumps(res, indent=2) if args.json else format_text(res))
    return 0


def _reproduce(args, vehicle):
    from . import paper
    if not (math.isfinite(args.duration) and args.duration > 5.0):
        return _fail(f'--duration must be more than 5 s (got {args.duration})')
    for path in paper.write_outputs(vehicle, args.out, duration=args.duration):
        print(path)
    return 0


if __name__ == '__main__':
    sys.exit(main())
