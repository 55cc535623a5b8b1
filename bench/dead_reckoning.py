"""Benchmark 5: horizontal dead reckoning of the observer against the Slocum/Spray method.

Underwater, a glider's horizontal position x is dead-reckoned. Operational Slocum and
Spray gliders use the measured pitch, an assumed constant angle of attack and the depth
rate from the pressure sensor; the paper's point is that a model-based observer estimates
the velocity instead. Both are judged on the same simulated runs:

* ``transition``: the section IV experiment (ROGUE from the steady 45 deg glide, LQR for
  the 30 deg glide switched on at 5 s), the simulator's actuator noise on;
* ``mismatch``: the same with the true vehicle 20 % off the vehicle file the observer and
  controller assume (simulator ``mismatch.K_D: 1.2``, ``mismatch.K_L: 0.8``,
  ``mismatch.added_mass: 1.2``) and the actuator errors on (``actuator.bias`` as below,
  ``actuator.noise`` as shipped).

The runs use the ROS-free cores in-process, built by their configs (SimulatorConfig,
ObserverConfig, ControllerConfig ``from_parameters``) from the shipped parameter files with
the sawtooth mission's onboard settings (observer.yaml and controller.yaml, then
glider_control's sawtooth.yaml: the ``extended`` observer with state noise on v1 and v3,
integral action, the LQR on from t = 0), and called in the lockstep order of the graph (per
step: the due sensors measured and fused in the simulator's publication order, one command
per step set on the observer clipped to the limits as the observer node does, the plant
advanced with it). The controller flies on the true state (``feedback: truth``, a graph
configuration of the nodes), so that the flown trajectory does not depend on the estimator
being judged and both methods see the same run. (With estimate feedback:
``*_estimate_feedback`` in the full mode.) The simulator's GPS fixes at the surface are on
as shipped (1 Hz while shallower than 0.5 m: the first seconds of the dive from the
surface); the observers apply them as the observer node does and the Slocum method restarts
from them, so both start from the same fixes and the errors after that are the dead
reckoning's.

(a) Observer: its x estimate, which is the integral of its velocity estimate between fixes
    (x is never measured underwater). Three tunings: ``mission`` (the one reported as
    ``dr_error_observer_m``: the observer exactly as the sawtooth mission ships it),
    ``default`` (observer.yaml alone, for the matched section IV experiment: the linear
    model, no state noise) and ``model_noise_0.01`` (the mission's with more state noise);
    the full mode adds a sweep.
(b) Slocum/Spray (``glider_estimator.dead_reckoning``, also the campaigns' metric):
    x_k = x_(k-1) + dx with dx/dt = -(dz/dt) / tan(theta - alpha_assumed): z positive down
    and the glide angle xi = theta - alpha negative downward (the paper's conventions:
    dz/dt = -V sin(xi), dx/dt = V cos(xi)); theta from the pitch sensor
    (mean of the two samples of the interval), dz from successive depth-sensor samples,
    alpha_assumed the angle of attack of the design glide of the vehicle file (the 30 deg,
    0.30 m/s glide of the observer's glide path), which an operator would configure.

Reported: the error of x after 30 min (final) and its RMS over the run, for both.
"""

import math
import multiprocessing

import numpy as np

from bench.benchlib import config, median, node_parameters

SIZES = {'full': 1800.0, 'quick': 1800.0, 'smoke': 30.0}
SEEDS = {'full': (1, 2, 3), 'quick': (1,), 'smoke': (1,)}
MISMATCH = {'K_D': 1.2, 'K_L': 0.8, 'added_mass': 1.2}
#: Actuator bias of the mismatch run (u1 [N], u3 [N], u4 [kg/s]): one noise std each.
MISMATCH_BIAS = [0.001, 0.001, 1e-5]
MORE_NOISE = 0.01
SWEEP = (0.001, 0.002, 0.005)


#: Parameter files of each node (package, file) in the order the sawtooth mission gives
#: them (observer.yaml then sawtooth.yaml, controller.yaml then sawtooth.yaml).
FILES = {'simulator': [('glider_sim', 'simulator.yaml')],
         'observer': [('glider_estimator', 'observer.yaml'),
                      ('glider_control', 'sawtooth.yaml')],
         'controller': [('glider_control', 'controller.yaml'),
                        ('glider_control', 'sawtooth.yaml')]}


def _params(node, overrides=(), files=None):
    return node_parameters([config(*f) for f in (FILES[node] if files is None else files)],
                           node, overrides)


def mission_state_noise():
    """The observer's state noise on v1 and v3 in the sawtooth mission's settings
    (glider_control's config/sawtooth.yaml)."""
    noise = _params('observer')['state_noise']
    return {'v1': float(noise[4]), 'v3': float(noise[5])}


