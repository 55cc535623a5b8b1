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
    One line per invocation, however it ended: its ``outcome`` (``finished``,
    ``interrupted`` or ``failed: <why>``), the runs it computed, its wall time, the
    workers, the code (:func:`code_version`).

A worker that dies loses only the batches it held: the scheduler runs them again on
another worker (and a batch that killed workers too often, ``KilledWorker``, is
resubmitted up to :data:`RESUBMIT` times). A scheduler lost mid-campaign ends it with
:class:`SchedulerError`; the batches stored are kept (a rerun resumes).

The scheduler's address is checked (``tcp://host:port``, or ``tls``, ``ws``, ``wss``) and
reached before the results folder is made, within Dask's connect timeout
(``distributed.comm.timeouts.connect``, 30 s; ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT``)
including the handshake (so that something else listening there, e.g. a dashboard's HTTP
server, is an error, not a hang); a port that refuses the connection, or an unknown host,
is an error at once. A scheduler without workers is said once; the campaign
waits for a worker.
"""

import json
import math
import os
import signal
import subprocess
import sys
import threading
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


class SchedulerError(ValueError):
    """The Dask scheduler cannot be used: a malformed address, nothing that answers as a
    scheduler there within the connect timeout, or the connection lost mid-campaign (the
    batches stored are kept); or the embedded cluster cannot be started."""


#: The schemes of a scheduler address (distributed's network comms, host:port).
SCHEMES = ('tcp', 'tls', 'ws', 'wss')
#: Why distributed cancels every future of a client that lost its scheduler.
LOST = 'scheduler-connection-lost'


def _settle(future):
    """``(status, rows, exc)`` of a batch's future that ``as_completed`` gave: status
    ``'finished'``, ``'error'`` (the exception the task raised, e.g. KilledWorker),
    ``'cancelled'`` (the FutureCancelledError, with its reason) or ``'unreachable'`` (the
    result could not be fetched: the scheduler's connection broke). As distributed's
    Future: ``exception()`` is None unless the task erred (a cancelled future's too), and
    ``result()`` raises the cancellation. A result lost with a worker that died after the
    batch finished (status ``'lost'``) is computed again: ``result()`` waits for it."""
    from distributed import CancelledError
    from distributed.comm import CommClosedError
    exc = future.exception()
    if exc is not None:
        return 'error', None, exc
    try:
        return 'finished', future.result(), None
    except CancelledError as cancelled:               # not an Exception: a BaseException
        return 'cancelled', None, cancelled
    except (CommClosedError, OSError) as exc:         # the gather through the scheduler
        return 'unreachable', None, exc
    except Exception as exc:                          # lost again, then given up on
        return 'error', None, exc


def batch_outcome(status: str, exc: Optional[BaseException], attempt: int) -> str:
    """What to do with a batch's future that ``as_completed`` gave: ``'store'`` its rows,
    ``'resubmit'`` it, ``'fail'`` the campaign, or end it as ``'lost'`` (the scheduler).

    A batch is resubmitted (at most :data:`RESUBMIT` times) when its workers died: the
    scheduler gave up on it (KilledWorker) or it was cancelled. An exception raised inside
    the batch fails the campaign. A cancellation because the client lost its scheduler, or
    a result that cannot be fetched from it, is ``'lost'``: nothing can be resubmitted.
    """
    if status == 'finished':
        return 'store'
    if status == 'unreachable' or (status == 'cancelled'
                                   and getattr(exc, 'reason', None) == LOST):
        return 'lost'
    from distributed import CancelledError
    from distributed.scheduler import KilledWorker
    died = isinstance(exc, (KilledWorker, CancelledError))
    return 'resubmit' if died and attempt < RESUBMIT else 'fail'


def check_address(address) -> str:
    """The scheduler address ``address`` (``tcp://host:port``, ``host:port``; or ``tls``,
    ``ws``, ``wss``), normalised with its scheme; raise :class:`SchedulerError` naming the
    problem."""
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port
    if not isinstance(address, str) or not address.strip():
        raise SchedulerError('--scheduler: an empty address (give tcp://host:port)')
    address = address.strip()
    try:
        scheme, location = parse_address(address)
        if scheme not in SCHEMES:
            raise ValueError(f'the scheme {scheme!r} is not one of {", ".join(SCHEMES)}')
        host, port = parse_host_port(location)
    except ValueError as exc:
        raise SchedulerError(f'scheduler address {address!r}: {exc} (give '
                             'tcp://host:port)') from None
    if not host:
        raise SchedulerError(f'scheduler address {address!r}: no host (give tcp://host:port)')
    if not 1 <= port <= 65535:
        raise SchedulerError(f'scheduler address {address!r}: port {port} is not in 1..65535')
    return f'{scheme}://{location}'


def connect_timeout() -> float:
    """Seconds to reach a scheduler: Dask's ``distributed.comm.timeouts.connect``."""
    import dask
    from dask.utils import parse_timedelta
    return float(parse_timedelta(dask.config.get('distributed.comm.timeouts.connect'), 's'))


def _reach(address: str, timeout: float):
    """Open (and close) a TCP connection to the host and port of ``address`` within
    ``timeout`` seconds. Raise :class:`SchedulerError` at once when the host is unknown or
    refuses the port (distributed's connect retries a refusal until its timeout ends, and
    then does not say it was refused). Other failures are left to the handshake."""
    import socket

    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port
    host, port = parse_host_port(parse_address(address)[1])
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except ConnectionRefusedError:
        raise SchedulerError(f'nothing listens at {address}: the connection was refused '
                             '(is the Dask scheduler running, on that port?)') from None
    except socket.gaierror as exc:
        raise SchedulerError(f'cannot reach a Dask scheduler at {address}: the host '
                             f'{host!r} is not known ({exc.strerror})') from None
    except OSError:                     # a timeout, unreachable: said by the handshake
        pass


def probe_scheduler(address: str, timeout: Optional[float] = None) -> dict:
    """The identity of the scheduler at ``address`` (a checked address), asked within
    ``timeout`` seconds in all (default :func:`connect_timeout`), the handshake included
    (distributed's own connect timeout leaves it out: dask/distributed#8071). Raise
    :class:`SchedulerError` when nothing answers, or not as a Dask scheduler."""
    import asyncio

    from distributed.core import rpc
    from distributed.security import Security
    timeout = connect_timeout() if timeout is None else float(timeout)
    deadline = time.monotonic() + timeout
    _reach(address, timeout)
    left = max(deadline - time.monotonic(), 0.1)       # for the handshake
    args = Security().get_connection_args('client')

    async def identity():
        remote = rpc(address, timeout=left, connection_args=args)
        try:
            return await remote.identity()
        finally:
            await remote.close_rpc()

    answer = {}

    def ask():                          # its own thread and event loop, as a Client's
        try:
            answer['identity'] = asyncio.run(asyncio.wait_for(identity(), left))
        except BaseException as exc:    # noqa: B902 (given to the caller)
            answer['error'] = exc

    thread = threading.Thread(target=ask, name='glider-campaign-probe', daemon=True)
    thread.start()
    thread.join(left + 10.0)            # wait_for ends it; this only bounds a stuck loop
    error = answer.get('error')
    if thread.is_alive() or isinstance(error, (asyncio.TimeoutError, TimeoutError)):
        raise SchedulerError(f'no Dask scheduler answered at {address} within {timeout:g} s '
                             '(distributed.comm.timeouts.connect)')
    if error is not None:
        raise SchedulerError(f'cannot reach a Dask scheduler at {address}: '
                             f'{type(error).__name__}: {error}') from None
    info = answer['identity']
    kind = info.get('type') if isinstance(info, dict) else None
    if kind != 'Scheduler':
        raise SchedulerError(f'{address} is not a Dask scheduler (it answers as {kind!r})')
    return info


def code_version() -> dict:
    """The code that computes the runs: glider_sim's version and, in a git checkout, its
    commit (``+dirty`` with uncommitted changes)."""
    out = {'version': None, 'commit': None}
    try:
        from importlib.metadata import version
        out['version'] = version('glider_sim')
    except Exception:                   # not installed as a distribution
        pass
    here = Path(__file__).resolve().parent
    try:
        run = dict(cwd=here, capture_output=True, text=True, timeout=10)
        head = subprocess.run(['git', 'rev-parse', 'HEAD'], **run)
        if head.returncode == 0:
            dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no',
                                    '--', str(here.parent)], **run)
            out['commit'] = head.stdout.strip() + ('+dirty' if dirty.stdout.strip() else '')
    except (OSError, subprocess.SubprocessError):
        pass
    return out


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


