"""The standard plots of campaigns, from their results folders (matplotlib, Agg).

The kind is the spec's ``plot.kind``:

``envelope``
    The success rate (with its 95 % Wilson interval) against the level ``x`` (e.g. the
    size of the mismatch), and below it the median and interquartile range of the
    ``|metric|`` of each ``metrics`` entry. Several folders overlay (one line each).
``region``
    Success over the grid ``x`` by ``y`` (e.g. the initial glide angle and speed), one
    panel per combination of the other axes: green succeeded, orange failed the glide
    criteria, red lost the vehicle or hit a stop, grey could not be flown (no such steady
    glide); a fraction with several runs per point. The target glide angle is marked.
``histogram``
    The distributions of ``columns`` over the runs flown (histograms and empirical CDFs).
"""

import json
import math
from pathlib import Path

import numpy as np

from glider_ros.config import ConfigError


def load(folder):
    """``(record, columns)`` of a results folder: its campaign.json and results.parquet as
    ``{column: list}``."""
    import pyarrow.parquet as pq
    folder = Path(folder)
    try:
        record = json.loads((folder / 'campaign.json').read_text())
    except FileNotFoundError:
        raise ConfigError(f'{folder} is not a campaign folder (no campaign.json)') from None
    path = folder / 'results.parquet'
    if not path.is_file():
        raise ConfigError(f'{folder} has no results.parquet (is the campaign complete? rerun '
                          'it to resume)')
    return record, pq.read_table(path).to_pydict()


