#!/usr/bin/env python3
"""Plots of a glider bag in the style of Figs. 8-10 of Leonard & Graver (2001).

Usage: scripts/plot_bag.py BAG [--out DIR] [--prefix NAME]

Reads an MCAP bag written by the recorder (glider_bag), decodes its messages with the
schemas stored in the file, and writes three PNGs (matplotlib, Agg) into DIR (default: the
bag's folder):

  <prefix>_glide_path.png   Fig. 8: the glide path in the x-z plane, depth down
  <prefix>_motion.png       Fig. 9: pitch and glide angle, velocities v1 and v3, position
                            x and z versus time
  <prefix>_actuators.png    Fig. 10: movable mass position rp1 and rp3, ballast mass mb,
                            commands u1, u3 and u4 versus time

Truth (truth/state) and estimate (estimate/state, the last estimate of each stamp) are
drawn together where both are in the bag; measured pitch is shown as dots. Prints the
paths of the files. Exit status 2 with one line on stderr for a bad argument or a bag
without glider state topics.
"""

import argparse
import math
import sys
from pathlib import Path

PROG = 'plot_bag.py'
NS = 1e9
STATE = ('x', 'z', 'theta', 'omega2', 'v1', 'v3', 'rp1', 'rp3', 'pp1', 'pp3', 'mb')


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        print(f'{PROG}: error: {message}', file=sys.stderr)
        sys.exit(2)


def stamp(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def read_bag(path):
    """``{'truth', 'estimate', 'command', 'pitch'}``: each ``(t [s], rows)`` sorted by stamp,
    the last message of each stamp; missing topics are absent."""
    from glider_bag.reader import BagReader, decoder_for

    reader = BagReader(path)
    info = reader.scan()
    wanted = {'truth/state': 'truth', 'estimate/state': 'estimate',
              'control/command': 'command', 'sensors/pitch': 'pitch'}
    topics = {}
    for name, topic in info.topics.items():
        for suffix, key in wanted.items():
            if name.endswith('/' + suffix) and key not in topics:
                topics[key] = topic
    decoders = {key: decoder_for(topic) for key, topic in topics.items()}
    by_name = {topic.topic: key for key, topic in topics.items()}
    series = {key: {} for key in topics}
    for msg in reader.messages(set(by_name)):
        key = by_name[msg.topic.topic]
        decoded = decoders[key](msg.data)
        if key in ('truth', 'estimate'):
            row = [getattr(decoded, f) for f in STATE]
        elif key == 'command':
            row = [decoded.u1, decoded.u3, decoded.u4]
        else:
            row = [decoded.theta]
        series[key][stamp(decoded)] = row            # the last one of a stamp wins
    out = {}
    for key, rows in series.items():
        if rows:
            t = sorted(rows)
            out[key] = ([s / NS for s in t], [rows[s] for s in t])
    return out, info


def column(rows, i, scale=1.0):
    return [r[i] * scale for r in rows]


def plot(data, out_dir, prefix, title):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    truth, est = data.get('truth'), data.get('estimate')
    states = [(label, style, d) for label, style, d in
              (('truth', dict(color='k', lw=1.4), truth),
               ('estimate', dict(color='tab:red', lw=1.0, ls='--'), est)) if d]
    ix = {name: i for i, name in enumerate(STATE)}
    deg = 180.0 / math.pi
    files = []

    # Fig. 8: the glide path, depth down.
    fig, ax = plt.subplots(figsize=(8, 5))
    for label, style, (t, rows) in states:
        ax.plot(column(rows, ix['x']), column(rows, ix['z']), label=label, **style)
    ax.invert_yaxis()
    ax.set_xlabel('x [m]')
    ax.set_ylabel('depth z [m]')
    ax.set_title(f'{title}: glide path in the x-z plane')
    ax.set_aspect('equal', adjustable='datalim')
    ax.grid(True, alpha=0.3)
    ax.legend()
    files.append(_save(fig, out_dir / f'{prefix}_glide_path.png'))

    # Fig. 9: pitch and glide angle, velocities, position.
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    for label, style, (t, rows) in states:
        theta = column(rows, ix['theta'], deg)
        glide = [r[ix['theta']] * deg - math.degrees(math.atan2(r[ix['v3']], r[ix['v1']]))
                 for r in rows]
        axes[0].plot(t, theta, label=f'pitch {label}', **style)
        axes[0].plot(t, glide, label=f'glide angle {label}',
                     **dict(style, color='tab:blue' if label == 'truth' else 'tab:cyan'))
        axes[1].plot(t, column(rows, ix['v1']), label=label, **style)
        axes[2].plot(t, column(rows, ix['v3']), label=label, **style)
        axes[3].plot(t, column(rows, ix['x']), label=f'x {label}', **style)
        axes[3].plot(t, column(rows, ix['z']), label=f'z {label}',
                     **dict(style, color='tab:green' if label == 'truth' else 'tab:olive'))
    if 'pitch' in data:
        t, rows = data['pitch']
        axes[0].plot(t, column(rows, 0, deg), '.', ms=1.5, color='0.6', zorder=0,
                     label='pitch measured')
    for ax, label in zip(axes, ('angle [deg]', 'v1 [m/s]', 'v3 [m/s]', 'position [m]')):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=3)
    axes[0].set_title(f'{title}: pitch, velocities and position')
    axes[-1].set_xlabel('t [s]')
    files.append(_save(fig, out_dir / f'{prefix}_motion.png'))

    # Fig. 10: movable mass, ballast, commands.
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    for label, style, (t, rows) in states:
        axes[0].plot(t, column(rows, ix['rp1'], 100.0), label=f'rp1 {label}', **style)
        axes[0].plot(t, column(rows, ix['rp3'], 100.0), label=f'rp3 {label}',
                     **dict(style, color='tab:blue' if label == 'truth' else 'tab:cyan'))
        axes[1].plot(t, column(rows, ix['mb']), label=label, **style)
    if 'command' in data:
        t, rows = data['command']
        axes[2].step(t, column(rows, 0), where='post', label='u1', color='tab:purple')
        axes[2].step(t, column(rows, 1), where='post', label='u3', color='tab:orange')
        axes[3].step(t, column(rows, 2), where='post', label='u4', color='tab:brown')
    for ax, label in zip(axes, ('movable mass [cm]', 'ballast mb [kg]', 'force [N]',
                                'pumping rate [kg/s]')):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, ncol=2)
    axes[0].set_title(f'{title}: movable mass, ballast and commands')
    axes[-1].set_xlabel('t [s]')
    files.append(_save(fig, out_dir / f'{prefix}_actuators.png'))
    return files


def _save(fig, path):
    import matplotlib.pyplot as plt
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None):
    parser = _Parser(prog=PROG, description=__doc__.splitlines()[0])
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
    out_dir.mkdir(parents=True, exist_ok=True)
    for problem in info.problems:
        print(f'{PROG}: {problem}', file=sys.stderr)
    for path in plot(data, out_dir, args.prefix or bag.stem, bag.stem):
        print(path)
    return 0


if __name__ == '__main__':
    sys.exit(main())