def held_campaign(spec, out) -> Optional[dict]:
    """The record of the campaign in ``out`` (None: ``out`` is new or empty), checked
    against ``spec`` without writing anything; raise :class:`CampaignDirError` when
    ``out`` is not a folder, holds another campaign or a damaged ``campaign.json``."""
    out = Path(out)
    record = out / 'campaign.json'
    if out.exists() and not out.is_dir():
        raise CampaignDirError(f'--out {out} exists and is not a folder')
    for parent in out.absolute().parents:           # the first that exists: a folder?
        if parent.exists():
            if not parent.is_dir():
                raise CampaignDirError(f'--out {out}: {parent} is not a folder')
            break
    if record.is_file():
        try:
            held = json.loads(record.read_text())
        except (OSError, ValueError) as exc:
            raise CampaignDirError(f'{record} cannot be read ({exc})') from exc
        if not isinstance(held, dict):
            raise CampaignDirError(f'{record} is not a campaign record (a JSON mapping; it '
                                   f'holds a {type(held).__name__})')
        if held.get('key') != spec.key:
            what = ('the spec differs' if held.get('spec') != spec.source else
                    'the parameter files or the vehicle it resolves to differ')
            raise CampaignDirError(
                f'{out} holds another campaign ({held.get("name")!r}, key '
                f'{str(held.get("key"))[:12]}; this one {spec.key[:12]}: {what}): use a new '
                '--out folder')
        return held
    try:
        if out.exists() and any(out.iterdir()):
            raise CampaignDirError(f'--out {out} exists, is not empty and holds no campaign '
                                   '(campaign.json)')
    except OSError as exc:
        raise CampaignDirError(f'--out {out} cannot be read ({exc})') from exc
    return None


