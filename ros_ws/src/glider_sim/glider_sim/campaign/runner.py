"""Running a campaign on Dask: the results folder, the batches, resume, the table and the
summary.

``run_campaign(spec, out)`` flies the runs of a :class:`~glider_sim.campaign.spec.
CampaignSpec` on an embedded ``distributed.LocalCluster`` (``workers`` processes, one
thread each) or on the Dask scheduler at ``scheduler``, in batches of runs
(:func:`glider_sim.campaign.worker.run_batch` tasks). The results folder holds:

``campaign.json``
    The campaign's identity (its key: the spec, the parameters it resolved to and the
    vehicle) and the spec as given. Another spec in the same folder is refused.
``parts/part-<first run>-<count>.parquet``
    The rows of each batch, written by the client as the batch finishes (a temporary file
    fsynced, then renamed), so that a rerun computes only the runs missing from them.
``results.parquet``
    One row per run, sorted by run index: its grid values and draws, the noise seed, the
    metrics kept, ``success``, ``failed`` (the criteria failed), ``error`` (why it could not
    be flown) and ``wall_s``. Every column but ``wall_s`` is the same whatever the number
    of workers, their order or the batches.
``summary.json``
    The success rate with its 95 % Wilson interval, the failures by criterion, the
    percentiles of the metrics, the same per grid point, and this invocation's times.
``plot.png``
    The spec's plot (:mod:`glider_sim.campaign.plot`), when it has one.
``invocations.jsonl``
    One line per invocation: the runs it computed, its wall time, the workers.

A worker that dies loses only the batches it held: the scheduler runs them again on
another worker (and a batch that killed workers too often, ``KilledWorker``, is
resubmitted up to :data:`RESUBMIT` times).
"""

import json
import math
import os
import sys
import time
import uuid
from pathlib import Path
from typing import Callable, Dict, List, Optional

from glider_ros.config import ConfigError

#: Times a batch is resubmitted after KilledWorker (the scheduler's own retries first).
RESUBMIT = 3
#: Task retries for exceptions raised inside a batch (not a worker's death).
RETRIES = 1


#: The embedded cluster's options besides the workers: no dashboard, and the scheduler's
#: HTTP server on a free port (its default 8787 may be taken by another cluster).
LOCAL_CLUSTER_OPTIONS = {'dashboard_address': None,
                         'scheduler_kwargs': {'dashboard_address': ':0'}}


class CampaignDirError(ConfigError):
    """The results folder holds another campaign, or is not a campaign folder."""


class CampaignError(RuntimeError):
    """A batch failed (an exception inside it, after its retries)."""


def _settle(future):
    """``(status, rows, exc)`` of a batch's future that ``as_completed`` gave. Its result
    may have been lost with a worker that died after the batch finished (status ``'lost'``):
    ``exception()`` and ``result()`` wait while the scheduler computes it again."""
    from distributed import CancelledError
    try:
        exc = future.exception()
    except CancelledError as cancelled:               # e.g. the scheduler restarted
        return 'cancelled', None, cancelled
    if exc is not None:
        return 'error', None, exc
    try:
        return 'finished', future.result(), None
    except Exception as exc:                          # lost again, then given up on
        return 'error', None, exc


def batch_outcome(status: str, exc: Optional[BaseException], attempt: int) -> str:
    """What to do with a batch's future that ``as_completed`` gave: ``'store'`` its rows,
    ``'resubmit'`` it, or ``'fail'`` the campaign.

    A batch is resubmitted (at most :data:`RESUBMIT` times) when its workers died: the
    scheduler gave up on it (KilledWorker) or it was cancelled. An exception raised inside
    the batch fails the campaign.
    """
    if status == 'finished':
        return 'store'
    from distributed import CancelledError
    from distributed.scheduler import KilledWorker
    died = isinstance(exc, (KilledWorker, CancelledError))
    return 'resubmit' if died and attempt < RESUBMIT else 'fail'


