"""The demo: the paper's section IV experiment flown by the ROS 2 node graph.

Starts simulator, observer, controller and monitor with the launcher
(:mod:`glider_bringup.launcher`), each as ``ros2 run PKG EXE --ros-args --params-file <its
config>``, under namespace /glider on simulated time. ROGUE glides 45 deg down; the LQR
designed for the 30 deg dive, fed by the Kalman observer, switches on at t = 5 s; the run
lasts 120 s of simulated time in lockstep. Outputs go to --out DIR (default: a new folder
under runs/ of the current folder): logs/, trajectory.csv, summary.json and an MCAP bag of
every topic (the recorder of glider_bag; the simulator starts only once it records, so the
bag holds the whole run). ``--compose onboard`` runs observer and controller (and the
mission) in one process, ``--compose all`` every node in one process
(:mod:`glider_bringup.compose`); the outputs are the same. The run folder also gets the
three figures of the paper (Figs. 8-10, :mod:`glider_bringup.plot_bag`; ``--no-plots``
skips them). ``--live [--speed N]`` flies at N x real time (default 1) with the Foxglove
live view up (``glider_bag live_view``) and prints the URL to open and the layout to
import (docs/live_view.md). Run it through
./scripts/demo.sh (which sets up the environment first) or ``ros2 run glider_bringup demo``.
"""

import datetime
import fcntl
import json
import math
import os
import sys
import tempfile
from pathlib import Path

from glider_bringup import launcher
from glider_bringup.cli import ArgumentParser
from glider_bringup.domains import domain_port_free
from glider_bringup.layout import COMPOSE_MODES, GraphNode, node_specs, process_of

PROG = 'demo.sh'
#: The longest run [s]: a day of simulated time (the waypoint mission's 30000 s fit; 1e300 s
#: overflowed the simulator's nanosecond clock).
MAX_DURATION = 86400.0


def config(package, name, folder='config'):
    """Installed file of a package (share/<package>/<folder>/<name>)."""
    from ament_index_python.packages import get_package_share_directory
    return str(Path(get_package_share_directory(package)) / folder / name)


