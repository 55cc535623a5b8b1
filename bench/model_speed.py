"""Benchmark 1: speed and accuracy of the nonlinear model's fixed-step RK4 against
scipy's solve_ivp.

The trajectory: ROGUE on the section IV experiment, started on the steady 45 deg glide, with
the discrete LQR designed for the 30 deg glide (full-state feedback, 10 Hz, saturated to
the actuator limits) from t = 0, flown for an hour. The command is computed from the state
at each 0.1 s boundary and held over the period, so every integrator integrates the same
ODE, ds/dt = f(s, u_k) on [t_k, t_k+1), with the input piecewise constant; each one
restarts at every period boundary (the input jumps there; an adaptive method stepping
across the jump would lose its error control). The feedback keeps the runs on the same
trajectory: each integrator's error stays an integration error. (Replaying a fixed input
sequence open loop instead would measure the sensitivity of the open-loop glider, not the
integrators: two accurate integrations of it drift apart.)

* RK4: ``GliderModel.integrate(s, u, 0.1, 0.02)`` (five steps of the simulator's 0.02 s
  substep per period).
* solve_ivp RK45 at its default tolerances (rtol 1e-3, atol 1e-6), at rtol 1e-6 / atol
  1e-9 (about RK4's accuracy here: the comparison of ``model_vs_solve_ivp``) and at
  rtol 1e-9 / atol 1e-12, on the same right-hand side (``GliderModel._rhs``).
* Reference: solve_ivp DOP853 with rtol = atol = 1e-12.

Timed: only the integration calls (the controller is the same for all). Figures are
medians over repeated runs, the integrators interleaved run by run.
"""

import time

import numpy as np

from bench.benchlib import fmt, median, spread

SIZES = {'full': (3600.0, 3), 'quick': (600.0, 3), 'smoke': (20.0, 1)}
PERIOD = 0.1
SUBSTEP = 0.02
IVP_SETTINGS = {'default': (1e-3, 1e-6), 'rtol1e-6': (1e-6, 1e-9), 'rtol1e-9': (1e-9, 1e-12)}
#: The setting ``model_vs_solve_ivp`` is measured against.
COMPARED = 'rtol1e-6'


def _setup():
    from glider_dynamics import GlideController, GliderModel, paper_glides, rogue
    vehicle = rogue()
    glides = paper_glides(vehicle)
    controller = GlideController.design(vehicle, glides[-30], period=PERIOD)
    return GliderModel(vehicle), controller, glides[-45].state()


def closed_loop(step, model, controller, s0, n):
    """Fly ``n`` periods; ``step(s, u) -> (s_next, rhs evaluations)``. Returns the states
    at the period boundaries, the integration wall time and the rhs evaluations."""
    states = np.empty((n + 1, len(s0)))
    states[0] = s0
    wall = 0.0
    nfev = 0
    clock = time.perf_counter
    for k in range(n):
        u = controller(states[k])
        t0 = clock()
        states[k + 1], evals = step(states[k], u)
        wall += clock() - t0
        nfev += evals
    return states, wall, nfev


def rk4_step(model):
    per_period = int(round(PERIOD / SUBSTEP))

    def step(s, u):
        return model.integrate(s, u, PERIOD, SUBSTEP), 4 * per_period
    return step


def ivp_step(model, method, rtol, atol):
    from scipy.integrate import solve_ivp
    rhs = model._rhs

    def step(s, u):
        u1, u3, u4 = float(u[0]), float(u[1]), float(u[2])
        sol = solve_ivp(lambda t, y: rhs(y, u1, u3, u4), (0.0, PERIOD), s, method=method,
                        rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f'solve_ivp {method} failed: {sol.message}')
        return sol.y[:, -1], sol.nfev
    return step


