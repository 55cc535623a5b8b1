"""``import-slocum``: turn real Slocum logs into a bag of the glider's sensor topics.

Usage::

    python -m glider_bag import-slocum FILE [FILE ...] --out BAG.mcap [OPTIONS]

FILE is a Slocum binary log read with dbdreader (``.dbd``/``.ebd``, their subsets
``.sbd``/``.tbd``, ``.mbd``/``.nbd`` and the compressed ``.dcd``/``.ecd``...; several files
are merged, e.g. a flight's .dbd with its .ebd), or the gliderflight array ``.npy`` (rows:
time [s], pressure [bar], pitch [rad], buoyancy change [cc], in-situ density [kg/m^3],
DVL speed [m/s], which is not imported: it is the reference, never an input).

Everything is converted to SI and stamped with the log's own clock (epoch seconds of
``m_present_time``), and written under the namespace (``/glider``):

=============================  ==============================  ====================================
topic                          type                            from
=============================  ==============================  ====================================
``sensors/pitch``              glider_msgs/Pitch               m_pitch [rad]
``sensors/depth``              glider_msgs/Depth               m_pressure [bar] -> z = p / (rho g)
                                                               (m_depth when there is no pressure)
``sensors/buoyancy_change``    glider_msgs/BuoyancyChange      m_ballast_pumped or m_de_oil_vol
                                                               [cc] -> m^3
``sensors/ballast``            glider_msgs/Ballast             the same as the vehicle's tank mass
                                                               mb = rho (dV_max - dV) [kg]
``sensors/density``            glider_msgs/WaterDensity        measured (npy) or ``--density``
``sensors/moving_mass``        glider_msgs/MovingMass          m_battpos [in] -> rp1 [m]
``sensors/heading``            glider_msgs/Heading             m_heading [rad]
``sensors/gps_fix``            sensor_msgs/NavSatFix           m_gps_lat, m_gps_lon [deg]
=============================  ==============================  ====================================

GPS fixes go on ``sensors/gps_fix`` as sensor_msgs/NavSatFix (latitude and longitude):
``sensors/position_fix`` (glider_msgs/PositionFix) is the simulator's fix of the planar x,
which a real 2-D fix does not have.

Options::

    --out BAG            the bag to write (required; an existing one is not replaced
                         unless --overwrite)
    --cache-dir DIR      dbdreader's cache folder of the .cac files (default: ``cac``
                         beside the first file)
    --density RHO        in-situ density when the log has none [kg/m^3] (default 1025)
    --vehicle FILE       vehicle file whose tank range maps dV to mb (default: the shipped
                         shallow Slocum)
    --ns NS              namespace of the topics (default /glider)

Exit status 0 when written, 2 with one line on stderr naming the problem: a missing,
empty or unreadable file, an invalid encoding, a missing cache file, a header cut short, a
log without the sensors the observer needs (pitch, depth or pressure, buoyancy change).
Samples stamped outside the log's time (a damaged log) are left out, and one line says how
many.
"""

import argparse
import math
import os
import sys

import numpy as np

PROG = 'import-slocum'
NS = 1_000_000_000
G = 9.81
INCH = 0.0254
CC = 1e-6
#: Slocum binary log extensions that dbdreader reads.
DBD_EXTENSIONS = ('.dbd', '.ebd', '.sbd', '.tbd', '.mbd', '.nbd', '.dcd', '.ecd', '.scd',
                  '.tcd', '.mcd', '.ncd')
#: The times a stamp can hold [s]: builtin_interfaces/Time's seconds are an int32, and a
#: stamp before the epoch is not a time of the log's clock. A damaged log (a byte changed
#: in its binary part) reads as values and times of any size; such samples are dropped.
TIME_RANGE = (0.0, float(2 ** 31))
#: Header lines dbdreader is let read: more are not a Slocum log's header.
HEADER_LINES_MAX = 1000
#: A Slocum log's samples, by the clock of its header's ``fileopen_time``: from a day
#: before the first file opened to 30 days after the last (the shipped logs: -50 s to
#: 10.5 h) [s].
FILE_TIME_WINDOW = (-86400.0, 30 * 86400.0)
#: Variances given to the imported measurements (sensor resolution).
VARIANCE = {'pitch': (0.1 * math.pi / 180) ** 2, 'depth': 0.01 ** 2, 'volume': (1 * CC) ** 2,
            'rp1': (0.001 * INCH) ** 2, 'heading': (1 * math.pi / 180) ** 2}


