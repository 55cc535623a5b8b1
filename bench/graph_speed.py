"""Benchmark 2: speed of the full lockstep node graph, as processes and composed.

Simulator, observer and controller, started with the launcher under /glider on simulated
time with their shipped configs (the demo's, without the monitor), on a DDS domain of their
own, fly the section IV experiment in lockstep at the 0.1 s step (10 Hz sensors and
control; per step: /clock, four sensor messages, lockstep/step and truth/state from the
simulator, one estimate and one velocity from the observer, one command from the
controller). The same graph in three layouts (glider_bringup.layout), measured side by side:

- ``separate``: each node in a process of its own (``graph_rtf``);
- ``onboard``: observer and controller composed in one process, the simulator in its own
  (``graph_rtf_onboard_composed``);
- ``all``: the three in one process on one executor (``graph_rtf_all_composed``);

and, with the MCAP recorder of glider_bag (when it is built) recording every topic, the
separate and the all-composed layouts (``graph_rtf_recorder``,
``graph_rtf_all_composed_recorder``).
Real-time factor = simulated seconds / wall seconds from the start of the lockstep (the
simulator's own measure; process start-up and discovery are not counted).

Compared in the same run (full mode): the separate graph spinning rclpy's
SingleThreadedExecutor instead of the nodes' EventsExecutor (``GLIDER_EXECUTOR=rclpy``). The
runs of the configurations are interleaved; every figure is the median over the repeats.
The CPU time each process used during the lockstep (from /proc) gives the cost per step,
and a ping-pong of estimate/state's message gives the per-message floor between two
processes and within one. What bounds each layout is profiled with py-spy by
``python -m bench.graph_profile`` (docs/performance.md).
"""

import sys
import tempfile
from pathlib import Path

from bench.benchlib import (
    REPO, fly, fmt, has_package, json_line, launcher, median, ros_env, spread)

#: Simulated seconds per run and repeats.
SIZES = {'full': (3600.0, 3), 'quick': (30.0, 3), 'smoke': (3.0, 1)}
#: The configurations: key -> (layout, recorder). The recorder ones only when glider_bag
#: is built.
CONFIGS = {
    'separate': ('none', False),
    'onboard': ('onboard', False),
    'all': ('all', False),
    'separate_recorder': ('none', True),
    'all_recorder': ('all', True),
}
#: Results-file key of each configuration.
KEY_OF = {'separate': 'graph_rtf', 'onboard': 'graph_rtf_onboard_composed',
          'all': 'graph_rtf_all_composed', 'separate_recorder': 'graph_rtf_recorder',
          'all_recorder': 'graph_rtf_all_composed_recorder'}
#: Target of each key (the issue's).
TARGETS = {'graph_rtf': 50, 'graph_rtf_onboard_composed': 80, 'graph_rtf_all_composed': 150}
#: Simulated seconds of the configurations that fly less in full mode (slower or
#: secondary).
SHORTER = {'full': {'rclpy_executor': 600.0, 'separate_recorder': 600.0,
                    'all_recorder': 600.0}}
#: Round trips of the ping-pong (messaging floor): per executor between two processes, and
#: within one process (the ``local`` role).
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