def prepare(spec, out, spec_text: Optional[str] = None, code: Optional[dict] = None) -> Path:
    """Make ``out`` the campaign's folder: new, empty, or already this campaign's (raise
    :class:`CampaignDirError` otherwise, or when it cannot be written). ``code``
    (:func:`code_version`) is recorded in a new folder's ``campaign.json``."""
    out = Path(out)
    record = out / 'campaign.json'
    held = held_campaign(spec, out)
    try:
        if held is not None:
            record_now = json.loads(json.dumps(_json_safe(spec.record())))
            if 'code' in held:
                record_now['code'] = held['code']       # the code of the first runs stays
            if held != record_now:              # the same runs, a new name or plot
                _write_json(record, record_now)
                if spec_text is not None:
                    (out / 'spec.yaml').write_text(spec_text)
            return out
        (out / 'parts').mkdir(parents=True, exist_ok=True)
        if spec_text is not None:
            (out / 'spec.yaml').write_text(spec_text)
        _write_json(record, dict(spec.record(), code=code or code_version()))
    except OSError as exc:
        raise CampaignDirError(f'--out {out} cannot be written ({exc})') from exc
    return out


def stored_table(spec, out):
    """The rows stored in ``out/parts`` (a pyarrow Table sorted by run, duplicates dropped:
    a run stored twice keeps its first row), or None; a part that cannot be read (e.g.
    cut short) raises :class:`CampaignDirError` naming it."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq
    schema = arrow_schema(spec)
    tables = []
    for path in sorted((Path(out) / 'parts').glob('part-*.parquet')):
        try:
            table = pq.read_table(path)
        except (OSError, pa.ArrowException) as exc:
            raise CampaignDirError(f'{path} cannot be read ({" ".join(str(exc).split())}): '
                                   'remove it, and a rerun computes its runs again') from exc
        if table.schema.names != schema.names:
            raise CampaignDirError(f'{path}: its columns are not the campaign\'s')
        try:
            tables.append(table.cast(schema))
        except (pa.ArrowException, ValueError) as exc:
            raise CampaignDirError(f'{path}: its column types are not the campaign\'s '
                                   f'({" ".join(str(exc).split())})') from exc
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
        Address of a running Dask scheduler (``tcp://host:8786``) to use instead: checked
        and reached before ``out`` is made.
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
        ``out`` holds another campaign, or a damaged one, or cannot be written.
    CampaignError
        A batch failed.
    SchedulerError
        The scheduler's address is malformed, nothing answers there as a Dask scheduler,
        or it was lost mid-campaign (the runs stored are kept); or the local cluster cannot
        be started.
    """
    log = log or (lambda message: print(message, file=sys.stderr, flush=True))
    started = time.perf_counter()
    out = Path(out)
    address = None if client is not None or scheduler is None else check_address(scheduler)
    held = held_campaign(spec, out)                 # nothing written yet
    table = None if held is None else stored_table(spec, out)
    done = set() if table is None else set(table.column('run').to_pylist())
    missing = [i for i in range(spec.total) if i not in done]
    code = code_version()
    info = {'outcome': None, 'workers': None, 'scheduler': address or 'LocalCluster',
            'computed': 0, 'stored_before': len(done), 'code': code}
    if held is not None and missing and held.get('code', code) != code:
        was = held.get('code') or {}
        log(f'warning: the runs stored in {out} were computed by code {_code_text(was)}, '
            f'these by {_code_text(code)}: the table may mix rows of the two')
    own = None
    try:
        if missing:
            if client is None:
                own = _client(workers, address, log)
                client = own[0]
            else:
                info['scheduler'] = str(getattr(client.scheduler, 'address', 'client'))
        out = prepare(spec, out, spec_text, code)   # after the connection: nothing made
        if missing:                                 # for an address that does not answer
            _compute(spec, out, missing, len(done), client, address, batch, progress, log,
                     info)
        else:
            log(f'all {spec.total} runs of {spec.name!r} are already stored in {out}')
    except KeyboardInterrupt:
        info['outcome'] = 'interrupted'
        raise
    except BaseException as exc:
        info['outcome'] = f'failed: {type(exc).__name__}: {" ".join(str(exc).split())}'
        raise
    finally:
        if own is not None:
            _close(*own[:2])
        if info['outcome'] is not None:
            _record_invocation(out, info, started, spec)
    table = stored_table(spec, out)
    runs = [] if table is None else table.column('run').to_pylist()
    if runs != list(range(spec.total)):
        info['outcome'] = f'failed: {spec.total - len(runs)} runs are missing'
        _record_invocation(out, info, started)
        raise CampaignError(f'{spec.total - len(runs)} runs are missing after the campaign')
    import pyarrow.parquet as pq
    _fsync_write(out / 'results.parquet', lambda p: pq.write_table(table, p))
    info['outcome'] = 'finished'
    _record_invocation(out, info, started)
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