def arrow_schema(spec):
    """The pyarrow schema of the results table of ``spec`` (see the module docstring)."""
    import pyarrow as pa
    from glider_sim.campaign.metrics import METRICS
    types = {float: pa.float64(), int: pa.int64(), bool: pa.bool_(), str: pa.string()}

    def of(values):
        if all(isinstance(v, bool) for v in values):
            return pa.bool_()
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            return pa.float64()
        return pa.string()

    fields = [pa.field('run', pa.int64()), pa.field('seed', pa.int64())]
    fields += [pa.field(a.name, of(a.values)) for a in spec.grid]
    fields += [pa.field(d.name, of(d.args) if d.kind == 'choice' else pa.float64())
               for d in spec.draw]
    fields += [pa.field(m, types[METRICS[m][0]]) for m in spec.metrics]
    fields += [pa.field('success', pa.bool_()), pa.field('failed', pa.string()),
               pa.field('error', pa.string()), pa.field('wall_s', pa.float64())]
    return pa.schema(fields)


def _fsync_write(path: Path, write: Callable[[Path], None]):
    tmp = path.with_name(path.name + '.tmp')
    write(tmp)
    with open(tmp, 'rb') as stream:
        os.fsync(stream.fileno())
    os.replace(tmp, path)
    try:
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass


def _write_json(path: Path, data):
    _fsync_write(path, lambda p: p.write_text(json.dumps(_json_safe(data), indent=2) + '\n'))


def _json_safe(value):
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if hasattr(value, 'item') and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def prepare(spec, out, spec_text: Optional[str] = None) -> Path:
    """Make ``out`` the campaign's folder: new, empty, or already this campaign's (raise
    :class:`CampaignDirError` otherwise)."""
    out = Path(out)
    record = out / 'campaign.json'
    if out.exists() and not out.is_dir():
        raise CampaignDirError(f'--out {out} exists and is not a folder')
    if record.is_file():
        try:
            held = json.loads(record.read_text())
        except (OSError, ValueError) as exc:
            raise CampaignDirError(f'{record} cannot be read ({exc})') from exc
        if held.get('key') != spec.key:
            what = ('the spec differs' if held.get('spec') != spec.source else
                    'the parameter files or the vehicle it resolves to differ')
            raise CampaignDirError(
                f'{out} holds another campaign ({held.get("name")!r}, key '
                f'{str(held.get("key"))[:12]}; this one {spec.key[:12]}: {what}): use a new '
                '--out folder')
        record_now = json.loads(json.dumps(_json_safe(spec.record())))
        if held != record_now:              # the same runs, a new name or plot
            _write_json(record, spec.record())
            if spec_text is not None:
                (out / 'spec.yaml').write_text(spec_text)
        return out
    if out.exists() and any(out.iterdir()):
        raise CampaignDirError(f'--out {out} exists, is not empty and holds no campaign '
                               '(campaign.json)')
    (out / 'parts').mkdir(parents=True, exist_ok=True)
    if spec_text is not None:
        (out / 'spec.yaml').write_text(spec_text)
    _write_json(record, spec.record())
    return out


