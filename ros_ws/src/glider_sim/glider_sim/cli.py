"""Command line of ``python -m glider_sim``: ``fly`` (fast time, one process, no DDS),
``campaign`` (Monte Carlo campaigns of fast-time flights on Dask) and ``campaign-plot``.

``python -m glider_sim fly [--mission section4|sawtooth] [--params-file F ...]
[-p node:key:=value ...] [--seed N] [--duration S] [--after S] [--bag] --out DIR`` flies
the demo's flight with the demo's parameter files in fast time and writes trajectory.csv
and summary.json (and with ``--bag`` an MCAP bag of the graph's topics) into DIR. Exit
status: 0 when the flight completed, 1 when the vehicle was lost, 2 for a usage error or a
bad parameter (one line on stderr); 130 (143 on SIGTERM) when interrupted, DIR holding the
flight up to then (summary.json: ``interrupted``).

``python -m glider_sim campaign SPEC.yaml --out DIR [--workers N | --scheduler ADDRESS]
[--batch N] [--no-progress]`` flies the campaign of SPEC (docs/campaigns.md) and writes
results.parquet and summary.json into DIR; rerun into the same DIR, it computes only the
runs missing. Exit status: 0 when every run is stored, 1 when a batch failed, 2 for a bad
spec, a DIR holding another campaign (or damaged, or that cannot be written), a scheduler
that cannot be reached or was lost mid-campaign (one line; the runs stored are kept).
``python -m glider_sim campaign-plot DIR [DIR ...] [--out PNG]`` draws the campaigns' plot.
"""

import argparse
import json
import math
import signal
import sys
from pathlib import Path

PROG = 'python -m glider_sim'
#: The longest ``fly`` [s] (--duration, --after): a day of simulated time.
MAX_FLY_DURATION = 86400.0


def _by(exc) -> str:
    """`` (SIGTERM)`` after "interrupted" for an interrupt by another signal than Ctrl-C's
    SIGINT, else nothing."""
    from glider_ros.signals import signal_name, signal_number
    return '' if signal_number(exc) == signal.SIGINT else f' ({signal_name(exc)})'


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise _UsageError(message)


def build_parser():
    parser = _Parser(prog=PROG, description=' '.join(__doc__.split('\n\n')[0].split()))
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', parser_class=_Parser)
    sub.required = True
    fly = sub.add_parser('fly', help='fly the demo in fast time (one process, no DDS)',
                         description='Fly the demo in fast time: the same cores, built from '
                                     'the same parameter files, in the lockstep order of '
                                     'the node graph.')
    fly.add_argument('--mission', choices=('section4', 'sawtooth'), default='section4',
                     help="section4: the paper's 45 to 30 deg experiment (default); "
                          'sawtooth: the 3-yo mission')
    fly.add_argument('--params-file', metavar='FILE', action='append', default=[],
                     help='more ROS parameter files, read by every node after its own '
                          '(repeatable)')
    fly.add_argument('-p', dest='overrides', metavar='NODE:KEY:=VALUE', action='append',
                     default=[], help='a parameter of one node, e.g. '
                                      'observer:model:=extended (repeatable)')
    fly.add_argument('--seed', type=int, help="the simulator's noise seed")
    fly.add_argument('--duration', metavar='S', type=float,
                     help='simulated time [s] (default: the demo\'s, 120 s; sawtooth: until '
                          'the mission ends, at most 3000 s)')
    fly.add_argument('--after', metavar='S', type=float, default=0.0,
                     help='seconds flown on after the mission ends (default 0)')
    fly.add_argument('--bag', action='store_true', help='also write an MCAP bag of the '
                                                        "graph's topics")
    fly.add_argument('--out', metavar='DIR', required=True,
                     help='output folder (must be new or empty)')
    camp = sub.add_parser('campaign', help='a Monte Carlo campaign of fast-time flights on '
                                           'Dask',
                          description='Fly the runs of a campaign spec on an embedded Dask '
                                      'LocalCluster or a Dask scheduler; resume into the same '
                                      'DIR (docs/campaigns.md).')
    camp.add_argument('spec', metavar='SPEC.yaml', help='the campaign spec')
    camp.add_argument('--out', metavar='DIR', required=True,
                      help='results folder (new, empty, or this campaign\'s: resumed)')
    where = camp.add_mutually_exclusive_group()
    where.add_argument('--workers', metavar='N', type=int,
                       help='worker processes of the embedded LocalCluster, one thread each '
                            '(default: the CPU count)')
    where.add_argument('--scheduler', metavar='ADDRESS',
                       help='a running Dask scheduler, e.g. tcp://host:8786')
    camp.add_argument('--batch', metavar='N', type=int,
                      help='runs per task (default: about 4 tasks per worker, at most 10)')
    camp.add_argument('--no-progress', action='store_true', help='no progress bar')
    cplot = sub.add_parser('campaign-plot', help="plot campaigns' results",
                           description="Draw the plot of the campaigns' specs (overlaid "
                                       'envelopes for several DIRs).')
    cplot.add_argument('dirs', metavar='DIR', nargs='+', help='results folders')
    cplot.add_argument('--out', metavar='PNG', help='image file (default: DIR/plot.png)')
    return parser


