"""Plots of a glider bag: Figs. 8-10 of Leonard & Graver (2001), as
:mod:`glider_dynamics.paper` draws them.

Usage: ``ros2 run glider_bringup plot_bag BAG [--out DIR] [--prefix NAME]`` (or
``scripts/plot_bag.py``)

Reads an MCAP bag written by the recorder (glider_bag), decodes its messages with the
schemas stored in the file, and writes three PNGs (matplotlib, Agg) into DIR (default: the
bag's folder):

  <prefix>_glide_path.png   Fig. 8: the glide path in the x-z plane, depth down
  <prefix>_motion.png       Fig. 9: position x and z, pitch, pitch rate, velocities v1 and
                            v3 versus time
  <prefix>_actuators.png    Fig. 10: movable mass position rp1 and rp3, ballast mass mb,
                            commands u1, u3 and u4 versus time

Truth (truth/state) and estimate (estimate/state, the last estimate of each stamp) are
drawn together where both are in the bag; measured pitch is shown as dots, moved by whole
turns onto the unwrapped pitch of a vehicle that loops. Prints the paths of the files.
Exit status 2 with one line on stderr for a bad argument or a bag without glider state
topics.
"""

import sys
from pathlib import Path

import numpy as np

from glider_bringup.cli import ArgumentParser
from glider_dynamics import INPUT_NAMES, STATE_NAMES
from glider_ros.conversions import time_to_ns

PROG = 'plot_bag'
NS = 1e9


def bag_messages(path, wanted):
    """``(info, messages)`` of a bag: its scan, and an iterator of ``(key, decoded message)``
    in log order over the topics ``wanted`` maps from a suffix (``'truth/state'`` matches
    ``.../truth/state`` in any namespace; the first such topic) to a key."""
    from glider_bag.reader import BagReader, decoder_for

    reader = BagReader(path)
    info = reader.scan()
    topics = {}
    for name, topic in info.topics.items():
        for suffix, key in wanted.items():
            if name.endswith('/' + suffix) and key not in topics:
                topics[key] = topic
    decoders = {key: decoder_for(topic) for key, topic in topics.items()}
    by_name = {topic.topic: key for key, topic in topics.items()}

    def messages():
        for msg in reader.messages(set(by_name)):
            key = by_name[msg.topic.topic]
            yield key, decoders[key](msg.data)
    return info, messages()


def read_bag(path):
    """``{'truth', 'estimate', 'command', 'pitch'}``: each ``(t [s], rows)`` sorted by stamp,
    the last message of each stamp; missing topics are absent."""
    wanted = {'truth/state': 'truth', 'estimate/state': 'estimate',
              'control/command': 'command', 'sensors/pitch': 'pitch'}
    series = {key: {} for key in wanted.values()}
    info, messages = bag_messages(path, wanted)
    for key, decoded in messages:
        if key in ('truth', 'estimate'):
            row = [getattr(decoded, f) for f in STATE_NAMES]
        elif key == 'command':
            row = [decoded.u1, decoded.u3, decoded.u4]
        else:
            row = [decoded.theta]
        series[key][time_to_ns(decoded.header.stamp)] = row     # the last one of a stamp wins
    out = {}
    for key, rows in series.items():
        if rows:
            t = sorted(rows)
            out[key] = ([s / NS for s in t], [rows[s] for s in t])
    return out, info


def read_trajectory(path):
    """The series of :func:`read_bag` from a monitor's ``trajectory.csv`` (truth, estimate
    and command per step; no measured pitch): for a run without a bag."""
    import csv
    with open(path, newline='') as stream:
        rows = list(csv.DictReader(stream))
    t = np.array([float(r['t']) for r in rows])
    columns = {'truth': [f'truth_{f}' for f in STATE_NAMES],
               'estimate': [f'est_{f}' for f in STATE_NAMES], 'command': list(INPUT_NAMES)}
    out = {}
    for key, names in columns.items():
        if rows and all(n in rows[0] for n in names):
            values = np.array([[float(r[n] or 'nan') for n in names] for r in rows])
            ok = np.isfinite(values).all(axis=1)
            if ok.any():
                out[key] = (t[ok].tolist(), values[ok].tolist())
    return out