class ImportError_(Exception):
    """A file that cannot be imported: one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ImportError_(message)


def parse_args(argv):
    parser = _Parser(prog=PROG, description=' '.join(__doc__.split('\n\n')[0].split()),
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('files', nargs='+', metavar='FILE')
    parser.add_argument('--out', required=True, metavar='BAG')
    parser.add_argument('--overwrite', action='store_true')
    parser.add_argument('--cache-dir', default=None, metavar='DIR')
    parser.add_argument('--density', type=float, default=1025.0, metavar='RHO')
    parser.add_argument('--vehicle', default='', metavar='FILE')
    parser.add_argument('--ns', default='/glider')
    args = parser.parse_args(argv)
    if not (math.isfinite(args.density) and 900.0 <= args.density <= 1100.0):
        raise ImportError_(f'--density must lie in 900-1100 kg/m^3 (got {args.density})')
    if not args.ns.startswith('/'):
        raise ImportError_(f'--ns must be absolute (got {args.ns})')
    return args


# -- reading ----------------------------------------------------------------------------------
class Record:
    """Time series of one flight in SI units: ``series[name] = (t [s], values)``."""

    def __init__(self, source, time_range=TIME_RANGE):
        self.source = source
        self.series = {}
        self.time_range = time_range
        self.bad_time = {}          # name -> samples dropped for a time outside time_range

    def add(self, name, t, values):
        t = np.asarray(t, dtype=float)
        values = np.asarray(values, dtype=float)
        with np.errstate(invalid='ignore'):
            timely = (t >= self.time_range[0]) & (t < self.time_range[1])
        ok = np.isfinite(t) & np.isfinite(values)
        if np.any(ok & ~timely):
            self.bad_time[name] = self.bad_time.get(name, 0) + int(np.sum(ok & ~timely))
        ok &= timely
        t, values = t[ok], values[ok]
        order = np.argsort(t, kind='stable')
        t, values = t[order], values[order]
        if t.size > 1:                          # one value per stamp (the last)
            keep = np.append(np.diff(t) > 0, True)
            t, values = t[keep], values[keep]
        if t.size:
            self.series[name] = (t, values)

    def span(self):
        starts = [t[0] for t, _ in self.series.values()]
        ends = [t[-1] for t, _ in self.series.values()]
        return min(starts), max(ends)


def read_gliderflight(path):
    """The gliderflight array (6 rows) as a :class:`Record` (the DVL row is left out)."""
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ImportError_(f'{path}: not a readable .npy array ({_one_line(exc)})') from None
    if data.ndim != 2 or data.shape[0] != 6 or data.shape[1] < 2:
        raise ImportError_(f'{path}: expected the gliderflight array of 6 rows, got shape '
                           f'{data.shape}')
    t, pressure, pitch, volume_cc, rho, _dvl = data.astype(float)
    if not np.any(np.isfinite(t)):
        raise ImportError_(f'{path}: no usable time stamps')
    rec = Record(path)
    rho_depth = float(np.nanmean(rho))
    rec.add('pitch', t, pitch)
    rec.add('depth', t, pressure * 1e5 / (rho_depth * G))
    rec.add('volume', t, volume_cc * CC)
    rec.add('density', t, rho)
    return rec


def read_slocum(paths, cache_dir, density):
    """Slocum binary logs (merged) as a :class:`Record`."""
    try:
        import dbdreader
    except ImportError:                                     # pragma: no cover
        raise ImportError_('dbdreader is not installed (pip install dbdreader)') from None
    for path in paths:
        if os.path.getsize(path) == 0:
            raise ImportError_(f'{path}: the file is empty')
    if cache_dir is None:
        cache_dir = os.path.join(os.path.dirname(os.path.abspath(paths[0])), 'cac')
    if not os.path.isdir(cache_dir):
        raise ImportError_(f'cache folder {cache_dir} does not exist (give --cache-dir)')
    opened = [_check_header(path) for path in paths]
    try:
        if len(paths) == 1:
            log = dbdreader.DBD(paths[0], cacheDir=cache_dir)
        else:
            log = dbdreader.MultiDBD(filenames=list(paths), cacheDir=cache_dir)
    except dbdreader.DbdError as exc:
        raise ImportError_(f'{", ".join(paths)}: {_dbd_message(exc)}') from None
    except (OSError, ValueError, UnicodeDecodeError, IndexError, KeyError) as exc:
        raise ImportError_(f'{", ".join(paths)}: not a readable Slocum log '
                           f'({_one_line(exc)})') from None
    try:
        names = set(_parameter_names(log))

        def get(name):
            if name not in names:
                return None
            try:
                t, v = log.get(name)
            except (dbdreader.DbdError, ValueError, IndexError) as exc:
                raise ImportError_(f'{paths[0]}: cannot read {name}: '
                                   f'{_dbd_message(exc)}') from None
            return (t, v) if len(t) else None

        time_range = TIME_RANGE
        if opened and None not in opened:
            time_range = (max(TIME_RANGE[0], min(opened) + FILE_TIME_WINDOW[0]),
                          min(TIME_RANGE[1], max(opened) + FILE_TIME_WINDOW[1]))
        rec = Record(', '.join(paths), time_range)
        pitch = get('m_pitch')
        pressure = get('m_pressure') or get('sci_water_pressure')
        depth = get('m_depth')
        volume = get('m_ballast_pumped') or get('m_de_oil_vol')
        missing = [label for label, value in (('m_pitch', pitch),
                                              ('m_pressure or m_depth', pressure or depth),
                                              ('m_ballast_pumped or m_de_oil_vol', volume))
                   if value is None]
        if missing:
            raise ImportError_(f'{", ".join(paths)}: no usable sensors: the log has no '
                               f'{", ".join(missing)}')
        rec.add('pitch', *pitch)
        if pressure is not None:
            t, p = pressure
            rec.add('depth', t, np.maximum(p, 0.0) * 1e5 / (density * G))
        else:
            rec.add('depth', depth[0], depth[1])
        rec.add('volume', volume[0], volume[1] * CC)
        rec.add('density', rec.series['depth'][0],
                np.full(rec.series['depth'][0].shape, density))
        battpos = get('m_battpos')
        if battpos is not None:
            rec.add('rp1', battpos[0], battpos[1] * INCH)
        heading = get('m_heading')
        if heading is not None:
            rec.add('heading', heading[0], np.mod(heading[1], 2 * math.pi))
        lat, lon = get('m_gps_lat'), get('m_gps_lon')
        if lat is not None and lon is not None:
            t = np.intersect1d(lat[0], lon[0])
            la = np.interp(t, *lat)
            lo = np.interp(t, *lon)
            ok = (np.abs(la) <= 90.0) & (np.abs(lo) <= 180.0)
            rec.add('gps_lat', t[ok], la[ok])
            rec.add('gps_lon', t[ok], lo[ok])
        for name in ('pitch', 'depth', 'volume'):
            if name not in rec.series:
                raise ImportError_(f'{", ".join(paths)}: no usable sensors: {name} has no '
                                   'finite values')
        return rec
    finally:
        log.close()


def _check_header(path):
    """The epoch time [s] of the header's ``fileopen_time`` (None when it has none that
    reads); raise ImportError_ for a header dbdreader would read for ever.

    dbdreader reads header lines until it has read ``num_ascii_tags`` of them, and at the
    end of the file it reads empty lines without end: a file cut inside its header, or one
    whose ``num_ascii_tags`` is missing or smaller than its own line number, hung it. A
    file that does not begin with ``dbd_label:`` is left to dbdreader to name.
    """
    from dbdreader import decompress

    def lines(fp):
        for _ in range(HEADER_LINES_MAX):
            yield fp.readline()

    try:
        with (decompress.CompressedFile(path) if decompress.is_compressed(path)
              else open(path, 'rb')) as fp:
            header = lines(fp)
            if not next(header).startswith(b'dbd_label:'):
                return None
            tags = opened = None
            for n, line in enumerate(header, start=2):
                if not line:
                    raise ImportError_(f'{path}: the log is cut short in its header (line {n}'
                                       + (f' of {tags})' if tags else ')'))
                key, _, value = line.partition(b':')
                if tags is None and key == b'num_ascii_tags':
                    try:
                        tags = int(value)
                    except ValueError:
                        tags = 0
                    if tags < n:
                        value = value.strip().decode('ascii', 'replace')
                        raise ImportError_(f'{path}: not a readable Slocum log (its header '
                                           f'says num_ascii_tags {value} in line {n})')
                if key == b'fileopen_time':
                    opened = _file_time(value)
                if tags == n:
                    return opened
    except ImportError_:
        raise
    except Exception:               # unreadable, or not lz4: dbdreader says what it is
        return None
    raise ImportError_(f'{path}: not a readable Slocum log (no end of its header in '
                       f'{HEADER_LINES_MAX} lines)')


def _file_time(value):
    """``fileopen_time`` (``Thu_Jul_24_17:03:02_2014``, the day padded with ``_``; UTC) as
    epoch seconds, or None."""
    import calendar
    import time
    words = [w for w in value.strip().decode('ascii', 'replace').split('_') if w]
    try:
        return float(calendar.timegm(time.strptime(' '.join(words), '%a %b %d %H:%M:%S %Y')))
    except (ValueError, OverflowError):
        return None


def _parameter_names(log):
    names = log.parameterNames
    if isinstance(names, dict):
        return [n for group in names.values() for n in group]
    return list(names)


def _dbd_message(exc):
    text = _one_line(exc)
    return text or type(exc).__name__


def _one_line(exc):
    return ' '.join(str(exc).split())


def read(paths, cache_dir=None, density=1025.0):
    """A :class:`Record` of the files (one .npy, or Slocum logs).

    Raises
    ------
    ImportError_
        For a missing, empty, unreadable or unusable file (one-line message).
    """
    for path in paths:
        if not os.path.exists(path):
            raise ImportError_(f'{path}: no such file')
        if os.path.isdir(path):
            raise ImportError_(f'{path}: is a folder, not a log file')
    npy = [p for p in paths if p.lower().endswith('.npy')]
    if npy:
        if len(paths) != 1:
            raise ImportError_('a gliderflight .npy array is imported on its own')
        return read_gliderflight(npy[0])
    for path in paths:
        if not path.lower().endswith(DBD_EXTENSIONS):
            raise ImportError_(f'{path}: not a Slocum binary log (.dbd, .ebd, .sbd, .tbd, '
                               '...) nor a gliderflight .npy')
    return read_slocum(paths, cache_dir, density)


# -- writing ----------------------------------------------------------------------------------
def messages(record, vehicle, ns='/glider'):
    """``(stamp_ns, order, topic, msg)`` of every message of the record, time-sorted
    (within a stamp the inputs first and the depth last)."""
    from geometry_msgs.msg import TwistWithCovarianceStamped  # noqa: F401 (type check)
    from glider_msgs.msg import Ballast, BuoyancyChange, Depth, Heading, MovingMass, Pitch
    from glider_msgs.msg import WaterDensity
    from sensor_msgs.msg import NavSatFix, NavSatStatus

    body, world = 'base_link_frd', 'map_ned'
    dv_max = vehicle.actuators.mb_max / (2.0 * vehicle.rho0)
    rho_t, rho_v = record.series['density']
    rp3 = vehicle.actuators.rp3_nominal
    out = []

    def stamp_of(t):
        return int(round(t * NS))

    def header(msg, stamp, frame):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, NS)
        msg.header.frame_id = frame
        return msg

    def each(name):
        if name in record.series:
            t, v = record.series[name]
            for ti, vi in zip(t.tolist(), v.tolist()):
                yield stamp_of(ti), ti, vi

    for s, _, v in each('pitch'):
        out.append((s, 0, ns + '/sensors/pitch',
                    header(Pitch(theta=v, variance=VARIANCE['pitch']), s, body)))
    for s, ti, v in each('volume'):
        rho = float(np.interp(ti, rho_t, rho_v))
        out.append((s, 1, ns + '/sensors/buoyancy_change',
                    header(BuoyancyChange(volume=v, variance=VARIANCE['volume']), s, body)))
        out.append((s, 2, ns + '/sensors/ballast',
                    header(Ballast(mb=rho * (dv_max - v), variance=rho ** 2 *
                                   VARIANCE['volume']), s, body)))
    for s, _, v in each('density'):
        out.append((s, 3, ns + '/sensors/density', header(WaterDensity(rho=v), s, world)))
    for s, _, v in each('rp1'):
        out.append((s, 4, ns + '/sensors/moving_mass',
                    header(MovingMass(rp1=v, rp3=rp3, variance_rp1=VARIANCE['rp1'],
                                      variance_rp3=1e-4), s, body)))
    for s, _, v in each('heading'):
        out.append((s, 5, ns + '/sensors/heading',
                    header(Heading(heading=v, variance=VARIANCE['heading']), s, body)))
    if 'gps_lat' in record.series:
        (t, la), (_, lo) = record.series['gps_lat'], record.series['gps_lon']
        for ti, a, b in zip(t.tolist(), la.tolist(), lo.tolist()):
            s = stamp_of(ti)
            fix = NavSatFix(latitude=a, longitude=b, altitude=0.0,
                            position_covariance_type=NavSatFix.COVARIANCE_TYPE_UNKNOWN)
            fix.status.status = NavSatStatus.STATUS_FIX
            fix.status.service = NavSatStatus.SERVICE_GPS
            out.append((s, 6, ns + '/sensors/gps_fix', header(fix, s, 'gps')))
    for s, _, v in each('depth'):
        out.append((s, 9, ns + '/sensors/depth',
                    header(Depth(z=v, variance=VARIANCE['depth']), s, world)))
    out.sort(key=lambda item: (item[0], item[1]))
    return out


def write_bag(record, path, vehicle, ns='/glider', overwrite=False):
    """Write the record as an MCAP bag; returns ``{topic: count}``."""
    from rclpy.serialization import serialize_message

    from glider_bag.writer import BagWriter
    from glider_ros.qos import DATA_QOS

    items = messages(record, vehicle, ns)
    counts = {}
    with BagWriter(path, overwrite=overwrite) as bag:
        for stamp, _, topic, msg in items:
            if topic not in counts:
                pkg = type(msg).__module__.split('.')[0]
                bag.add_topic(topic, f'{pkg}/msg/{type(msg).__name__}', [DATA_QOS])
                counts[topic] = 0
            bag.write(topic, serialize_message(msg), stamp, stamp)
            counts[topic] += 1
    return counts


def _utc(t):
    import datetime
    return datetime.datetime.fromtimestamp(t, datetime.timezone.utc).strftime('%Y-%m-%d %H:%M')


def main(argv=None):
    """Command line; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = parse_args(argv)
        record = read(args.files, args.cache_dir, args.density)
        from glider_dynamics import GliderError, load_vehicle, slocum_shallow_path
        try:
            vehicle = load_vehicle(args.vehicle or slocum_shallow_path())
        except GliderError as exc:
            raise ImportError_(str(exc)) from None
        if os.path.exists(args.out) and not args.overwrite:
            raise ImportError_(f'{args.out} exists (give --overwrite to replace it)')
        try:
            counts = write_bag(record, args.out, vehicle, args.ns, args.overwrite)
        except OSError as exc:
            raise ImportError_(f'cannot write {args.out}: {exc.strerror or exc}') from None
    except ImportError_ as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2
    t0, t1 = record.span()
    total = sum(counts.values())
    print(f'{PROG}: {args.out}: {total} messages over {(t1 - t0) / 3600:.2f} h '
          f'({", ".join(f"{k.rsplit(chr(47), 1)[-1]} {v}" for k, v in counts.items())})')
    if record.bad_time:
        lo, hi = (_utc(t) for t in record.time_range)
        print(f'{PROG}: left out, with a time outside {lo} to {hi} (a damaged log?): '
              + ', '.join(f'{n} {name}' for name, n in record.bad_time.items()),
              file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
