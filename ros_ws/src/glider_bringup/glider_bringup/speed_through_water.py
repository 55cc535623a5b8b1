"""The speed through the water of one flight as a CSV: a bag of imported sensor topics
flown through the flight observer node (docs/real_gliders.md).

``python -m glider_bringup.speed_through_water BAG --out CSV [--observer-params FILE]
[--ns NS] [--log-dir DIR]`` (also ``ros2 run glider_bringup speed_through_water``)
replays ``BAG``, as made by ``python -m glider_bag import-slocum``, through
``glider_estimator flight_observer`` with ``replay --lockstep`` as fast as it goes, the
way ``scripts/real_flight.sh`` flies the public data sets, and writes a row per depth
sample: ``time`` (the log's own epoch seconds), ``speed`` and ``speed_std`` [m/s].
``--observer-params`` takes the parameter file ``calibrate_flight --observer-params``
wrote (default: the node's built-in defaults, the Baltic Slocum's). The observer's
warnings and errors (a rejected parameter, a rejected prediction) are repeated on stderr;
``--log-dir DIR`` keeps the nodes' logs in ``DIR/logs/flight`` (default: a temporary
folder, removed).

A bad command line, a bag that is missing, unreadable or without the sensors the observer
needs, a parameter file that is missing, not YAML, not for the flight observer, with a
parameter it does not have or a value it would refuse (a wrong type, a vehicle file it
cannot read), or an output or log folder that cannot be written gets one
line and exit status 2; a failed replay exits 1; Ctrl-C or SIGTERM stops the nodes it
started and exits 130 or 143.
"""

import argparse
import os
import sys
import tempfile
from pathlib import Path

PROG = 'speed_through_water'
#: The sensors a bag must hold for the flight observer (its density may be absent: the
#: observer then flies at the vehicle's reference density).
REQUIRED_SENSORS = ('pitch', 'buoyancy_change', 'depth')


