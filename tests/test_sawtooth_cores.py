"""The sawtooth mission flown in fast time (glider_sim.fast_time): the ROS-free cores built
by their configs from the shipped parameter files with the sawtooth settings (what the
``sawtooth_flight`` fixture launches), called in the lockstep order of the graph (the trajectory
equals the graph's bit for bit: tests/test_fast_time.py). A 3-yo run takes seconds instead
of the graph's ~2 min, so several seeds fit.
"""

import numpy as np
import pytest

from glider_dynamics import IX, rogue
from test_mission import OVERSHOOT, PLAN, check_legs

#: +-20 % between the true vehicle and the vehicle file: drag, pitch moment and added mass
#: 20 % high, lift 20 % low. (Flown here in fast time only: tests/test_fast_time.py shows that
#: fast time is the lockstep graph bit for bit, so a graph run of it would repeat seed 1.)
MISMATCH = {'K_D': 1.2, 'K_L': 0.8, 'added_mass': 1.2, 'K_M': 1.2}
#: Stated tolerances of the steady part of each leg with that mismatch (10 s means): the
#: observer and the controller know only the vehicle file and the speed is not measured, so
#: the estimate, and with it the flown glide, is biased; the first dive starts from the
#: file's equilibrium, and the first ~60 s of each dive rebuild the glide-angle correction
#: (z' is the glide-angle integral); see the module docstring of glider_control.core.
MISMATCH_XI_DEG = 10.0            # max |xi - cmd| of the 10 s means [deg]
MISMATCH_XI_LATE_DEG = 2.5        # the same over the second half of each leg [deg]
MISMATCH_SPEED = 0.03             # max |V - cmd| of the 10 s means [m/s]
#: Stated depth overshoot with that mismatch [m]: the dive flies 0.13 kg heavier than the
#: file's (1.48 kg against 1.35 kg), so the turn's ballast profile is longer (30 s against
#: 28 s) and starts heavier; measured 1.7-1.9 m for state noise 0.002-0.003 (2.1-2.4 m for
#: 0.004-0.005, which fly faster), against 1.4 m on the vehicle of the file.
MISMATCH_OVERSHOOT = 2.5


def fly_sawtooth(mismatch=None, seed=1, duration=3000.0, extra=None, after=10.0):
    """Fly the shipped sawtooth in fast time (glider_sim.fast_time: the configs built from
    the demo's parameter files); ``extra``: more overrides per node (``{node: [items]}``);
    ``after``: seconds flown on after the mission ends (as the graph does until the launch
    has stopped it), at most ``duration`` in all. Returns a dict of arrays t, truth, est,
    cmd, and legs, feedback (the controller's feedback start times), saturation (the
    simulator's counts), done, lost (why the run stopped early: the plant or the estimate
    left the model)."""
    from glider_sim import fast_time
    overrides = [f'simulator:mismatch.{key}:={scale!r}' for key, scale in (mismatch or {}).items()]
    overrides += [f'{node}:{item}' for node, items in (extra or {}).items() for item in items]
    run = fast_time.fly(fast_time.load_flight('sawtooth', overrides=overrides), seed=seed,
                        duration=duration, after=after)
    return dict(t=run.t, truth=run.truth, est=run.estimate, cmd=run.command, legs=run.legs,
                feedback=[t for t, mode in run.modes if mode == 'feedback'],
                saturation=run.saturation, done=run.done, lost=run.lost)


def check_limits(run, overshoot):
    """All legs flown, the depth limits kept within ``overshoot``, no actuator limit
    exceeded and no travel stop hit; returns (min depth on the yos, max depth)."""
    legs, t, truth, cmd = run['legs'], run['t'], run['truth'], run['cmd']
    assert run['done'], legs
    assert [(n, y) for _, n, y in legs] == [('dive', 1), ('climb', 1), ('dive', 2),
                                            ('climb', 2), ('dive', 3), ('climb', 3),
                                            ('surface', 3), ('done', 3)]
    z = truth[:, IX['z']]
    on_yos = (t > legs[1][0]) & (t < legs[-2][0])
    assert z.max() < PLAN['bottom'] + overshoot and z[on_yos].min() > PLAN['top'] - overshoot
    lim = rogue().actuators
    assert np.all(np.abs(cmd[:, 0]) <= lim.u1_max) and np.all(np.abs(cmd[:, 1]) <= lim.u3_max)
    assert np.all(np.abs(cmd[:, 2]) <= lim.u4_max)
    for name, lo, hi in (('rp1', lim.rp1_min, lim.rp1_max), ('rp3', lim.rp3_min, lim.rp3_max),
                         ('mb', lim.mb_min, lim.mb_max)):
        assert lo < truth[:, IX[name]].min() and truth[:, IX[name]].max() < hi
    assert not any(run['saturation'][k] for k in ('rp1', 'rp3', 'mb'))
    return z[on_yos].min(), z.max()