def plot_campaigns(folders, out=None):
    """Draw the plot of the campaigns in ``folders`` (all of one kind) into ``out``
    (default: the first folder's plot.png); returns the path."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    loaded = [load(f) for f in folders]
    kinds = {(r['plot'] or {}).get('kind') for r, _ in loaded}
    if None in kinds:
        bad = next(f for f, (r, _) in zip(folders, loaded) if not r['plot'])
        raise ConfigError(f'{bad}: the campaign spec has no plot')
    if len(kinds) > 1:
        raise ConfigError(f'the campaigns have plots of different kinds: {sorted(kinds)}')
    kind = kinds.pop()
    if kind != 'envelope' and len(loaded) > 1:
        raise ConfigError(f'only envelopes overlay; a {kind} plot takes one folder')
    out = Path(out) if out else Path(folders[0]) / 'plot.png'
    fig = {'envelope': _envelope, 'region': _region, 'histogram': _histogram}[kind](
        plt, loaded)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _groups(record, cols, keys):
    """``{tuple of axis values: [row indices]}``."""
    out = {}
    for i in range(len(cols['run'])):
        out.setdefault(tuple(cols[k][i] for k in keys), []).append(i)
    return out


def _envelope(plt, loaded):
    from glider_sim.campaign.metrics import wilson_interval
    with_metrics = any(r['plot'].get('metrics') for r, _ in loaded)
    rows = 2 if with_metrics else 1
    fig, axes = plt.subplots(rows, 1, figsize=(7.5, 3.5 * rows + 0.7), sharex=True,
                             squeeze=False)
    ax = axes[0, 0]
    styles = ['-', '--', ':', '-.']
    for n, (record, cols) in enumerate(loaded):
        plot = record['plot']
        x = plot['x']
        label = plot.get('label') or record['name']
        groups = _groups(record, cols, [x])
        lost = cols.get('lost') or [''] * len(cols['run'])
        xs, rate, lo, hi = [], [], [], []
        for (value,), rows in sorted(groups.items()):
            flown = [i for i in rows if not cols['error'][i]]
            k = sum(1 for i in flown if cols['success'][i])
            a, b = wilson_interval(k, len(flown))
            xs.append(value)
            rate.append(k / len(flown) if flown else math.nan)
            lo.append(a)
            hi.append(b)
        xs, rate = np.asarray(xs, float), np.asarray(rate)
        line, = ax.plot(xs, 100 * rate, 'o-',
                        label=f'{label} ({record["runs"]} runs per point)')
        ax.fill_between(xs, 100 * np.asarray(lo), 100 * np.asarray(hi),
                        color=line.get_color(), alpha=0.18, lw=0)
        if with_metrics:
            for m, metric in enumerate(plot.get('metrics') or ()):
                med, q1, q3 = [], [], []
                for (value,), rows in sorted(groups.items()):
                    v = np.abs(np.asarray([cols[metric][i] for i in rows
                                           if not cols['error'][i] and not lost[i]
                                           and cols[metric][i] is not None], float))
                    v = v[np.isfinite(v)]
                    med.append(np.median(v) if len(v) else math.nan)
                    q1.append(np.percentile(v, 25) if len(v) else math.nan)
                    q3.append(np.percentile(v, 75) if len(v) else math.nan)
                axes[1, 0].plot(xs, med, styles[m % len(styles)], marker='.',
                                color=line.get_color(), label=f'{label}: |{metric}|')
                axes[1, 0].fill_between(xs, q1, q3, color=line.get_color(), alpha=0.12, lw=0)
    x_name = loaded[0][0]['plot']['x']
    ax.set_ylabel('success rate [%] (95 % Wilson band)')
    ax.set_ylim(-3, 103)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='lower left')
    ax.set_title('Robustness envelope: success rate against ' + x_name)
    last = axes[-1, 0]
    if with_metrics:
        last.set_ylabel('median and IQR (runs not lost)')
        last.set_yscale('log')
        last.grid(alpha=0.3, which='both')
        last.legend(fontsize=7)
    last.set_xlabel(loaded[0][0]['plot'].get('xlabel') or _axis_label(loaded[0][0], x_name))
    fig.tight_layout()
    return fig


def _axis_label(record, name):
    for axis in record['grid']:
        if axis['name'] == name:
            sets = axis['sets']
            return f'{name} ({", ".join(sets)})' if sets and sets != [name] else name
    return name


def _region(plt, loaded):
    from matplotlib.colors import LinearSegmentedColormap
    record, cols = loaded[0]
    plot = record['plot']
    x, y, panels = plot['x'], plot['y'], list(plot.get('panels') or ())
    axes_by_name = {a['name']: a for a in record['grid']}
    combos = [()]
    for p in panels:
        combos = [c + (v,) for c in combos for v in axes_by_name[p]['values']]
    ncols = len(axes_by_name[panels[-1]]['values']) if panels else 1
    nrows = math.ceil(len(combos) / ncols)
    fig, axs = plt.subplots(nrows, ncols, figsize=(4.4 * ncols, 3.3 * nrows + 0.6),
                            squeeze=False, sharex=True, sharey=True)
    xv = list(axes_by_name[x]['values'])
    yv = list(axes_by_name[y]['values'])
    cmap = LinearSegmentedColormap.from_list('outcome', ['#d62728', '#ff9f1c', '#2ca02c'])
    target_axis = next((a for a in panels if 'controller:glide_path.angle'
                        in axes_by_name[a]['sets']), None)
    groups = _groups(record, cols, [x, y] + panels)
    for n, combo in enumerate(combos):
        ax = axs[n // ncols, n % ncols]
        img = np.full((len(yv), len(xv)), math.nan)
        lost = []
        for i, xval in enumerate(xv):
            for j, yval in enumerate(yv):
                rows = groups.get((xval, yval) + combo, [])
                flown = [r for r in rows if not cols['error'][r]]
                if not flown:
                    continue
                k = sum(1 for r in flown if cols['success'][r])
                fails = [set(cols['failed'][r].split(',')) for r in flown]
                # 1 success, 0.5 glide/speed only, 0 lost or a stop.
                score = [1.0 if not f - {''} else 0.0 if f & {'lost', 'stops'} else 0.5
                         for f in fails]
                img[j, i] = k / len(flown) if len(flown) > 1 else score[0]
                if any('lost' in f for f in fails):
                    lost.append((xval, yval))
        dx = (xv[1] - xv[0]) / 2 if len(xv) > 1 else 0.5
        dy = (yv[1] - yv[0]) / 2 if len(yv) > 1 else 0.5
        ax.set_facecolor('#d9d9d9')
        ax.imshow(img, origin='lower', aspect='auto', cmap=cmap, vmin=0, vmax=1,
                  extent=(xv[0] - dx, xv[-1] + dx, yv[0] - dy, yv[-1] + dy),
                  interpolation='nearest')
        if lost:
            ax.plot(*zip(*lost), 'kx', ms=4, mew=0.8)
        if target_axis is not None:
            value = combo[panels.index(target_axis)]
            ax.axvline(value, color='k', ls='--', lw=0.8)
        ax.set_title(', '.join(f'{p} = {v}' for p, v in zip(panels, combo)), fontsize=9)
        if n // ncols == nrows - 1:
            ax.set_xlabel(plot.get('xlabel') or _axis_label(record, x), fontsize=8)
        if n % ncols == 0:
            ax.set_ylabel(plot.get('ylabel') or _axis_label(record, y), fontsize=8)
    for n in range(len(combos), nrows * ncols):
        axs[n // ncols, n % ncols].set_visible(False)
    fig.suptitle(f'{record["name"]}: green recovered, orange not within the tolerances, red '
                 'a stop or lost (x), grey no such glide; dashed: the target', fontsize=9)
    fig.tight_layout()
    return fig


def _histogram(plt, loaded):
    record, cols = loaded[0]
    plot = record['plot']
    columns = plot['columns']
    ratio = plot.get('ratio')
    flown = [i for i in range(len(cols['run'])) if not cols['error'][i]]

    def finite(c):
        v = np.asarray([cols[c][i] for i in flown if cols[c][i] is not None], float)
        return v[np.isfinite(v)]

    data = {c: finite(c) for c in columns}
    fig, axs = plt.subplots(1, 3 if ratio else 2, figsize=(15 if ratio else 11, 4.2),
                            squeeze=False)
    ax1, ax2 = axs[0, 0], axs[0, 1]
    every = np.concatenate([v for v in data.values() if len(v)]) if data else np.array([])
    nbins = plot.get('bins', 30)
    # Positive values over more than two decades: log-spaced bins and log axes.
    log = bool(len(every)) and every.min() > 0 and every.max() > 100 * every.min()
    if log:
        bins = np.geomspace(every.min(), every.max(), nbins + 1)
    else:
        bins = np.linspace(every.min(), every.max(), nbins + 1) if len(every) else nbins
    for c, v in data.items():
        if not len(v):
            continue
        med, p90 = np.median(v), np.percentile(v, 90)
        ax1.hist(v, bins=bins, alpha=0.55, label=f'{c}: median {med:.3g}, p90 {p90:.3g}')
        s = np.sort(v)
        ax2.step(s, np.arange(1, len(s) + 1) / len(s), where='post', label=c)
    ax1.set_ylabel('runs')
    ax1.legend(fontsize=8)
    ax2.set_ylabel('fraction of runs <= value')
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.set_xlabel(', '.join(columns) + (' (log scale)' if log else ''))
        if log:
            ax.set_xscale('log')
    if ratio:
        ax3 = axs[0, 2]
        v = np.sort(finite(ratio))
        if len(v):
            p10, med, p90 = np.percentile(v, [10, 50, 90])
            ax3.step(v, np.arange(1, len(v) + 1) / len(v), where='post', color='k',
                     label=f'median {med:.3g}, p10 {p10:.3g}, p90 {p90:.3g}; '
                           f'{np.mean(v < 1):.0%} below 1')
            ax3.axvline(1.0, color='r', ls='--', lw=0.8)
            if v[0] > 0:
                ax3.set_xscale('log')
        ax3.set_xlabel(ratio)
        ax3.set_ylabel('fraction of runs <= value')
        ax3.grid(alpha=0.3, which='both')
        ax3.legend(fontsize=8)
    fig.suptitle(f'{record["name"]}: {len(flown)} runs flown', fontsize=10)
    fig.tight_layout()
    return fig