def parse_args(argv):
    parser = ArgumentParser(prog=PROG, description=' '.join(__doc__.split('\n\n')[0].split()))
    parser.add_argument('--out', metavar='DIR',
                        help='output folder (default: runs/<timestamp>); must be new or empty')
    parser.add_argument('--duration', metavar='S', type=float,
                        help='simulated time [s] (default 120; sawtooth: until the '
                             'mission ends, at most 3000; waypoints: at most 30000)')
    parser.add_argument('--feedback', choices=('estimate', 'truth'), default='estimate',
                        help='controller feedback (default: the observer estimate)')
    parser.add_argument('--mission', choices=('section4', 'sawtooth', 'waypoints'),
                        default='section4',
                        help="section4: the paper's 45 to 30 deg experiment (default); "
                             'sawtooth: a 3-yo mission between 2 m and 30 m; waypoints: the '
                             'Slocum flies the 4-waypoint box in 3-D (docs/navigation.md)')
    parser.add_argument('--no-bag', action='store_true',
                        help='do not record an MCAP bag of the run')
    parser.add_argument('--no-plots', action='store_true',
                        help='do not draw Figs. 8-10 into the run folder')
    parser.add_argument('--live', action='store_true',
                        help='serve the run to Foxglove (ws://127.0.0.1:8765), paced at '
                             '--speed x real time')
    parser.add_argument('--speed', metavar='N', type=float,
                        help='with --live: N x real time (default 1)')
    parser.add_argument('--port', metavar='PORT', type=int,
                        help='with --live: the WebSocket port (default 8765)')
    parser.add_argument('--compose', choices=COMPOSE_MODES, default='none',
                        help='none: every node in a process of its own (default); onboard: '
                             'observer, controller (and mission) in one process; all: '
                             'every node in one process')
    parser.add_argument('--domain-id', metavar='N', type=int,
                        help=f'ROS domain of the run (default: ${DOMAIN_ENV}, else a free one '
                             f'in {MIN_DOMAIN}..{MAX_DOMAIN}, so two demos never cross-talk)')
    args = parser.parse_args(argv)
    if args.domain_id is None and os.environ.get(DOMAIN_ENV, '') != '':
        try:
            args.domain_id = int(os.environ[DOMAIN_ENV])
        except ValueError:
            parser.error(f'${DOMAIN_ENV} must be an integer (got {os.environ[DOMAIN_ENV]!r})')
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        parser.error(f'the ROS domain must be in 0..232 (got {args.domain_id})')
    if args.duration is None:
        args.duration = {'section4': 120.0, 'sawtooth': 3000.0}.get(args.mission, 30000.0)
    if (args.speed is not None or args.port is not None) and not args.live:
        parser.error('--speed and --port go with --live')
    if args.live:
        args.speed = 1.0 if args.speed is None else args.speed
        if not (math.isfinite(args.speed) and 0.0 < args.speed <= MAX_SPEED):
            parser.error(f'--speed must be > 0 and at most {MAX_SPEED:g} (got {args.speed:g})')
        if args.port is not None and not 0 <= args.port <= 65535:
            parser.error(f'--port must be in 0..65535 (got {args.port})')
    if not (math.isfinite(args.duration) and args.duration > 0.0):
        parser.error(f'--duration must be > 0 (got {args.duration})')
    if args.duration > MAX_DURATION:
        parser.error(f'--duration must be at most {MAX_DURATION:g} s (got {args.duration:g})')
    if args.out is None:
        stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
        args.out = str(Path('runs') / stamp)
    out = Path(args.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        parser.error(f'--out {out} exists and is not an empty folder')
    return args


#: The sawtooth mission: the onboard settings of glider_control's config/sawtooth.yaml for
#: the observer and the controller (the extended observer, process noise on v1 and v3,
#: integral action; see that file), and the simulated start: on the 30 deg dive at 2 m.
SAWTOOTH_PARAMS_FILE = ('glider_control', 'sawtooth.yaml')
SAWTOOTH = {
    'simulator': ['initial.glide_angle:=-30.0', 'initial.speed:=0.3', 'initial.ballast:=.nan',
                  'initial.z:=2.0'],
}


#: The waypoint mission: every node's settings in glider_control's config/waypoints.yaml
#: (the Slocum in 3-D, the surface, the current, navigation, heading control) and the box.
WAYPOINTS_PARAMS_FILE = ('glider_control', 'waypoints.yaml')
WAYPOINTS_PLAN = ('glider_control', 'box.yaml', 'plans')
#: The nodes that read WAYPOINTS_PARAMS_FILE.
WAYPOINTS_NODES = ('simulator', 'observer', 'controller', 'mission')


#: What each mission answers in the lockstep (the simulator waits for it at each step:
#: docs/lockstep.md).
MISSION_ANSWERS = {'sawtooth': 'depth', 'waypoints': 'depth_and_navigation'}


#: The fastest ``--live --speed`` [x real time]. Far above what the graph can fly (about
#: 40x on a laptop: faster, it goes as fast as it can); beyond, the simulator's timer period
#: would drop below 1 ns and it would refuse the factor and fly at 1x.
MAX_SPEED = 1000.0


def live_overrides(speed):
    """``{node: overrides}`` of a live run at ``speed`` x real time: realtime pacing
    (started once the graph is ready), and an observer that does not wait for the lockstep
    (docs/live_view.md, "Pacing")."""
    return {'simulator': {'pacing': 'realtime', 'realtime_factor': repr(float(speed)),
                          'realtime.wait_for_graph': 'true'},
            'observer': {'lockstep.wait_for_commands': 'false'}}


def graph(out, duration, feedback, mission='section4', bag=True, live=None, port=None):
    """The demo's nodes (:class:`~glider_bringup.layout.GraphNode`), the simulator first;
    ``bag``: add the recorder; ``live``: a speed [x real time], add the live view (on
    ``port``, default its parameter file's) and pace the run (:func:`live_overrides`)."""
    truth = feedback == 'truth'
    sawtooth = mission == 'sawtooth'
    onboard_files = [config(*SAWTOOTH_PARAMS_FILE)] if sawtooth else []
    extra = SAWTOOTH if sawtooth else {}

    def overrides(node, values):
        for item in extra.get(node, []):
            key, value = item.split(':=', 1)
            values[key] = value
        if live is not None:
            values.update(live_overrides(live).get(node, {}))
        return values

    def files(node, own):
        """The node's own files, then the mission's."""
        if mission == 'waypoints' and node in WAYPOINTS_NODES:
            return own + [config(*WAYPOINTS_PARAMS_FILE)]
        if sawtooth and node in ('observer', 'controller'):
            return own + onboard_files
        return own

    # Start once the observer's estimates have a reader and the monitor reads the truth,
    # and (with a bag) once the recorder announces that it records every topic.
    ready = ['estimate/state', 'truth/state'] + (['recorder/ready'] if bag else [])
    nodes = [
        GraphNode('simulator', files('simulator', [config('glider_sim', 'simulator.yaml')]),
                  overrides('simulator', {
                      'duration': repr(float(duration)), 'lockstep.feedback': feedback,
                      'lockstep.ready_topics': f'[{", ".join(ready)}]',
                      **({'lockstep.mission_answers': MISSION_ANSWERS[mission]}
                         if mission in MISSION_ANSWERS else {})})),
        GraphNode('observer', files('observer', [config('glider_estimator', 'observer.yaml')]),
                  overrides('observer', {
                      'lockstep.wait_for_commands': 'false' if truth else 'true'})),
        GraphNode('controller', files('controller', [config('glider_control', 'controller.yaml')]),
                  overrides('controller', {'feedback': feedback})),
        GraphNode('monitor', [], {'out_dir': str(out)}),
    ]
    if bag:
        nodes.append(GraphNode('recorder', [config('glider_bag', 'recorder.yaml')],
                               {'output_dir': str(out)}))
    if live is not None:
        nodes.append(GraphNode('live_view', [config('glider_bag', 'live_view.yaml')],
                               {} if port is None else {'port': str(int(port))}))
    if mission in ('sawtooth', 'waypoints'):
        plan = WAYPOINTS_PLAN if mission == 'waypoints' else (
            'glider_control', 'sawtooth_plan.yaml', 'plans')
        nodes.append(GraphNode('mission', files('mission', [
            config('glider_control', 'mission.yaml')]), {'plan_file': config(*plan)}))
    return nodes


def specs(out, duration, feedback, mission='section4', bag=True, compose='none', live=None,
          port=None):
    """The launcher specs of the demo (exposed for the tests): :func:`graph` laid out in
    processes as ``compose`` says (:func:`glider_bringup.layout.node_specs`)."""
    return node_specs(graph(out, duration, feedback, mission, bag, live, port), compose)


def live_lines(speed, port=None):
    """What to open in Foxglove for a live run."""
    url = f'ws://127.0.0.1:{8765 if port is None else port}'
    if port == 0:
        url = 'the URL in the live view\'s log line "serving ws://..." (logs/)'
    return [f'live view: open {url} in Foxglove (Open connection > Foxglove WebSocket), '
            f'flying at {speed:g}x real time',
            f"layout: {config('glider_bag', 'foxglove_layout.json')} (Layouts > Import from "
            'file...)']


def draw_figures(out, bags, prefix='demo'):
    """Figs. 8-10 of the run into ``out`` (:mod:`glider_bringup.plot_bag`): from its bag,
    or without one from ``trajectory.csv``; returns the paths."""
    from glider_bringup import plot_bag
    data = plot_bag.read_bag(bags[0])[0] if bags else \
        plot_bag.read_trajectory(Path(out) / 'trajectory.csv')
    return plot_bag.plot(data, Path(out), prefix, 'demo')


def mission_lines(log_dir, mission='sawtooth'):
    """The mission's log lines worth showing (yos of a sawtooth, waypoints, completion,
    rejections, "cannot make way"), from the log of the process that ran it."""
    words = ('mission complete', 'rejected') + (
        ('yo ',) if mission == 'sawtooth' else ('waypoint', 'cannot make way'))
    lines = []
    for path in sorted(Path(log_dir).glob('*.log')):
        for line in path.read_text(errors='replace').splitlines():
            if '.mission]: ' not in line and not path.name.startswith('mission'):
                continue
            if any(word in line for word in words):
                lines.append(line.split(']: ', 1)[-1])
    return lines


#: The demo's own ROS domain: forced by --domain-id or $GLIDER_DEMO_DOMAIN_ID, else the
#: first free one from MIN_DOMAIN..MAX_DOMAIN (as the tests pick theirs,
#: glider_bringup.domains).
DOMAIN_ENV = 'GLIDER_DEMO_DOMAIN_ID'
MIN_DOMAIN, MAX_DOMAIN = 1, 101


def domain_free(domain_id):
    """True if no local DDS participant seems to use ``domain_id`` (its first participant's
    unicast metatraffic port, 7400 + 250 * domain + 10, can be bound)."""
    return domain_port_free(domain_id)


#: Where a demo claims its domain (:func:`claim_domain`): one lock file per domain.
LOCK_DIR = tempfile.gettempdir()
#: The claims of this process (kept open, so locked, until it exits).
_CLAIMS = {}


def claim_domain(domain_id):
    """Claim ``domain_id`` for this process: an exclusive lock on
    ``LOCK_DIR/glider-demo-domain-<id>.lock``, held until the process exits (the launched
    nodes do not inherit it). False when another demo holds it. Two demos started at once
    both see a domain's port free (their nodes bind it seconds later): the lock is what
    keeps them apart."""
    if domain_id in _CLAIMS:
        return True
    path = Path(LOCK_DIR) / f'glider-demo-domain-{domain_id}.lock'
    # Read-only (a lock needs no write), so that one user's claim file is another's too; a
    # new one is made readable by all (a shared /tmp). Not removed: an unlink would race
    # with the next demo's lock.
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except FileNotFoundError:
        try:
            fd = os.open(path, os.O_RDONLY | os.O_CREAT | os.O_CLOEXEC, 0o644)
            os.fchmod(fd, 0o644)
        except OSError:
            return False
    except OSError:                     # unreadable: taken as another's claim
        return False
    stream = open(fd, 'rb')
    try:
        fcntl.flock(stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        stream.close()
        return False
    _CLAIMS[domain_id] = stream
    return True


def free_domain(seed, is_free=domain_free, claim=claim_domain):
    """The first free domain of MIN_DOMAIN..MAX_DOMAIN from one that ``seed`` picks, claimed
    for this process (:func:`claim_domain`); when none is both, the first no other demo
    claimed."""
    span = MAX_DOMAIN - MIN_DOMAIN + 1
    candidates = [MIN_DOMAIN + (seed + step) % span for step in range(span)]
    for candidate in candidates:
        if is_free(candidate) and claim(candidate):
            return candidate
    for candidate in candidates:
        if claim(candidate):
            return candidate
    return candidates[0]


def report(summary):
    """Human-readable lines of the monitor's summary."""
    wall = summary['wall_time']
    # The monitor's real_time_factor can miss the rows still pending at its shutdown (a
    # short realtime run): the factor of the two times it reports.
    factor = summary['t_end'] / wall if wall > 0 else summary['real_time_factor']
    lines = [
        f"simulated {summary['t_end']:.1f} s in {wall:.1f} s wall "
        f"(real-time factor {factor:.1f})",
        f"final glide: {summary['glide_angle_deg']:.2f} deg at {summary['speed']:.4f} m/s",
    ]
    if 'depth_max' in summary:
        lines.append(f"depth from {summary['depth_min']:.2f} m to {summary['depth_max']:.2f} m")
    if 'glide_angle_deg_at_report' in summary and summary.get('mission') == 'section4':
        lines.append(f"at t = {summary['report_time']:.0f} s: "
                     f"{summary['glide_angle_deg_at_report']:.2f} deg at "
                     f"{summary['speed_at_report']:.4f} m/s (target -30 deg, 0.30 m/s)")
    if 'rms_error_v1' in summary:
        lines.append(f"observer errors after 30 s: v1 {summary['rms_error_v1'] * 1000:.2f} "
                     f"mm/s RMS, v3 {summary['rms_error_v3'] * 1000:.2f} mm/s RMS; average "
                     f"NEES {summary['anees']:.2f} ({summary['anees_dof']} states)")
    return lines


#: The demo's lines: once their reader is gone (``| tee`` or ``| head`` ended, e.g. by the
#: Ctrl-C that stopped the run) the demo goes on to its outputs (a BrokenPipeError
#: traceback ended it before its figures were drawn).
_say = launcher.print_line


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _say(f'{PROG}: error: --out {out}: cannot create it ({exc.strerror})', file=sys.stderr)
        return 2
    domain = args.domain_id if args.domain_id is not None else free_domain(os.getpid())
    if args.domain_id is not None and not claim_domain(domain):
        # a forced domain is claimed too, so that a demo choosing its own avoids it
        _say(f'{PROG}: warning: another demo runs on ROS domain {domain}: the two runs will '
             'see each other', file=sys.stderr)
    _say(f'{PROG}: ROS domain {domain} '
         + ('(forced)' if args.domain_id is not None else
             f'(a free one; --domain-id N or {DOMAIN_ENV}=N to choose)'))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    try:
        group = launcher.LaunchGroup(
            specs(out, args.duration, args.feedback, args.mission, bag=not args.no_bag,
                  compose=args.compose, live=args.speed if args.live else None,
                  port=args.port),
            ns='/glider', sim_time=True, log_dir=out / 'logs', env=env)
    except launcher.LaunchError as exc:
        _say(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    if args.live:
        for line in live_lines(args.speed, args.port):
            _say(f'{PROG}: {line}')
    code = group.run()
    summary_path = out / 'summary.json'
    if not summary_path.exists():
        _say(f'{PROG}: error: the run wrote no summary (see {out / "logs"})', file=sys.stderr)
        return 1
    summary = json.loads(summary_path.read_text())
    summary['mission'] = args.mission
    if 't_end' not in summary:
        # Stopped (Ctrl-C, SIGTERM, a node that died) before the monitor had a row: its
        # summary has no statistics and there is nothing to report or draw.
        _say(f'{PROG}: the run stopped before its first step: nothing to report (its '
             f'outputs and logs are in {out})', file=sys.stderr)
        return code
    _say('')
    for line in mission_lines(out / 'logs', args.mission):
        _say(line)
    for line in report(summary):
        _say(line)
    bags = sorted(out.glob('*.mcap'))
    if not args.no_bag:
        if bags:
            for bag in bags:
                _say(f'bag: {bag}')
        else:
            log = out / 'logs' / f'{process_of(group.specs, "recorder")}.log'
            _say(f'{PROG}: error: the run wrote no bag (see {log})', file=sys.stderr)
            code = code or 1
    names = ['trajectory.csv', 'summary.json'] + [b.name for b in bags]
    if not args.no_plots:
        try:
            names += [p.name for p in draw_figures(out, bags)]
            if args.mission == 'waypoints':
                names += plan_view(out, bags)
        except Exception as exc:                # a figure is never worth the run's outputs
            _say(f'{PROG}: error: no figures ({type(exc).__name__}: {exc})', file=sys.stderr)
            code = code or 1
        except KeyboardInterrupt:               # Ctrl-C while drawing: the run is complete
            _say(f'{PROG}: interrupted while drawing the figures: the run\'s outputs are '
                 f'kept in {out} (plot_bag draws them)', file=sys.stderr)
            return 130
    names.append('logs/')
    _say(f'outputs: {out}{os.sep} ({", ".join(names)})')
    return code


def plan_view(out, bags):
    """Plot the waypoint mission's plan view from its bag into ``out``; returns the file
    names (none without a bag)."""
    if not bags:
        return []
    from glider_bringup import plot_plan_view
    from glider_sim import fast_time
    from glider_sim.config import SimulatorConfig
    params = fast_time.flight_parameters('waypoints')
    field = SimulatorConfig.from_parameters(params['simulator']).field
    data, _ = plot_plan_view.read_plan_view(bags[0])
    path = plot_plan_view.plot(
        data, out / 'plan_view.png', plot_plan_view.plan_waypoints(config(*WAYPOINTS_PLAN)),
        field.at(0.0) if field is not None else None, 'box mission')
    _say(f'plan view: {path}')
    return [path.name]


if __name__ == '__main__':
    sys.exit(main())