def _code_text(code) -> str:
    return (f"{code.get('version') or '?'} ({code.get('commit') or 'no commit'})"
            if isinstance(code, dict) else repr(code))


def _record_invocation(out: Path, info: Dict, started: float, spec=None):
    """One line in ``invocations.jsonl`` (when the folder was made); with ``spec``, the
    runs computed are counted again from the parts (an interruption may come between a
    part's write and its count)."""
    info['wall_s'] = time.perf_counter() - started
    info['finished'] = time.strftime('%Y-%m-%dT%H:%M:%S%z')
    if not (out / 'campaign.json').is_file():
        return
    if spec is not None:
        try:
            table = stored_table(spec, out)
            info['computed'] = (0 if table is None else table.num_rows) - info['stored_before']
        except Exception:               # noqa: B902 (the count kept is the loop's)
            pass
    with open(out / 'invocations.jsonl', 'a') as stream:
        stream.write(json.dumps(_json_safe(info)) + '\n')


#: The loggers a cluster that closes mid-campaign writes to (distributed's, and tornado's
#: for a callback of distributed's event loop that fails as it closes).
CLOSING_LOGGERS = ('distributed', 'tornado.application')


def _quiet_logs():
    """Nothing from :data:`CLOSING_LOGGERS` in this process from now on (CRITICAL too);
    returns ``{name: level}`` they had."""
    import logging
    levels = {}
    for name in CLOSING_LOGGERS:
        logger = logging.getLogger(name)
        levels[name] = logger.level
        logger.setLevel(logging.CRITICAL + 1)
    return levels


