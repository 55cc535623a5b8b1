"""Plan view of a waypoint mission's bag: the track, the waypoints, the surfacing fixes and
the current.

Usage: ``ros2 run glider_bringup plot_plan_view BAG [--plan PLAN.yaml] [--true-current N E]
[--out FILE]`` (or ``scripts/plot_plan_view.py``)

Reads an MCAP bag written by the recorder (glider_bag) and draws, north up and east to the
right (map_ned): the true track (``truth/pose``), the observer's dead-reckoned track
(``estimate/navigation``), the GPS fixes (``sensors/position_fix``), the waypoints of the
plan with their capture circles, an arrow of the estimated depth-averaged current
(``estimate/current``) at the last fix of each surfacing (the estimate the next dive
starts with), and the true current (given) as one arrow in the corner. Writes
``<bag stem>_plan_view.png`` beside the bag unless --out is given, and prints its path.
Exit status 2 with one line on stderr for a bad argument, a bag without ``truth/pose`` or a
bad plan.
"""

import bisect
import math
import sys
from pathlib import Path

from glider_bringup.cli import ArgumentParser

PROG = 'plot_plan_view'
NS = 1_000_000_000
#: Metres of arrow per m/s of current.
ARROW_SCALE = 1000.0
#: Fixes further apart than this [s] belong to different surfacings.
SURFACING_GAP = 300.0


def read_plan_view(path):
    """``{'pose': [(t, n, e)], 'nav': [(t, n, e)], 'fixes': [(t, n, e)], 'current': [(t, n,
    e)]}`` from the bag (each sorted by stamp; missing topics give empty lists)."""
    from glider_bringup.plot_bag import bag_messages
    from glider_ros.conversions import time_to_ns

    wanted = {'truth/pose': 'pose', 'estimate/navigation': 'nav',
              'sensors/position_fix': 'fixes', 'estimate/current': 'current'}
    out = {key: [] for key in wanted.values()}
    info, messages = bag_messages(path, wanted)
    for key, m in messages:
        if key == 'pose':
            row = (m.pose.position.x, m.pose.position.y)
        elif key == 'nav':
            row = (m.x, m.y)
        elif key == 'fixes':
            row = (m.x, m.y)
        else:
            row = (m.twist.twist.linear.x, m.twist.twist.linear.y)
        out[key].append((time_to_ns(m.header.stamp) / NS, *row))
    for rows in out.values():
        rows.sort()
    return out, info


def plot(data, path, waypoints=(), true_current=None, title='waypoint mission'):
    """Draw the plan view (module docstring) into ``path``; ``waypoints``: ``(name, north,
    east, capture radius)``."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 8))
    if data['pose']:
        _, n, e = zip(*data['pose'])
        ax.plot(e, n, color='k', lw=1.2, label='true track')
    if data['nav']:
        _, n, e = zip(*data['nav'])
        ax.plot(e, n, color='tab:red', lw=0.8, ls='--', label='dead reckoning')
    if data['fixes']:
        _, n, e = zip(*data['fixes'])
        ax.plot(e, n, '.', ms=4, color='tab:green', label='GPS fixes')
    for k, (name, wn, we, radius) in enumerate(waypoints):
        ax.add_patch(plt.Circle((we, wn), radius, fill=False, color='tab:blue', lw=1.0,
                                label='capture radius' if k == 0 else None))
        ax.plot(we, wn, '+', color='tab:blue', ms=10)
        ax.annotate(name, (we, wn), textcoords='offset points', xytext=(6, 6),
                    color='tab:blue')
    # The current estimate of each surfacing (its fixes: no gap of SURFACING_GAP), drawn at
    # its last fix: the estimate the next dive starts with.
    fixes = data['fixes']
    current = data['current']
    groups = []
    for fix in fixes:
        if groups and fix[0] - groups[-1][-1][0] <= SURFACING_GAP:
            groups[-1].append(fix)
        else:
            groups.append([fix])
    stamps = [c[0] for c in current]
    for group in groups:
        t_last, fn, fe = group[-1]
        k = bisect.bisect_right(stamps, t_last + 1.0) - 1
        if k < 0:
            continue
        _, cn, ce = current[k]
        tip = (fe + ARROW_SCALE * ce, fn + ARROW_SCALE * cn)
        ax.annotate('', xy=tip, xytext=(fe, fn),
                    arrowprops=dict(arrowstyle='->', color='tab:orange', lw=1.2))
        ax.update_datalim([tip])                    # the arrows inside the axes
    ax.autoscale_view()
    ax.plot([], [], color='tab:orange', label=f'current estimate ({ARROW_SCALE:g} m per m/s)')
    if true_current is not None:
        x0, x1 = ax.get_xlim()
        y0, y1 = ax.get_ylim()
        be, bn = x0 + 0.05 * (x1 - x0), y0 + 0.05 * (y1 - y0)
        cn, ce = true_current
        ax.annotate('', xy=(be + ARROW_SCALE * ce, bn + ARROW_SCALE * cn), xytext=(be, bn),
                    arrowprops=dict(arrowstyle='->', color='tab:purple', lw=2.0))
        ax.plot([], [], color='tab:purple', lw=2.0,
                label=f'true current {math.hypot(cn, ce):.2f} m/s')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('east [m]')
    ax.set_ylabel('north [m]')
    ax.set_title(f'{title}: plan view')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc='center')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plan_waypoints(plan_file, vehicle='slocum'):
    """``(name, north, east, capture radius)`` of a plan's waypoints."""
    from glider_control.waypoints import WaypointPlan, _vehicle
    plan = WaypointPlan.from_yaml(plan_file, _vehicle(vehicle))
    return [(w.name, w.x, w.y, w.capture_radius) for w in plan.waypoints]


def main(argv=None):
    parser = ArgumentParser(prog=PROG, description=' '.join(__doc__.split('\n\n')[0].split()))
    parser.add_argument('bag', metavar='BAG')
    parser.add_argument('--plan', metavar='PLAN', help='waypoint plan YAML (its waypoints)')
    parser.add_argument('--vehicle', default='slocum', help='vehicle of the plan check')
    parser.add_argument('--true-current', metavar=('N', 'E'), nargs=2, type=float,
                        help='the true current north and east [m/s]')
    parser.add_argument('--out', metavar='FILE', help='output PNG')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if args.true_current is not None and not all(map(math.isfinite, args.true_current)):
        parser.error(f'--true-current takes finite north and east speeds [m/s] (got '
                     f'{" ".join(map(str, args.true_current))})')
    from glider_bag.reader import BagReadError
    from glider_control.waypoints import WaypointPlanError
    from glider_dynamics import GliderError
    bag = Path(args.bag)
    try:
        data, info = read_plan_view(bag)
        waypoints = plan_waypoints(args.plan, args.vehicle) if args.plan else ()
    except (BagReadError, WaypointPlanError, GliderError, OSError) as exc:
        parser.error(str(exc))
    if not data['pose']:
        parser.error(f'{bag} has no truth/pose messages (a 3-D simulation records them)')
    for problem in info.problems:
        print(f'{PROG}: {problem}', file=sys.stderr)
    out = Path(args.out) if args.out else bag.resolve().parent / f'{bag.stem}_plan_view.png'
    try:
        print(plot(data, out, waypoints, args.true_current, bag.stem))
    except OSError as exc:
        parser.error(f'cannot write {out}: {exc.strerror}')
    except ValueError as exc:                   # matplotlib: a file type it does not write
        parser.error(f'cannot write {out}: {exc}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
