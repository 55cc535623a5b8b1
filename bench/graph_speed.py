"""Benchmark 2: speed of the full lockstep node graph.

Simulator, observer, controller and (when glider_bag is built) the MCAP recorder run as
separate processes, started with the launcher under /glider on simulated time with their
shipped configs (the demo's, without the monitor), on a DDS domain of their own. The
simulator flies the section IV experiment in lockstep at its 0.1 s step (10 Hz sensors and
control; per step: /clock, four sensor messages, lockstep/step and truth/state from the
simulator, one estimate and one velocity from the observer, one command from the
controller).
Real-time factor = simulated seconds / wall seconds from the start of the lockstep (the
simulator's own measure; process start-up and discovery are not counted).

Compared in the same run: the graph without the recorder, and (full and quick modes) the
graph without the recorder spinning rclpy's SingleThreadedExecutor instead of the nodes'
EventsExecutor (``GLIDER_EXECUTOR=rclpy``). The runs of the configurations are interleaved;
every figure is the median over the repeats. The CPU time each process used during the
lockstep (from /proc) gives the cost per step.
"""

import sys
import tempfile
from pathlib import Path

from benchlib import (
    REPO, fly, fmt, has_package, json_line, launch_nodes, median, ros_env, spread)

#: Simulated seconds per run and repeats.
SIZES = {'full': (3600.0, 3), 'quick': (30.0, 3), 'smoke': (3.0, 1)}
#: The rclpy-executor baseline (full mode only) flies less: it is slower.
BASELINE_DURATION = {'full': 600.0}
#: Round trips of the ping-pong (messaging floor) per executor.
PINGPONG = {'full': (5000, ('events', 'rclpy')), 'quick': (3000, ('events',)),
            'smoke': (200, ('events',))}
PINGPONG_SCRIPT = REPO / 'bench' / 'nodes' / 'pingpong.py'
#: Message operations per step (estimate feedback, no recorder): 10 publications (the
#: simulator's /clock, 4 sensors, lockstep/step and truth; the observer's estimate and
#: velocity; the controller's command) and 11 deliveries to the nodes' callbacks (the
#: observer takes 4 sensors, the step, the command and /clock; the controller the estimate
#: and /clock; the simulator the command).
MESSAGE_PAIRS_PER_STEP = 10
#: Messages per step on the topics, as the nodes publish them (estimate feedback).
MESSAGES_PER_STEP = {'/clock': 1, 'sensors/*': 4, 'lockstep/step': 1, 'truth/state': 1,
                     'estimate/state': 1, 'estimate/velocity': 1, 'control/command': 1}


def _summary(runs, duration):
    rtf = [r['finished']['real_time_factor'] for r in runs]
    steps = runs[0]['finished']['steps']
    cpu = {}
    for name in runs[0]['cpu_s']:
        cpu[name] = median(r['cpu_s'].get(name, 0.0) for r in runs) / steps * 1e3
    return {'rtf': median(rtf), 'rtf_runs': rtf, 'rtf_range': spread(rtf),
            'sim_s': duration, 'steps': steps,
            'wall_s': median(r['finished']['wall_s'] for r in runs),
            'ms_per_step': median(r['finished']['wall_s'] for r in runs) / steps * 1e3,
            'cpu_ms_per_step': cpu,
            'latency_ms': median(r['finished']['latency_ms'].get('p50', 0.0) for r in runs),
            'clean_stop': all(r['clean'] for r in runs)}


def ping_pong(count, executor, out_dir):
    """Round trips of estimate/state's message between two processes (bench/nodes/
    pingpong.py) with the given executor; the ``pingpong`` record of the ping side."""
    env = {'GLIDER_EXECUTOR': executor}
    specs = [launch_nodes.CommandSpec([sys.executable, str(PINGPONG_SCRIPT), 'pong'],
                                      name='pong', env=env),
             launch_nodes.CommandSpec([sys.executable, str(PINGPONG_SCRIPT), 'ping',
                                       str(count)], name='ping', env=env)]
    group = launch_nodes.LaunchGroup(specs, env=ros_env(), log_dir=out_dir, stop_timeout=5.0,
                                     echo=lambda line: None)
    try:
        group.start()
        code = group.wait_for_exit('ping', timeout=120.0 + count / 100.0)
    finally:
        group.stop()
    record = json_line(group.output('ping'), 'pingpong')
    if code != 0 or record is None:
        raise RuntimeError(f'ping-pong failed ({code}): {group.output("ping")[-1000:]}')
    return record