def late_glide_errors(run):
    """Per leg: the mean glide-angle [deg] and speed [m/s] errors over its second half."""
    from test_graph import glide_deg, speed
    t, truth, legs = run['t'], run['truth'], run['legs']
    out = []
    for (start, name, yo), (end, _, _) in zip(legs, legs[1:]):
        if name in ('dive', 'climb'):
            m = (t >= 0.5 * (start + end)) & (t < end)
            target = -PLAN['angle'] if name == 'dive' else PLAN['angle']
            out.append((name, yo, glide_deg(truth[m]).mean() - target,
                        speed(truth[m]).mean() - PLAN['speed']))
    return out


@pytest.mark.timeout(600)
@pytest.mark.parametrize('seed', [2])
def test_matched_sawtooth_in_process(seed):
    """The shipped sawtooth configuration on the vehicle of its file: the acceptance of the
    graph test (1 deg, 0.01 m/s, the stated overshoot) holds in-process too, for another
    seed than the graph's (seed 1, flown by test_mission.py)."""
    run = fly_sawtooth(seed=seed)
    z_top, z_bottom = check_limits(run, OVERSHOOT)
    for name, yo, dxi, dv, raw in check_legs(run['t'], run['truth'], run['legs'][:-1],
                                             run['feedback']):
        print(f'seed {seed} yo {yo} {name}: {dxi:.2f} deg, {dv * 1000:.1f} mm/s')
        assert dxi < 1.0 and dv < 0.01
    print(f'depth {z_top:.2f} .. {z_bottom:.2f} m')


@pytest.mark.timeout(900)
@pytest.mark.parametrize('seed', [1, 2, 3])
def test_mismatched_sawtooth_in_process(seed):
    """Drag, pitch moment and added mass 20 % high, lift 20 % low in the plant: the mission
    completes within the limits and the stated (looser) tolerances."""
    run = fly_sawtooth(MISMATCH, seed=seed)
    z_top, z_bottom = check_limits(run, MISMATCH_OVERSHOOT)
    print(f'seed {seed}: depth {z_top:.2f} .. {z_bottom:.2f} m, peak |u| '
          f'{np.abs(run["cmd"]).max(axis=0).round(3).tolist()}')
    for name, yo, dxi, dv, raw in check_legs(run['t'], run['truth'], run['legs'][:-1],
                                             run['feedback']):
        print(f'seed {seed} yo {yo} {name}: {dxi:.2f} deg, {dv * 1000:.1f} mm/s')
        assert dxi < MISMATCH_XI_DEG and dv < MISMATCH_SPEED
    for name, yo, exi, ev in late_glide_errors(run):
        print(f'seed {seed} yo {yo} {name} second half: {exi:+.2f} deg, {ev * 1000:+.1f} mm/s')
        assert abs(exi) < MISMATCH_XI_LATE_DEG and abs(ev) < MISMATCH_SPEED


def test_without_the_fixes_the_mismatch_loses_the_vehicle():
    """The reason for the sawtooth's state noise and integral action: without them (the
    configuration before), the same mismatch makes the loop unstable in the first dive."""
    run = fly_sawtooth(MISMATCH, duration=300.0, extra={
        'observer': ['state_noise:=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]'],
        'controller': ['lqr.integral:=[0.0, 0.0]']})
    assert not run['done']
    assert np.degrees(np.abs(run['truth'][:, IX['theta']])).max() > 90.0   # tumbled


def test_pure_lqr_switching_does_worse():
    """The same plan with the LQR switched at once (no feedforward) over the first turn, dive
    to climb, compared with the feedforward run of the same seed: it either loses the vehicle
    (the plant or the estimate leaves the model) or turns much worse."""
    from test_graph import glide_deg
    run = fly_sawtooth(duration=320.0, after=0.0,
                       extra={'controller': ['transition.feedforward:=false']})
    ff = fly_sawtooth(duration=320.0, after=0.0)
    turn, turn_ff = run['legs'][1][0], ff['legs'][1][0]
    assert run['legs'][1][1] == ff['legs'][1][1] == 'climb'
    t, truth, t_ff, truth_ff = run['t'], run['truth'], ff['t'], ff['truth']
    after = (t >= turn) & (t < turn + 100.0)
    after_ff = (t_ff >= turn_ff) & (t_ff < turn_ff + 100.0)
    pitch = np.degrees(np.abs(truth[after, IX['theta']])).max()
    pitch_ff = np.degrees(np.abs(truth_ff[after_ff, IX['theta']])).max()
    print(f'first turn without feedforward: {run["lost"] or "flown"}, max |pitch| '
          f'{pitch:.1f} deg over {after.sum() / 10:.0f} s; with: {pitch_ff:.1f} deg')
    assert ff['lost'] is None
    if run['lost']:
        assert t[-1] < turn + 100.0
    else:
        # Flown: the turn is much worse. Both settle on the climb afterwards (the sawtooth's
        # integral action recovers the glide either way), so only the turn is compared.
        xi = glide_deg(truth[after])[-200:].mean()
        xi_ff = glide_deg(truth_ff[after_ff])[-200:].mean()
        print(f'glide angle 80-100 s after the turn: {xi:.2f} vs {xi_ff:.2f} deg')
        assert pitch > 2 * pitch_ff