def stored_table(spec, out):
    """The rows stored in ``out/parts`` (a pyarrow Table sorted by run, duplicates dropped:
    a run stored twice keeps its first row), or None."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq
    schema = arrow_schema(spec)
    tables = []
    for path in sorted((Path(out) / 'parts').glob('part-*.parquet')):
        table = pq.read_table(path)
        if table.schema.names != schema.names:
            raise CampaignDirError(f'{path}: its columns are not the campaign\'s')
        tables.append(table.cast(schema))
    if not tables:
        return None
    table = pa.concat_tables(tables)
    table = table.take(pc.sort_indices(table, [('run', 'ascending')]))
    runs = table.column('run').to_pylist()
    keep = [i for i, r in enumerate(runs) if i == 0 or runs[i - 1] != r]
    if len(keep) != len(runs):
        table = table.take(keep)
    return table


def _batches(indices: List[int], size: int) -> List[List[int]]:
    return [indices[i:i + size] for i in range(0, len(indices), size)]


def default_batch(missing: int, workers: int) -> int:
    """Runs per task: about 4 tasks per worker, at most 10 runs (a worker that dies
    loses at most one batch's work)."""
    return max(1, min(10, math.ceil(missing / max(1, 4 * workers))))


def run_campaign(spec, out, *, workers: Optional[int] = None, scheduler: Optional[str] = None,
                 batch: Optional[int] = None, progress: bool = True,
                 spec_text: Optional[str] = None, log: Callable[[str], None] = None,
                 client=None) -> Dict:
    """Fly the runs of ``spec`` missing from ``out`` and write the table and the summary.

    Parameters
    ----------
    spec : CampaignSpec
    out : path
        The results folder (new, empty, or this campaign's: resumed).
    workers : int, optional
        Worker processes of the embedded LocalCluster (default: the CPU count).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``) to use instead.
    batch : int, optional
        Runs per task (default :func:`default_batch`).
    progress : bool
        Show a progress bar (tqdm, on stderr).
    spec_text : str, optional
        The spec file's text, kept as ``spec.yaml``.
    log : callable, optional
        Receives one-line messages (default: print to stderr).
    client : distributed.Client, optional
        An open client to use (left open) instead of ``workers`` or ``scheduler``.

    Returns
    -------
    dict
        The summary (also written to ``summary.json``).

    Raises
    ------
    CampaignDirError
        ``out`` holds another campaign.
    CampaignError
        A batch failed.
    OSError
        The scheduler cannot be reached (``scheduler``).
    """
    log = log or (lambda message: print(message, file=sys.stderr, flush=True))
    started = time.perf_counter()
    out = prepare(spec, out, spec_text)
    table = stored_table(spec, out)
    done = set() if table is None else set(table.column('run').to_pylist())
    missing = [i for i in range(spec.total) if i not in done]
    info = {'workers': None, 'scheduler': scheduler or 'LocalCluster', 'computed': 0,
            'stored_before': len(done)}
    if missing:
        _compute(spec, out, missing, len(done), workers, scheduler, batch, progress, log,
                 info, client)
    else:
        log(f'all {spec.total} runs of {spec.name!r} are already stored in {out}')
    table = stored_table(spec, out)
    runs = [] if table is None else table.column('run').to_pylist()
    if runs != list(range(spec.total)):
        raise CampaignError(f'{spec.total - len(runs)} runs are missing after the campaign')
    import pyarrow.parquet as pq
    _fsync_write(out / 'results.parquet', lambda p: pq.write_table(table, p))
    info['wall_s'] = time.perf_counter() - started
    info['finished'] = time.strftime('%Y-%m-%dT%H:%M:%S%z')
    with open(out / 'invocations.jsonl', 'a') as stream:
        stream.write(json.dumps(_json_safe(info)) + '\n')
    summary = summarize(spec, table, info)
    summary['invocations'] = [json.loads(line) for line in
                              (out / 'invocations.jsonl').read_text().splitlines() if line]
    _write_json(out / 'summary.json', summary)
    if spec.plot is not None:
        from glider_sim.campaign.plot import plot_campaigns
        try:
            plot_campaigns([out], out / 'plot.png')
        except Exception as exc:            # the results are written; the plot is extra
            log(f'plot failed: {type(exc).__name__}: {exc}')
    return summary


def _client(workers, scheduler):
    """``(client, cluster or None, workers)``."""
    import logging

    from distributed import Client, LocalCluster
    if scheduler:
        client = Client(scheduler, timeout='20s')
        return client, None, max(1, sum(client.nthreads().values()))
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           **LOCAL_CLUSTER_OPTIONS, silence_logs=logging.ERROR)
    return Client(cluster), cluster, n