def run(mode):
    duration, repeats = SIZES[mode]
    recorder = has_package('glider_bag')
    configs = {'no_recorder': dict(recorder=False)}
    if recorder:
        configs['recorder'] = dict(recorder=True)
    if mode in BASELINE_DURATION:
        configs['rclpy_executor'] = dict(recorder=False, executor='rclpy')
    runs = {name: [] for name in configs}
    with tempfile.TemporaryDirectory(prefix='bench-graph-') as tmp:
        for r in range(repeats):
            for name, kwargs in configs.items():
                d = BASELINE_DURATION[mode] if name == 'rclpy_executor' else duration
                runs[name].append(fly(d, Path(tmp) / f'{name}-{r}', **kwargs))
        count, executors = PINGPONG[mode]
        pings = {}
        for executor in executors:
            pings[executor] = [ping_pong(count, executor, Path(tmp) / f'ping-{executor}-{r}')
                               for r in range(min(repeats, 3))]
    summary = {name: _summary(runs[name], BASELINE_DURATION[mode]
                              if name == 'rclpy_executor' else duration)
               for name in configs}
    floor = {ex: {'round_trips_per_s': median(p['round_trips_per_s'] for p in rec),
                  'us_per_round_trip': median(p['us_per_round_trip'] for p in rec),
                  'cpu_us_per_message': median(p['ping_cpu_s'] / p['round_trips'] * 1e6
                                               for p in rec)}
             for ex, rec in pings.items()}
    keys = {'graph_rtf_no_recorder': summary['no_recorder']['rtf']}
    keys['graph_rtf'] = summary['recorder']['rtf'] if recorder else None
    details = {'configs': summary, 'repeats': repeats, 'recorder_built': recorder,
               'messages_per_step': MESSAGES_PER_STEP}
    rows = []
    what = f'{duration / 3600:g} h' if duration >= 3600 else f'{duration:g} s'
    if recorder:
        s = summary['recorder']
        rows.append(('graph: real-time factor (with recorder)', fmt(keys['graph_rtf']),
                     f'{what} simulated, {s["ms_per_step"]:.2f} ms/step; target >= 100'))
        rec = [r['recorded'] for r in runs['recorder'] if r['recorded']]
        if rec:
            size = median(x['bytes'] for x in rec)
            msgs = median(x['messages'] for x in rec)
            details['recorder_bag'] = {'bytes': size, 'messages': msgs,
                                       'bytes_per_sim_hour': size * 3600.0 / duration,
                                       'messages_per_step': msgs / summary['recorder']['steps']}
            keys['recorder_bytes_per_sim_hour'] = size * 3600.0 / duration
    else:
        rows.append(('graph: real-time factor (with recorder)', 'n/a',
                     'glider_bag is not built here: the recorder benchmark plugs in when it is'))
    s = summary['no_recorder']
    rows.append(('graph: real-time factor (no recorder)', fmt(keys['graph_rtf_no_recorder']),
                 f'{what} simulated, {s["ms_per_step"]:.2f} ms/step'))
    if 'rclpy_executor' in summary:
        base = summary['rclpy_executor']
        details['events_vs_rclpy_executor'] = s['rtf'] / base['rtf']
        rows.append(('graph: EventsExecutor / rclpy executor speed', fmt(s['rtf'] / base['rtf']),
                     f'rclpy SingleThreadedExecutor: real-time factor {fmt(base["rtf"])} '
                     f'({base["sim_s"]:g} s simulated)'))
    cpu = ', '.join(f'{k} {v:.2f}' for k, v in s['cpu_ms_per_step'].items())
    total_cpu = sum(s['cpu_ms_per_step'].values())
    rows.append(('graph: CPU per step (no recorder)', f'{total_cpu:.2f} ms', cpu))
    lean = floor['events']
    floor_ms = MESSAGE_PAIRS_PER_STEP * lean['cpu_us_per_message'] / 1e3
    details['messaging_floor'] = dict(floor, message_pairs_per_step=MESSAGE_PAIRS_PER_STEP,
                                      cpu_ms_per_step_for_messages=floor_ms,
                                      share_of_graph_cpu=floor_ms / total_cpu)
    rows.append(('graph: message round trip (ping-pong)', f'{lean["us_per_round_trip"]:.0f} us',
                 f'{fmt(lean["round_trips_per_s"])}/s, {lean["cpu_us_per_message"]:.0f} us CPU '
                 'per message (publish + deliver) on each side, EventsExecutor'
                 + (f'; rclpy executor {floor["rclpy"]["us_per_round_trip"]:.0f} us'
                    if 'rclpy' in floor else '')))
    rows.append(('graph: messaging floor per step', f'{floor_ms:.2f} ms CPU',
                 f'{MESSAGE_PAIRS_PER_STEP} messages x {lean["cpu_us_per_message"]:.0f} us = '
                 f'{100 * floor_ms / total_cpu:.0f} % of the graph\'s CPU per step'))
    # Each step is a chain of three deliveries, one after another: sensors to the observer,
    # the estimate to the controller, the command to the simulator.
    chain_ms = 3 * lean['us_per_round_trip'] / 2 / 1e3
    details['chain_floor_ms'] = chain_ms
    rows.append(('graph: lockstep chain floor per step', f'{chain_ms:.2f} ms',
                 f'3 one-way deliveries (simulator -> observer -> controller -> simulator) x '
                 f'{lean["us_per_round_trip"] / 2:.0f} us: at most {100.0 / chain_ms:.0f}x real '
                 'time before any work or the step\'s other messages'))
    notes = [f'graph: median of {repeats} runs per configuration, interleaved; real-time '
             'factor from the start of the lockstep to the end (start-up not counted).']
    if duration < 3600:
        notes.append(f'graph: {mode} mode flies {duration:g} s of simulated time per run, not '
                     '1 h.')
    return {'keys': keys, 'rows': rows, 'details': details, 'notes': notes}