def _close(client, cluster):
    """Close the client, and the embedded cluster with its workers' and its scheduler's
    logs quietened first: a worker closed while its heartbeat is under way logs an error,
    and the scheduler, on a Ctrl-C mid-campaign, a CRITICAL CommClosedError with its
    traceback for each result it can no longer send to the closed client; neither is the
    campaign's (its own line says how it ended)."""
    import logging
    levels = None
    try:
        if cluster is not None:
            levels = _quiet_logs()      # the embedded scheduler runs in this process
            try:
                client.run(_quiet_logs, on_error='ignore')
            except Exception:           # noqa: B902 (closing anyway)
                pass
        client.close()
    finally:
        if cluster is not None:
            try:
                cluster.close()
            finally:
                for name, level in (levels or {}).items():   # for a caller that goes on
                    logging.getLogger(name).setLevel(level)


def _client(workers, address, log):
    """``(client, cluster or None)``: a client of the scheduler at ``address`` (checked,
    reached within :func:`connect_timeout` or :class:`SchedulerError`), or of an embedded
    LocalCluster of ``workers`` processes (which ignore SIGINT: Ctrl-C stops the campaign
    here, and closing the cluster stops them, without a traceback from each)."""
    import logging

    from distributed import Client, LocalCluster
    if address is not None:
        timeout = connect_timeout()
        probe_scheduler(address, timeout)
        try:
            client = Client(address, timeout=timeout)
        except (OSError, TimeoutError) as exc:
            raise SchedulerError(f'cannot connect to the Dask scheduler at {address}: '
                                 f'{type(exc).__name__}: {exc}') from None
        if not client.nthreads():
            log(f'the Dask scheduler at {address} has no workers yet: waiting for one '
                '(Ctrl-C to stop)')
            try:
                client.wait_for_workers(1)
            except (OSError, TimeoutError) as exc:
                client.close()
                raise SchedulerError(f'the Dask scheduler at {address} was lost while '
                                     f'waiting for workers ({type(exc).__name__})') from None
        return client, None
    n = workers or os.cpu_count() or 1
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:        # the worker processes start now and inherit SIG_IGN
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               **LOCAL_CLUSTER_OPTIONS, silence_logs=logging.ERROR)
    except OSError as exc:
        raise SchedulerError(f'cannot start the local cluster: {exc}') from exc
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    return Client(cluster), cluster


def _compute(spec, out, missing, stored, client, address, batch, progress, log, info):
    from distributed import as_completed
    from tqdm import tqdm

    from glider_sim.campaign.worker import run_batch
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = arrow_schema(spec)
    n = max(1, sum(client.nthreads().values()))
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
        pending[future.key] = (future, indices, attempt)
        return future

    def cancel_pending(future):
        """The other batches' futures (and this one's) cancelled on the scheduler."""
        others = [f for f, _, _ in pending.values()]
        pending.clear()
        try:
            client.cancel(others + [future])
        except Exception:               # noqa: B902 (the scheduler may be gone)
            pass

    try:
        futures = [submit(b, 0) for b in _batches(missing, size)]
        stream = as_completed(futures)
        for future in stream:
            _, indices, attempt = pending.pop(future.key)
            status, rows, exc = _settle(future)
            action = batch_outcome(status, exc, attempt)
            if action == 'store':
                path = out / 'parts' / f'part-{indices[0]:06d}-{len(rows):04d}.parquet'
                table = pa.Table.from_pylist(rows, schema=schema)
                _fsync_write(path, lambda p: pq.write_table(table, p))
                info['computed'] += len(rows)
                bar.update(len(rows))
            elif action == 'resubmit':
                log(f'runs {indices[0]}..{indices[-1]}: {exc}; resubmitted')
                stream.add(submit(indices, attempt + 1))
            else:
                stream.clear()
                if action == 'lost':            # nothing to cancel: the scheduler is gone
                    raise SchedulerError(
                        f'the Dask scheduler{" at " + address if address else ""} was lost '
                        f'(scheduler lost) with runs {indices[0]}..{indices[-1]} unfinished; '
                        f'the {stored + info["computed"]} runs stored are kept: rerun to '
                        'resume')
                cancel_pending(future)
                raise CampaignError(f'runs {indices[0]}..{indices[-1]} failed: '
                                    f'{type(exc).__name__}: {exc}') from exc
            future.release()
    finally:
        bar.close()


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