def ping_pong(count, executor, out_dir, local=False):
    """Round trips of estimate/state's message between two processes (bench/nodes/
    pingpong.py), or within one (``local``), with the given executor; the ``pingpong``
    record of the ping side."""
    env = {'GLIDER_EXECUTOR': executor}
    if local:
        specs = [launcher.CommandSpec([sys.executable, str(PINGPONG_SCRIPT), 'local',
                                       str(count)], name='ping', env=env)]
    else:
        specs = [launcher.CommandSpec([sys.executable, str(PINGPONG_SCRIPT), 'pong'],
                                      name='pong', env=env),
                 launcher.CommandSpec([sys.executable, str(PINGPONG_SCRIPT), 'ping',
                                       str(count)], name='ping', env=env)]
    group = launcher.LaunchGroup(specs, env=ros_env(), log_dir=out_dir, stop_timeout=5.0,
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


def _floor(records):
    """Medians of ping-pong records. CPU per message: of the ping process per round trip
    (one publication and one delivery) between processes; of the one process per half
    round trip (both ends publish and take) within one."""
    return {'round_trips_per_s': median(p['round_trips_per_s'] for p in records),
            'us_per_round_trip': median(p['us_per_round_trip'] for p in records),
            'cpu_us_per_message': median(
                p['ping_cpu_s'] / p['round_trips'] / (2 if p.get('local') else 1) * 1e6
                for p in records)}


def run(mode):
    duration, repeats = SIZES[mode]
    recorder = has_package('glider_bag')
    configs = {name: dict(compose=layout, recorder=rec)
               for name, (layout, rec) in CONFIGS.items() if recorder or not rec}
    if mode == 'full':
        configs['rclpy_executor'] = dict(compose='none', recorder=False, executor='rclpy')
    durations = {name: SHORTER.get(mode, {}).get(name, duration) for name in configs}
    runs = {name: [] for name in configs}
    with tempfile.TemporaryDirectory(prefix='bench-graph-') as tmp:
        for r in range(repeats):
            for name, kwargs in configs.items():
                runs[name].append(fly(durations[name], Path(tmp) / f'{name}-{r}', **kwargs))
        count, executors = PINGPONG[mode]
        pings = {}
        for executor in executors:
            pings[executor] = [ping_pong(count, executor, Path(tmp) / f'ping-{executor}-{r}')
                               for r in range(min(repeats, 3))]
        pings['events_in_process'] = [
            ping_pong(count, 'events', Path(tmp) / f'ping-local-{r}', local=True)
            for r in range(min(repeats, 3))]
    summary = {name: _summary(runs[name], durations[name]) for name in configs}
    floor = {ex: _floor(rec) for ex, rec in pings.items()}
    keys = {KEY_OF[name]: summary[name]['rtf'] for name in configs if name in KEY_OF}
    keys.setdefault('graph_rtf_recorder', None)
    keys.setdefault('graph_rtf_all_composed_recorder', None)
    details = {'configs': summary, 'repeats': repeats, 'recorder_built': recorder,
               'messages_per_step': MESSAGES_PER_STEP,
               'layouts': {name: runs[name][0]['processes'] for name in configs}}
    rows = []

    def what(name):
        d = durations[name]
        return f'{d / 3600:g} h' if d >= 3600 else f'{d:g} s'

    labels = {'separate': 'separate processes', 'onboard': 'observer+controller composed',
              'all': 'all composed in one process',
              'separate_recorder': 'separate processes, with recorder',
              'all_recorder': 'all composed, with recorder'}
    for name, label in labels.items():
        if name not in summary:
            continue
        s = summary[name]
        key = KEY_OF[name]
        target = f'; target >= {TARGETS[key]}' if key in TARGETS else ''
        cpu = sum(s['cpu_ms_per_step'].values())
        rows.append((f'graph: real-time factor ({label})', fmt(s['rtf']),
                     f'{what(name)} simulated, {s["ms_per_step"]:.2f} ms/step, '
                     f'{cpu:.2f} ms CPU/step in {len(s["cpu_ms_per_step"])} process(es)'
                     f'{target}'))
    if not recorder:
        rows.append(('graph: real-time factor (with recorder)', 'n/a',
                     'glider_bag is not built here: the recorder benchmark plugs in when it is'))
    rec = [r['recorded'] for r in runs.get('separate_recorder', []) if r['recorded']]
    if rec:
        size = median(x['bytes'] for x in rec)
        msgs = median(x['messages'] for x in rec)
        d = durations['separate_recorder']
        details['recorder_bag'] = {'bytes': size, 'messages': msgs,
                                   'bytes_per_sim_hour': size * 3600.0 / d,
                                   'messages_per_step': msgs / summary['separate_recorder']
                                   ['steps']}
        keys['recorder_bytes_per_sim_hour'] = size * 3600.0 / d
    s = summary['separate']
    if 'rclpy_executor' in summary:
        base = summary['rclpy_executor']
        details['events_vs_rclpy_executor'] = s['rtf'] / base['rtf']
        rows.append(('graph: EventsExecutor / rclpy executor speed',
                     fmt(s['rtf'] / base['rtf']),
                     f'rclpy SingleThreadedExecutor: real-time factor {fmt(base["rtf"])} '
                     f'({base["sim_s"]:g} s simulated, separate processes)'))
    for name in ('separate', 'onboard', 'all'):
        cpu = summary[name]['cpu_ms_per_step']
        rows.append((f'graph: CPU per step ({name})', f'{sum(cpu.values()):.2f} ms',
                     ', '.join(f'{k} {v:.2f}' for k, v in cpu.items())))
    total_cpu = sum(s['cpu_ms_per_step'].values())
    lean, local = floor['events'], floor['events_in_process']
    floor_ms = MESSAGE_PAIRS_PER_STEP * lean['cpu_us_per_message'] / 1e3
    details['messaging_floor'] = dict(floor, message_pairs_per_step=MESSAGE_PAIRS_PER_STEP,
                                      cpu_ms_per_step_for_messages=floor_ms,
                                      share_of_graph_cpu=floor_ms / total_cpu)
    rows.append(('graph: message round trip (ping-pong)', f'{lean["us_per_round_trip"]:.0f} us',
                 f'{fmt(lean["round_trips_per_s"])}/s, {lean["cpu_us_per_message"]:.0f} us CPU '
                 'per message (publish + deliver) on each side, EventsExecutor'
                 + (f'; rclpy executor {floor["rclpy"]["us_per_round_trip"]:.0f} us'
                    if 'rclpy' in floor else '')))
    rows.append(('graph: message round trip in one process',
                 f'{local["us_per_round_trip"]:.0f} us',
                 f'{fmt(local["round_trips_per_s"])}/s, {local["cpu_us_per_message"]:.0f} us CPU '
                 'per message (publish, take, dispatch: half a round trip), both ends on one '
                 'EventsExecutor'))
    rows.append(('graph: messaging floor per step', f'{floor_ms:.2f} ms CPU',
                 f'{MESSAGE_PAIRS_PER_STEP} messages x {lean["cpu_us_per_message"]:.0f} us = '
                 f'{100 * floor_ms / total_cpu:.0f} % of the separate graph\'s CPU per step; '
                 f'in one process {MESSAGE_PAIRS_PER_STEP} x '
                 f'{local["cpu_us_per_message"]:.0f} us = '
                 f'{MESSAGE_PAIRS_PER_STEP * local["cpu_us_per_message"] / 1e3:.2f} ms'))
    # Each step is a chain of three deliveries, one after another: sensors to the observer,
    # the estimate to the controller, the command to the simulator.
    chain_ms = 3 * lean['us_per_round_trip'] / 2 / 1e3
    details['chain_floor_ms'] = chain_ms
    rows.append(('graph: lockstep chain floor per step', f'{chain_ms:.2f} ms',
                 f'3 one-way deliveries (simulator -> observer -> controller -> simulator) x '
                 f'{lean["us_per_round_trip"] / 2:.0f} us: at most {100.0 / chain_ms:.0f}x real '
                 'time before any work or the step\'s other messages (separate processes)'))
    notes = [f'graph: median of {repeats} runs per configuration, interleaved; real-time '
             'factor from the start of the lockstep to the end (start-up not counted).']
    if duration < 3600:
        notes.append(f'graph: {mode} mode flies {duration:g} s of simulated time per run, not '
                     '1 h.')
    return {'keys': keys, 'rows': rows, 'details': details, 'notes': notes}
