"""The acceptance figures of the box mission (issue 16) from a flight's series, shared by
the fast-time and the graph tests: cross-track per leg, the heading hold in the steady part
of each glide, the DAC estimates against the true depth average."""

import math

import numpy as np

#: The box plan's waypoints from the start (north, east) [m] (glider_control/plans/box.yaml).
BOX = [(0.0, 0.0), (1000.0, 0.0), (1000.0, 1000.0), (0.0, 1000.0), (0.0, 0.0)]
#: The steady part of a glide starts this long after the glide path [s] (the pitch
#: transition and the blend into feedback take ~60 s on the Slocum at 26 deg), and after
#: each turn: from the first BLOCK after the glide's start, or after a change of the command
#: by more than JUMP (a waypoint reached), in which the heading error's mean is within
#: SETTLED and its largest value within CAPTURED (the turn is over). The acceptance: from
#: then on every BLOCK mean within 2 deg (no overshoot, limit cycle or drift).
TRANSITION = 60.0
SETTLED = math.radians(1.0)
CAPTURED = math.radians(5.0)
JUMP = math.radians(5.0)
BLOCK = 10.0                                 # [s] the means of the heading hold


def wrap(a):
    """Angles into [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def cross_track(t, pose, t_reached, waypoints=BOX):
    """Largest true cross-track distance [m] of each leg: from the start (or the previous
    waypoint's reached time) to the time its waypoint was reached, off the straight line
    between the two waypoints."""
    out, start = [], -math.inf
    for k, end in enumerate(t_reached):
        (x0, y0), (x1, y1) = waypoints[k], waypoints[k + 1]
        sel = (t >= start) & (t <= end)
        lx, ly = x1 - x0, y1 - y0
        d = ((pose[sel, 0] - x0) * ly - (pose[sel, 1] - y0) * lx) / math.hypot(lx, ly)
        out.append(float(np.abs(d).max()))
        start = end
    return out


def cross_track_ends(t, pose, t_reached, waypoints=BOX):
    """Per leg, the signed true cross-track distance [m] (positive to starboard of the line
    between its two waypoints) at its start (the previous waypoint's reached time) and when
    its waypoint was reached: a leg starts where the previous waypoint's capture circle was
    entered, so its start offset is that capture's miss across the new leg."""
    out, start = [], -math.inf
    for k, end in enumerate(t_reached):
        (x0, y0), (x1, y1) = waypoints[k], waypoints[k + 1]
        lx, ly = x1 - x0, y1 - y0
        ends = []
        for when in (max(start, t[0]), end):
            i = min(int(np.searchsorted(t, when)), len(t) - 1)
            ends.append(float(((pose[i, 0] - x0) * ly - (pose[i, 1] - y0) * lx)
                              / math.hypot(lx, ly)))
        out.append(tuple(ends))
        start = end
    return out


def heading_hold(t, psi, psi_cmd, glides):
    """Per glide ``(t0, t1)``: ``(worst |BLOCK mean of psi - psi_cmd| [rad] of the steady
    part, its length [s], the longest turn [s])``, or None for a glide without a steady
    part (the module's constants say where it starts). Angles [rad], times [s]."""
    out = []
    err = wrap(psi - psi_cmd)
    for t0, t1 in glides:
        sel = (t >= t0) & (t < t1) & np.isfinite(psi_cmd)
        ts, e, c = t[sel], err[sel], psi_cmd[sel]
        if len(ts) < 2:
            out.append(None)
            continue
        starts = [ts[0]] + list(ts[1:][np.abs(wrap(np.diff(c))) > JUMP])
        steady = np.zeros(len(ts), bool)
        turn = 0.0
        for a, b in zip(starts, starts[1:] + [math.inf]):
            inside = np.nonzero((ts >= max(a, t0 + TRANSITION)) & (ts < b))[0]
            for i in inside:
                window = inside[(ts[inside] >= ts[i]) & (ts[inside] < ts[i] + BLOCK)]
                if ts[window[-1]] - ts[i] < BLOCK - 1.0:
                    break                           # no whole block left
                if abs(e[window].mean()) < SETTLED and np.abs(e[window]).max() < CAPTURED:
                    steady[inside[inside >= i]] = True
                    turn = max(turn, ts[i] - a)
                    break
        ts, e = ts[steady], e[steady]
        if len(ts) == 0 or ts[-1] - ts[0] < BLOCK:
            out.append(None)
            continue
        blocks = np.floor((ts - ts[0]) / BLOCK).astype(int)
        means = [float(np.mean(e[blocks == b])) for b in np.unique(blocks)[:-1]]
        out.append((max(abs(m) for m in means), float(ts[-1] - ts[0]), float(turn)))
    return out


def glides_of(legs, t_end):
    """``[(t0, t1)]`` of the dives and climbs of a flight's ``legs`` ``[(t, name, yo)]``."""
    ends = [t for t, _, _ in legs[1:]] + [t_end]
    return [(t0, t1) for (t0, name, _), t1 in zip(legs, ends) if name in ('dive', 'climb')]


# -- series of a graph run's bag ---------------------------------------------------------------
def quaternion_yaw(q):
    """Heading [rad] of unit quaternions (w, x, y, z) (map_ned -> base_link_frd)."""
    w, x, y, z = np.asarray(q).T
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def bag_series(bag, topic, fields):
    """``(stamps [s], rows, frame ids, type names)`` of ``fields`` (dotted attribute
    paths) of a bag's topic."""
    from glider_bag.reader import BagReader, decoder_for
    stamps, rows, frames, types, decode = [], [], set(), set(), None
    for msg in BagReader(bag).messages(topics={topic}):
        decode = decode or decoder_for(msg.topic)
        m = decode(msg.data)
        types.add(type(m).__name__)
        stamps.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)
        frames.add(m.header.frame_id)
        row = []
        for field in fields:
            value = m
            for part in field.split('.'):
                name, _, index = part.partition('[')
                value = getattr(value, name)
                if index:                               # e.g. twist.covariance[7]
                    value = value[int(index.rstrip(']'))]
            row.append(value)
        rows.append(row)
    return np.array(stamps), np.array(rows, dtype=float), frames, types


def held(t_from, values, t):
    """Sample and hold ``values`` stamped ``t_from`` at times ``t`` (NaN before the first)."""
    k = np.searchsorted(t_from, t, side='right') - 1
    out = values[np.maximum(k, 0)].astype(float)
    out[k < 0] = np.nan
    return out


def bag_figures(bag, speed, ns='/glider'):
    """The series of a navigating graph run's bag: ``t``, ``pose`` (truth/pose: north, east,
    down, quaternion w x y z), ``psi`` (its heading), ``psi_cmd`` (the commanded heading:
    control/course less the crab angle ``asin(c_perp / u)``, ``u = speed`` [m/s] through
    the water, from estimate/navigation's current once valid: issue 16's definition),
    ``legs`` (control/glide_path: ``(t, 'dive'|'climb'|'float', 0)``), ``tc``,
    ``current``, ``current_std`` (its standard deviations from the covariance),
    ``current_frames``, ``current_types`` (estimate/current), ``fixes``
    (sensors/position_fix stamps)."""
    t, pose, _, _ = bag_series(bag, f'{ns}/truth/pose', [
        'pose.position.x', 'pose.position.y', 'pose.position.z', 'pose.orientation.w',
        'pose.orientation.x', 'pose.orientation.y', 'pose.orientation.z'])
    tc, current, frames, types = bag_series(bag, f'{ns}/estimate/current', [
        'twist.twist.linear.x', 'twist.twist.linear.y', 'twist.covariance[0]',
        'twist.covariance[7]'])
    current, current_std = current[:, :2], np.sqrt(current[:, 2:])
    tg, glide, _, _ = bag_series(bag, f'{ns}/control/glide_path', ['xi_d', 'mode'])
    tk, course, _, _ = bag_series(bag, f'{ns}/control/course', ['course', 'active'])
    tn, navc, _, _ = bag_series(bag, f'{ns}/estimate/navigation',
                                ['current_x', 'current_y', 'current_valid'])
    tf, _, _, _ = bag_series(bag, f'{ns}/sensors/position_fix', ['x'])
    chi = held(tk, np.where(course[:, 1] > 0, course[:, 0], np.nan), t)
    c = held(tn, navc, t)
    across = -c[:, 0] * np.sin(chi) + c[:, 1] * np.cos(chi)
    crab = np.where(c[:, 2] > 0, -np.arcsin(np.clip(across / speed, -1.0, 1.0)), 0.0)
    legs = [(s, 'float' if mode else ('dive' if xi < 0 else 'climb'), 0)
            for s, (xi, mode) in zip(tg, glide)]
    return dict(t=t, pose=pose, psi=quaternion_yaw(pose[:, 3:7]), psi_cmd=chi + crab,
                legs=legs, tc=tc, current=current, current_std=current_std,
                current_frames=frames,
                current_types=types, fixes=tf)