def _one_line(exc):
    return ' '.join(str(exc).split())


def _campaign(args):
    import logging

    from glider_ros.config import ConfigError
    from glider_sim.campaign.runner import (
        CampaignDirError, CampaignError, SchedulerError, run_campaign)
    from glider_sim.campaign.spec import CampaignSpec
    if args.workers is not None and args.workers < 1:
        print(f'{PROG}: error: --workers must be >= 1 (got {args.workers})', file=sys.stderr)
        return 2
    if args.batch is not None and args.batch < 1:
        print(f'{PROG}: error: --batch must be >= 1 (got {args.batch})', file=sys.stderr)
        return 2
    try:
        spec = CampaignSpec.from_yaml(args.spec)
        text = Path(args.spec).read_text(encoding='utf-8')
    except ConfigError as exc:
        print(f'{PROG}: error: {_one_line(exc)}', file=sys.stderr)
        return 2
    # The client's own log of a lost scheduler (its reconnection's tracebacks) is left out:
    # SchedulerError says it in one line. (After distributed's import: it sets the level.)
    import distributed  # noqa: F401
    logging.getLogger('distributed.client').setLevel(logging.CRITICAL)
    from glider_ros.signals import exit_status, signals_as_interrupt
    # SIGTERM (what a batch system sends) stops the campaign as Ctrl-C does.
    try:
        with signals_as_interrupt():
            summary = run_campaign(spec, args.out, workers=args.workers,
                                   scheduler=args.scheduler, batch=args.batch,
                                   progress=not args.no_progress, spec_text=text)
    except (CampaignDirError, SchedulerError) as exc:
        print(f'{PROG}: error: {_one_line(exc)}', file=sys.stderr)
        return 2
    except OSError as exc:                      # e.g. a part that cannot be written
        print(f'{PROG}: error: {_one_line(exc)}', file=sys.stderr)
        return 2
    except CampaignError as exc:
        print(f'{PROG}: campaign failed: {_one_line(exc)} (the runs stored are kept: rerun '
              'to resume)', file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        print(f'{PROG}: interrupted{_by(exc)}: the runs stored in {args.out} are kept; rerun '
              'the same command to resume', file=sys.stderr)
        return exit_status(exc)
    s = summary['success']
    now = summary['this_invocation']
    lo, hi = s['ci95']
    rate = f"{100 * s['rate']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}] (95 %)" \
        if s['flown'] else 'n/a'
    print(f"{spec.name}: {summary['runs']} runs, {s['successes']} of {s['flown']} flown "
          f"succeeded: {rate}" + (f"; {summary['not_flown']} could not be flown"
                                  if summary['not_flown'] else ''))
    if summary['failed_by']:
        print('failed: ' + ', '.join(f'{k} {v}' for k, v in sorted(summary['failed_by'].items())))
    if now['computed']:
        print(f"computed {now['computed']} runs in {now['wall_s']:.1f} s on {now['workers']} "
              f"worker(s) ({now['scheduler']}); {now['stored_before']} were stored before")
    else:
        print(f"nothing to compute: all {now['stored_before']} runs were stored")
    names = ['results.parquet', 'summary.json'] + (['plot.png'] if spec.plot else [])
    print(f'outputs: {args.out}/ ({", ".join(names)})')
    return 0


def _campaign_plot(args):
    from glider_ros.config import ConfigError
    from glider_sim.campaign.plot import plot_campaigns
    try:
        path = plot_campaigns(args.dirs, args.out)
    except (ConfigError, OSError, ValueError) as exc:
        print(f'{PROG}: error: {_one_line(exc)}', file=sys.stderr)
        return 2
    print(path)
    return 0


def main(argv=None):
    parser = build_parser()
    try:
        args = parser.parse_args(sys.argv[1:] if argv is None else argv)
        if args.command == 'campaign':
            return _campaign(args)
        if args.command == 'campaign-plot':
            return _campaign_plot(args)
        if args.duration is not None and not (math.isfinite(args.duration)
                                              and args.duration > 0.0):
            raise _UsageError(f'--duration must be > 0 (got {args.duration})')
        # The run is kept in memory (about 1 kB per 0.1-s step): 1e9 s would not fit and
        # 1e300 s overflowed.
        if args.duration is not None and args.duration > MAX_FLY_DURATION:
            raise _UsageError(f'--duration must be at most {MAX_FLY_DURATION:g} s '
                              f'(got {args.duration:g})')
        if args.seed is not None and args.seed < 0:
            raise _UsageError(f'--seed must be >= 0 (got {args.seed})')
        if not (math.isfinite(args.after) and 0.0 <= args.after <= MAX_FLY_DURATION):
            raise _UsageError(f'--after must be >= 0 and at most {MAX_FLY_DURATION:g} s '
                              f'(got {args.after:g})')
        out = Path(args.out)
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise _UsageError(f'--out {out} exists and is not an empty folder')
    except _UsageError as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    from glider_ros.config import ConfigError
    from glider_ros.signals import exit_status, signals_as_interrupt
    from glider_sim import fast_time
    try:
        flight = fast_time.load_flight(args.mission, args.params_file, args.overrides)
        bag = None
        if args.bag:
            from glider_bag.writer import timestamped_name
            bag = out / timestamped_name()
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f'--out {out}: cannot create it ({exc.strerror})') from None
        # SIGTERM (what a batch system sends) stops the flight as Ctrl-C does.
        with signals_as_interrupt():
            result = fast_time.fly(flight, seed=args.seed, duration=args.duration,
                                   after=args.after, out_dir=out, bag=bag)
    except KeyboardInterrupt as exc:
        where = (f': {out}/ holds the flight up to then' if (out / 'summary.json').exists()
                 else ' before the flight')
        print(f'{PROG}: interrupted{_by(exc)}{where}', file=sys.stderr)
        return exit_status(exc)
    except (ConfigError, ValueError) as exc:
        print(f'{PROG}: error: {" ".join(str(exc).split())}', file=sys.stderr)
        return 2
    except OSError as exc:                      # an output that cannot be written
        print(f'{PROG}: error: {exc.filename or out}: {exc.strerror}', file=sys.stderr)
        return 2
    summary = json.loads((out / 'summary.json').read_text())
    print(f'simulated {result.t[-1]:.1f} s in {result.wall_s:.2f} s wall (real-time factor '
          f'{result.real_time_factor:.0f}), fast time')
    print(f"final glide: {summary['glide_angle_deg']:.2f} deg at {summary['speed']:.4f} m/s")
    for t, name, yo in result.legs[1:]:
        print(f'yo {yo}: {name} at t = {t:.1f} s')
    if result.resets:
        print(f'observer resets: {result.resets} (an unhealthy estimate, reset as the node '
              'does)')
    if result.lost:
        print(f'lost: {result.lost}')
    names = ['trajectory.csv', 'summary.json'] + ([bag.name] if bag else [])
    print(f'outputs: {out}/ ({", ".join(names)})')
    return 1 if result.lost else 0