def on_the_turn_of(t: np.ndarray, theta: np.ndarray, data) -> np.ndarray:
    """The measured pitch ``theta`` [rad] (wrapped to +-pi by the sensor) at times ``t`` [s]
    moved by whole turns onto the unwrapped pitch of the truth (else the estimate) of
    ``data`` at those times, so that a vehicle that loops has its dots on its curve; as
    measured without either, or where the reference is not finite."""
    for key in ('truth', 'estimate'):
        if key in data and len(data[key][0]):
            t_ref, rows = data[key]
            ref = np.interp(t, np.asarray(t_ref, dtype=float),
                            np.asarray(rows, dtype=float)[:, STATE_NAMES.index('theta')])
            turns = np.round((ref - theta) / (2.0 * np.pi))
            return theta + 2.0 * np.pi * np.where(np.isfinite(turns), turns, 0.0)
    return theta


def curves(data):
    """The :class:`glider_dynamics.paper.Curve` of each series of :func:`read_bag`."""
    from glider_dynamics.paper import Curve
    out = []
    styles = {'truth': dict(color='k', lw=1.4),
              'estimate': dict(color='tab:red', lw=1.0, ls='--')}
    for key in ('truth', 'estimate'):
        if key in data:
            t, rows = data[key]
            s = np.array(rows, dtype=float)
            out.append(Curve(key, np.array(t), {n: s[:, i] for i, n in enumerate(STATE_NAMES)},
                             styles[key]))
    if 'pitch' in data:
        t, rows = data['pitch']
        t = np.array(t, dtype=float)
        theta = on_the_turn_of(t, np.array(rows, dtype=float)[:, 0], data)
        out.append(Curve('pitch measured', t, {'theta': theta},
                         dict(ls='none', marker='.', ms=1.5, color='0.6', zorder=0)))
    if 'command' in data:
        t, rows = data['command']
        u = np.array(rows, dtype=float)
        out.append(Curve('command', np.array(t), {n: u[:, i] for i, n in enumerate(INPUT_NAMES)},
                         dict(color='tab:purple', drawstyle='steps-post', lw=1.0)))
    return out


def plot(data, out_dir, prefix, title):
    """Figs. 8-10 of the bag's series into ``out_dir``; returns the paths."""
    from glider_dynamics import paper
    lines = curves(data)
    return [Path(paper.fig8_glide_path(lines, out_dir / f'{prefix}_glide_path.png',
                                       f'{title}: glide path in the x-z plane')),
            Path(paper.fig9_states(lines, out_dir / f'{prefix}_motion.png',
                                   f'{title}: position, pitch and velocities')),
            Path(paper.fig10_actuators(lines, out_dir / f'{prefix}_actuators.png',
                                       f'{title}: movable mass, ballast and commands'))]


def main(argv=None):
    parser = ArgumentParser(prog=PROG, description='Figs. 8-10 of Leonard & Graver (2001) '
                            'from a glider bag.')
    parser.add_argument('bag', metavar='BAG')
    parser.add_argument('--out', metavar='DIR', help="output folder (default: the bag's)")
    parser.add_argument('--prefix', metavar='NAME', help='file name prefix (default: the '
                        "bag's name)")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    from glider_bag.reader import BagReadError
    bag = Path(args.bag)
    try:
        data, info = read_bag(bag)
    except BagReadError as exc:
        parser.error(str(exc))
    if 'truth' not in data and 'estimate' not in data:
        parser.error(f'{bag} has no truth/state or estimate/state messages')
    out_dir = Path(args.out) if args.out else bag.resolve().parent
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        parser.error(f'--out {out_dir}: cannot create it '
                     f"({'not a folder' if out_dir.exists() else exc.strerror})")
    for problem in info.problems:
        print(f'{PROG}: {problem}', file=sys.stderr)
    try:
        paths = plot(data, out_dir, args.prefix or bag.stem, bag.stem)
    except OSError as exc:                      # e.g. a --prefix naming a folder
        parser.error(f'cannot write {exc.filename}: {exc.strerror}')
    for path in paths:
        print(path)
    return 0


if __name__ == '__main__':
    sys.exit(main())