def tunings(mode):
    """The observers judged: ``mission`` (as the sawtooth ships it), ``default`` (observer.yaml
    alone: the linear model without state noise, for the matched section IV experiment) and
    more state noise on v1 and v3; ``{name: (files, state-noise overrides)}``."""
    out = {'mission': (None, {}), 'default': (FILES['observer'][:1], {}),
           f'model_noise_{MORE_NOISE:g}': (None, {'v1': MORE_NOISE, 'v3': MORE_NOISE})}
    if mode == 'full':
        out.update({f'model_noise_{q:g}': (None, {'v1': q, 'v3': q}) for q in SWEEP})
    return out


def build(scenario, observer_tunings):
    """The simulator, the observers and the controller of one scenario, built by their
    configs from the shipped parameter files with the sawtooth mission's onboard settings
    (glider_control's sawtooth.yaml: the extended observer with state noise, integral
    action), as the nodes build them."""
    from glider_control.config import ControllerConfig
    from glider_dynamics import STATE_NAMES
    from glider_estimator.config import ObserverConfig
    from glider_sim.config import SimulatorConfig

    sim_over = [f'seed:={scenario.get("seed", 1)}',
                f'lockstep.feedback:={scenario["feedback"]}']
    if scenario['mismatch']:
        sim_over += [f'mismatch.{k}:={v!r}' for k, v in MISMATCH.items()]
        sim_over.append(f'actuator.bias:={MISMATCH_BIAS!r}')
    sim = SimulatorConfig.from_parameters(_params('simulator', sim_over), strict=True).build()
    observers, glide = {}, None
    for name, (files, noise) in observer_tunings.items():
        op = _params('observer', files=files)
        state_noise = list(op.get('state_noise', [0.0] * len(STATE_NAMES)))
        for key, value in noise.items():
            state_noise[STATE_NAMES.index(key)] = value
        cfg = ObserverConfig.from_parameters(
            _params('observer', [f'state_noise:={state_noise!r}'], files), strict=True)
        observers[name] = cfg.build()
        glide = glide or cfg.glide
    ctl = ControllerConfig.from_parameters(
        _params('controller', [f'feedback:={scenario["feedback"]}']), strict=True).build()
    return sim, observers, ctl, ctl.vehicle, glide


def fly(scenario, duration, observer_tunings):
    """One run; returns the errors of every observer and of the Slocum method."""
    from glider_dynamics import IX
    from glider_estimator.dead_reckoning import ConstantAoaDeadReckoning
    sim, observers, ctl, assumed, eq = build(scenario, observer_tunings)
    lim = assumed.actuators
    bounds = np.array([lim.u1_max, lim.u3_max, lim.u4_max])
    alpha_assumed = eq.alpha
    truth_feedback = scenario['feedback'] == 'truth'
    n = int(round(duration * 1e9 / sim.step_ns))
    x_true = np.empty(n + 1)
    x_obs = {name: np.empty(n + 1) for name in observers}
    x_slocum = np.empty(n + 1)
    slocum = ConstantAoaDeadReckoning(alpha_assumed)
    diverged = None
    fixes = []
    fixes_applied = 0
    u = np.zeros(3)
    control_obs = next(iter(observers.values()))
    for k in range(n + 1):
        t = sim.t_ns
        due = sim.sensors_due()
        if fixes and due:
            # The GPS fixes at the surface (the shipped simulator's, while shallow): the
            # observers apply them before their next measurement, as the observer node
            # does, and the Slocum method restarts from them.
            for _, x, var in fixes:
                for obs in observers.values():
                    obs.reset_x(x, var)
                slocum.fix(x)
                fixes_applied += 1
            fixes = []
        for name in due:
            z, R = sim.measure(name)
            for obs in observers.values():
                obs.update(t, name, z, R)
            if name == 'pitch':
                slocum.pitch(z[0])
            elif name == 'depth':
                slocum.depth(z[0])
        found = sim.position_fix()
        if found is not None:
            fixes.append((t, *found))
        if truth_feedback or due:           # one command per step, as in the lockstep
            u, _ = ctl.command(t, sim.state if truth_feedback else control_obs.x)
            for obs in observers.values():
                obs.set_input(t, np.clip(u, -bounds, bounds))
        x_true[k] = sim.state[IX['x']]
        for name, obs in observers.items():
            x_obs[name][k] = obs.x[IX['x']]
        x_slocum[k] = slocum.x
        if not np.all(np.isfinite(sim.state)) or abs(sim.state[IX['theta']]) > 2 * math.pi:
            diverged = k * sim.step_ns / 1e9
            break
        if k == n:
            break
        sim.set_command(u)
        sim.advance()
    m = k + 1

    def errors(est):
        e = est[:m] - x_true[:m]
        return {'final_m': float(abs(e[-1])), 'final_signed_m': float(e[-1]),
                'rms_m': float(np.sqrt(np.mean(e ** 2)))}
    s = sim.state
    return {
        'scenario': scenario, 'duration_s': (m - 1) * sim.step_ns / 1e9, 'diverged_at_s': diverged,
        'x_travelled_m': float(x_true[m - 1]), 'fixes': fixes_applied,
        'alpha_true_deg': math.degrees(math.atan2(s[IX['v3']], s[IX['v1']])),
        'alpha_assumed_deg': math.degrees(alpha_assumed),
        'glide_angle_deg': math.degrees(s[IX['theta']] - math.atan2(s[IX['v3']], s[IX['v1']])),
        'observer': {name: errors(x) for name, x in x_obs.items()},
        'slocum': errors(x_slocum),
    }