def errors(states, ref):
    """Largest errors along the run and at its end against the reference."""
    from glider_dynamics import IX
    d = np.abs(states - ref)
    pos = np.hypot(states[:, IX['x']] - ref[:, IX['x']], states[:, IX['z']] - ref[:, IX['z']])
    return {'position_max_m': float(pos.max()), 'position_final_m': float(pos[-1]),
            'theta_max_rad': float(d[:, IX['theta']].max()),
            'v_max_m_s': float(d[:, [IX['v1'], IX['v3']]].max()),
            'state_max': float(d.max())}


def run(mode):
    duration, repeats = SIZES[mode]
    n = int(round(duration / PERIOD))
    model, controller, s0 = _setup()
    ref, ref_wall, ref_nfev = closed_loop(ivp_step(model, 'DOP853', 1e-12, 1e-12), model,
                                          controller, s0, n)
    from glider_dynamics import apply_limits
    assert all(not apply_limits(model.vehicle, s)[1] for s in ref[::10]), \
        'the benchmark trajectory must stay off the hard stops (they make the ODE switch)'

    contenders = {'rk4': rk4_step(model)}
    contenders.update({name: ivp_step(model, 'RK45', *tol)
                       for name, tol in IVP_SETTINGS.items()})
    walls = {name: [] for name in contenders}
    results = {}
    for r in range(repeats):
        for name, step in contenders.items():
            if name != 'rk4' and name != COMPARED and r > 0 and mode != 'full':
                continue        # the other tolerances: once outside full runs
            states, wall, nfev = closed_loop(step, model, controller, s0, n)
            walls[name].append(wall)
            if name not in results:
                results[name] = dict(errors(states, ref), rhs_evaluations=nfev)
    for name in contenders:
        results[name]['wall_s'] = median(walls[name])
        results[name]['wall_s_range'] = spread(walls[name])
        results[name]['runs'] = len(walls[name])

    rk4 = results['rk4']
    steps = n * int(round(PERIOD / SUBSTEP))
    keys = {
        'model_steps_per_s': steps / rk4['wall_s'],
        'model_rtf': duration / rk4['wall_s'],
        'model_vs_solve_ivp': results[COMPARED]['wall_s'] / rk4['wall_s'],
    }
    rows = [
        ('model: RK4 steps per second', fmt(keys['model_steps_per_s']),
         f'GliderModel.integrate, {SUBSTEP} s substep, {duration / 3600:g} h closed loop'),
        ('model: real-time factor', fmt(keys['model_rtf']), 'target >= 1000'),
        ('model: solve_ivp RK45 / RK4 wall time', fmt(keys['model_vs_solve_ivp']),
         f'rtol 1e-6 atol 1e-9 (about RK4\'s accuracy); default tolerances: '
         f'{fmt(results["default"]["wall_s"] / rk4["wall_s"])}'),
    ]
    for name in ('rk4', 'default', COMPARED, 'rtol1e-9'):
        res = results[name]
        label = 'RK4 0.02 s' if name == 'rk4' else f'RK45 {name}'
        rows.append((f'model: {label} error vs DOP853 1e-12', f'{res["position_max_m"]:.2e} m',
                     f'max position error over the run; pitch {res["theta_max_rad"]:.1e} rad, '
                     f'{res["rhs_evaluations"] / n:.1f} rhs calls per period'))
    details = {'duration_s': duration, 'periods': n, 'repeats': repeats, 'integrators': results,
               'reference': {'method': 'DOP853', 'rtol': 1e-12, 'atol': 1e-12,
                             'wall_s': ref_wall, 'rhs_evaluations': ref_nfev}}
    notes = [f'model: {duration / 3600:g} h of the 45 -> 30 deg closed loop (LQR, 10 Hz) per '
             f'integrator, median of {repeats} runs; RK4 {fmt(rk4["wall_s"])} s '
             f'({spread(walls["rk4"])[0]:.3g}-{spread(walls["rk4"])[1]:.3g} s).']
    if duration < 3600:
        notes.append(f'model: {mode} mode flies {duration:g} s instead of 1 h '
                     '(the real-time factor does not depend on the length).')
    return {'keys': keys, 'rows': rows, 'details': details, 'notes': notes}