def _compute(spec, out, missing, stored, workers, scheduler, batch, progress, log, info,
             given=None):
    from distributed import as_completed
    from tqdm import tqdm

    from glider_sim.campaign.worker import run_batch
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = arrow_schema(spec)
    if given is not None:
        client, cluster, n = given, None, max(1, sum(given.nthreads().values()))
    else:
        client, cluster, n = _client(workers, scheduler)
    info['workers'] = n
    size = batch or default_batch(len(missing), n)
    bar = tqdm(total=spec.total, initial=stored, unit='run', desc=spec.name,
               disable=not progress, file=sys.stderr, dynamic_ncols=True, smoothing=0.1)
    token = uuid.uuid4().hex[:8]
    pending = {}

    def submit(indices, attempt):
        key = f'glider-campaign-{spec.key[:10]}-{indices[0]:06d}-{token}-{attempt}'
        future = client.submit(run_batch, spec, indices, key=key, retries=RETRIES,
                               pure=False)
        pending[future.key] = (indices, attempt)
        return future

    try:
        futures = [submit(b, 0) for b in _batches(missing, size)]
        stream = as_completed(futures)
        for future in stream:
            indices, attempt = pending.pop(future.key)
            status, rows, exc = _settle(future)
            action = batch_outcome(status, exc, attempt)
            if action == 'store':
                path = out / 'parts' / f'part-{indices[0]:06d}-{len(rows):04d}.parquet'
                table = pa.Table.from_pylist(rows, schema=schema)
                _fsync_write(path, lambda p: pq.write_table(table, p))
                info['computed'] += len(rows)
                bar.update(len(rows))
            else:
                if action == 'resubmit':
                    log(f'runs {indices[0]}..{indices[-1]}: {exc}; resubmitted')
                    stream.add(submit(indices, attempt + 1))
                else:
                    for other in list(pending):
                        client.cancel(other)
                    raise CampaignError(f'runs {indices[0]}..{indices[-1]} failed: '
                                        f'{type(exc).__name__}: {exc}') from exc
            future.release()
    finally:
        bar.close()
        if given is None:
            client.close()
        if cluster is not None:
            cluster.close()


def summarize(spec, table, info: Optional[Dict] = None) -> Dict:
    """The summary of a results table (see the module docstring)."""
    from glider_sim.campaign.metrics import METRICS, describe, wilson_interval
    cols = table.to_pydict()
    n = len(cols['run'])
    flown = [i for i in range(n) if not cols['error'][i]]

    def rate(rows):
        k = sum(1 for i in rows if cols['success'][i])
        lo, hi = wilson_interval(k, len(rows))
        return {'successes': k, 'flown': len(rows),
                'rate': k / len(rows) if rows else math.nan, 'ci95': [lo, hi]}

    def failures(rows):
        out = {}
        for i in rows:
            for name in filter(None, cols['failed'][i].split(',')):
                out[name] = out.get(name, 0) + 1
        return out

    numeric = [m for m in spec.metrics if METRICS[m][0] in (float, int)]

    def stats(rows):
        return {m: describe(cols[m][i] for i in rows) for m in numeric}

    summary = {
        'name': spec.name, 'mission': spec.mission, 'key': spec.key, 'runs': n,
        'not_flown': n - len(flown),
        'success': dict(rate(flown), method='Wilson score interval, 95 %'),
        'failed_by': failures(flown), 'metrics': stats(flown),
    }
    if spec.grid:
        groups = []
        for point in range(spec.points):
            rows = list(range(point * spec.runs, (point + 1) * spec.runs))
            ok = [i for i in rows if not cols['error'][i]]
            group = {a.name: cols[a.name][rows[0]] for a in spec.grid}
            group.update(rate(ok), not_flown=len(rows) - len(ok), failed_by=failures(ok))
            group['medians'] = {m: s.get('p50') for m, s in stats(ok).items()}
            if len(rows) > len(ok):
                group['error'] = cols['error'][next(i for i in rows if cols['error'][i])]
            groups.append(group)
        summary['groups'] = groups
    if info is not None:
        wall = sum(w for w in cols['wall_s'] if w is not None)
        summary['this_invocation'] = dict(
            info, runs_per_min=(60.0 * info['computed'] / info['wall_s']
                                if info.get('wall_s') and info['computed'] else None))
        summary['sum_of_run_wall_s'] = wall
    return summary