class UsageError(ValueError):
    """A bad command line or input file (the message names it)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def parse_args(argv) -> argparse.Namespace:
    parser = _Parser(prog=PROG, description=' '.join(__doc__.split('\n\n')[0].split()))
    parser.add_argument('bag', metavar='BAG')
    parser.add_argument('--out', required=True, metavar='CSV')
    parser.add_argument('--observer-params', default=None, metavar='FILE')
    parser.add_argument('--ns', default='/glider')
    parser.add_argument('--log-dir', default=None, metavar='DIR')
    args = parser.parse_args(argv)
    if not args.ns.startswith('/') or args.ns.endswith('/') and args.ns != '/':
        raise UsageError(f"--ns takes an absolute namespace such as /glider (got '{args.ns}')")
    args.ns = args.ns.rstrip('/')
    return args


def check_inputs(args) -> int:
    """Check the bag, the parameter file and the output's folder before any node starts;
    returns the number of depth samples.

    Raises
    ------
    UsageError
        Naming the first problem.
    """
    from glider_bag.reader import BagReader, BagReadError
    if not os.path.isfile(args.bag):
        raise UsageError(f'{args.bag}: ' + ('a folder, not a bag' if os.path.isdir(args.bag)
                                            else 'no such file'))
    try:
        info = BagReader(args.bag).scan()
    except (BagReadError, OSError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    missing = [f'{args.ns}/sensors/{s}' for s in REQUIRED_SENSORS
               if not getattr(info.topics.get(f'{args.ns}/sensors/{s}'), 'count', 0)]
    if missing:
        raise UsageError(f'{args.bag}: no messages on {", ".join(missing)} (a bag of '
                         '`python -m glider_bag import-slocum`; another namespace: --ns)')
    args.surface_depth = None
    if args.observer_params is not None:
        args.surface_depth = observer_parameters(args.observer_params,
                                                 args.ns).get('surface_depth')
    folder = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(folder):
        raise UsageError(f'{args.out}: no folder {folder}')
    if os.path.isdir(args.out):
        raise UsageError(f'--out {args.out}: a folder (give the CSV file to write)')
    existed = os.path.exists(args.out)
    try:
        with open(args.out, 'a'):
            pass
    except OSError as exc:
        raise UsageError(f'--out {args.out}: {exc.strerror}') from None
    if not existed:
        os.remove(args.out)
    if args.log_dir is not None:
        if os.path.exists(args.log_dir) and not os.path.isdir(args.log_dir):
            raise UsageError(f'--log-dir {args.log_dir}: a file, not a folder')
        try:
            os.makedirs(args.log_dir, exist_ok=True)
        except OSError as exc:
            raise UsageError(f'--log-dir {args.log_dir}: {exc.strerror}') from None
        if not os.access(args.log_dir, os.W_OK):
            raise UsageError(f'--log-dir {args.log_dir}: not writable')
    return info.topics[f'{args.ns}/sensors/depth'].count


def observer_parameters(path, ns='/glider') -> dict:
    """The flight observer's parameters in the ROS parameter file ``path``, as
    ``--params-file`` gives them to the node under ``ns`` (:mod:`glider_ros.param_files`:
    rcl's node-name matching, flattened).

    Raises
    ------
    UsageError
        For a file that is missing, not YAML, not a parameter file, has no parameters for
        the flight observer, or names a parameter the flight observer does not have (rcl
        would run the node on its defaults, or ignore the parameter, without a word).
    """
    from glider_estimator.flight import SCHEMA
    from glider_estimator.flight_observer_node import NODE_NAME as NODE
    from glider_ros.config import ROS_PARAMETERS, unknown_parameters
    from glider_ros.param_files import ParameterFileError, node_parameters, read_file
    try:
        sections = read_file(path)
        params = node_parameters(path, NODE, namespace=ns)
    except ParameterFileError as exc:
        raise UsageError(str(exc)) from None
    if not params:
        raise UsageError(f'{path}: no parameters for {ns}/{NODE} (node names: '
                         f'{", ".join(map(str, sections)) or "none"}; use /**/{NODE})')
    unknown = unknown_parameters(SCHEMA, params)
    if unknown:
        known = sorted({p.name for p in SCHEMA} | set(ROS_PARAMETERS))
        raise UsageError(f'{path}: the flight observer has no parameter '
                         f'{", ".join(sorted(unknown))} (its parameters: {", ".join(known)})')
    # A value the observer would reject (a wrong type, a vehicle file it cannot read): the
    # node would fly on its default instead, and the speeds be another glider's.
    from glider_estimator.flight import FlightObserverConfig
    from glider_ros.config import ConfigError
    try:
        FlightObserverConfig.from_parameters(params, strict=True)
    except ConfigError as exc:
        problem = ' '.join(str(exc).split()).split('; using ')[0]    # refused, not replaced
        raise UsageError(f'{path}: {problem}') from None
    return params


def observer_complaints(log, most=10) -> list:
    """The ``[WARN]`` and ``[ERROR]`` lines of the observer's log ``log`` (at most ``most``,
    then how many more), without their time stamps."""
    try:
        lines = Path(log).read_text(errors='replace').splitlines()
    except OSError:
        return []
    found = []
    for line in lines:
        level, _, rest = line.partition(' ')
        if level in ('[WARN]', '[ERROR]'):
            found.append(f'{level} {rest.partition("]: ")[2] or rest}')
    return found[:most] + ([f'... and {len(found) - most} more'] if len(found) > most else [])


def _run(args) -> int:
    from glider_bringup.real_flight import estimates, fly, isolate_domain, write_csv
    from glider_estimator.flight import FlightObserverConfig
    samples = check_inputs(args)
    isolate_domain()

    def say(text):
        print(f'{PROG}: {text}', flush=True)

    say(f'{args.bag}: {samples} depth samples through the flight observer')
    with tempfile.TemporaryDirectory(prefix=f'{PROG}-') as scratch:
        logs = args.log_dir or scratch
        try:
            velocity, prior, _ = fly(args.bag, args.observer_params, logs, 'flight',
                                     ns=args.ns, say=say, depths=samples)
        finally:
            for line in observer_complaints(Path(logs) / 'logs' / 'flight'
                                            / 'flight_observer.log'):
                print(f'{PROG}: flight_observer: {line}', file=sys.stderr, flush=True)
    given = {} if args.surface_depth is None else {'surface_depth': args.surface_depth}
    surface = FlightObserverConfig.from_parameters(given).surface_depth
    est = estimates(args.bag, velocity, prior, surface, ns=args.ns, complete=False)
    write_csv(args.out, est['t'], est['speed'], est['speed_std'])
    flying = est['flying']
    say(f'{args.out}: {len(est["t"])} rows, {est["t"][0]:.3f}-{est["t"][-1]:.3f} s; '
        + (f'speed below {surface:g} m {est["speed"][flying].mean():.3f} m/s on average'
           if flying.any() else 'never below the surface'))
    if est['missing']:
        print(f'{PROG}: {est["missing"]} depth samples were refused by the observer and '
              'have no row (its complaints above)', file=sys.stderr, flush=True)
    return 0


def main(argv=None) -> int:
    """Command line; returns the exit status."""
    from glider_bringup.real_flight import interruptible
    try:
        args = parse_args(sys.argv[1:] if argv is None else list(argv))
        return interruptible(_run, args, prog=PROG)
    except UsageError as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:          # the CSV could not be written after all
        print(f'{PROG}: {exc.filename or "the output"}: {exc.strerror}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