def _fly(job):
    return fly(*job)


def _median_run(results):
    """The errors of a scenario flown with several seeds: medians over the seeds (the
    per-seed runs kept under ``seeds``)."""
    out = dict(results[0])
    if len(results) > 1:
        for key in ('x_travelled_m', 'alpha_true_deg', 'glide_angle_deg'):
            out[key] = median(r[key] for r in results)
        out['observer'] = {name: {k: median(r['observer'][name][k] for r in results)
                                  for k in results[0]['observer'][name]}
                           for name in results[0]['observer']}
        out['slocum'] = {k: median(r['slocum'][k] for r in results) for k in results[0]['slocum']}
    out['seeds'] = [{'seed': r['scenario'].get('seed'), 'observer': r['observer'],
                     'slocum': r['slocum']} for r in results]
    return out


def run(mode):
    duration = SIZES[mode]
    seeds = SEEDS[mode]
    mission = mission_state_noise()
    observers = tunings(mode)
    jobs = []
    for seed in seeds:
        for name, mismatch in (('mismatch', True), ('transition', False)):
            jobs.append((name, ({'mismatch': mismatch, 'feedback': 'truth', 'seed': seed},
                                duration, observers)))
    if mode == 'full':
        for name, mismatch in (('transition_estimate_feedback', False),
                               ('mismatch_estimate_feedback', True)):
            jobs.append((name, ({'mismatch': mismatch, 'feedback': 'estimate',
                                 'seed': seeds[0]}, duration,
                                {'default': observers['default']})))
    if mode == 'smoke':
        results = [fly(*job) for _, job in jobs]
    else:
        ctx = multiprocessing.get_context('spawn')
        with ctx.Pool(2) as pool:
            results = pool.map(_fly, [job for _, job in jobs])
    by_name = {}
    for (name, _), result in zip(jobs, results):
        by_name.setdefault(name, []).append(result)
    runs = {name: _median_run(results) for name, results in by_name.items()}

    mis = runs['mismatch']
    keys = {'dr_error_observer_m': mis['observer']['mission']['final_m'],
            'dr_error_slocum_m': mis['slocum']['final_m']}
    minutes = duration / 60.0
    rows = []
    for name in ('mismatch', 'transition'):
        r = runs[name]
        label = 'mismatch run' if name == 'mismatch' else '45->30 transition'
        for tuning in r['observer']:
            o = r['observer'][tuning]
            rows.append((f'DR {label}: observer ({tuning})', f'{o["final_m"]:.2f} m',
                         f'x error after {minutes:g} min; RMS {o["rms_m"]:.2f} m'))
        sl = r['slocum']
        rows.append((f'DR {label}: Slocum/Spray method', f'{sl["final_m"]:.2f} m',
                     f'RMS {sl["rms_m"]:.2f} m; alpha assumed {r["alpha_assumed_deg"]:.2f} deg, '
                     f'true {r["alpha_true_deg"]:.2f} deg; {r["x_travelled_m"]:.0f} m flown'))
    ratio = keys['dr_error_observer_m'] / keys['dr_error_slocum_m'] \
        if keys['dr_error_slocum_m'] > 0 else math.inf
    rows.append(('DR mismatch run: observer / Slocum error', f'{ratio:.3f}', 'target <= 1/3'))
    for name in ('transition_estimate_feedback', 'mismatch_estimate_feedback'):
        if name in runs:
            r = runs[name]
            o = r['observer']['default']
            state = (f'lost the vehicle at t = {r["diverged_at_s"]:.1f} s'
                     if r['diverged_at_s'] is not None else
                     f'observer {o["final_m"]:.2f} m, Slocum {r["slocum"]["final_m"]:.2f} m')
            rows.append((f'DR {name.replace("_", " ")}', state,
                         'controller on the default observer\'s estimate'))
    details = {'runs': runs, 'mission_state_noise': mission, 'mismatch': MISMATCH,
               'mismatch_bias': MISMATCH_BIAS, 'ratio': ratio}
    notes = [f'DR: ROS-free cores in-process, {minutes:g} min per run, controller on the true '
             f'state; medians over {len(seeds)} noise seed(s). dr_error_observer_m is the '
             f'"mission" observer: state_noise v1 = {mission["v1"]:g}, v3 = {mission["v3"]:g} '
             'm/s/sqrt(s), as the sawtooth mission ships it (glider_control sawtooth.yaml); '
             '"default" is observer.yaml (no model noise, for the matched experiment).']
    return {'keys': keys, 'rows': rows, 'details': details, 'notes': notes}
