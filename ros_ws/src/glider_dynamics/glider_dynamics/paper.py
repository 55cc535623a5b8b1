"""Reproduction of Leonard and Graver (2001): Table II and the section IV experiment."""

import csv
import math
import os
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .control import GlideController
from .equilibrium import paper_glides
from .model import INPUT_NAMES, IX, STATE_NAMES
from .simulate import simulate, simulate_linear

#: Table II as printed: {glide angle [deg]: {variable: value}} in the table's units.
TABLE_II = {
    -30: dict(xi=-30, theta=-23.7, alpha=6.3, V=0.30, v1=0.29, v3=0.03, rp1=0.41, rp3=4.0,
              pp1=0.60, pp3=0.07, mb=1.36, m0=0.36),
    -45: dict(xi=-45, theta=-41.5, alpha=3.5, V=0.37, v1=0.36, v3=0.02, rp1=2.20, rp3=4.0,
              pp1=0.73, pp3=0.04, mb=1.36, m0=0.36),
    30: dict(xi=30, theta=23.7, alpha=-6.3, V=0.30, v1=0.29, v3=-0.03, rp1=-0.41, rp3=4.0,
             pp1=0.60, pp3=-0.07, mb=0.64, m0=-0.36),
    45: dict(xi=45, theta=41.5, alpha=-3.5, V=0.37, v1=0.36, v3=-0.02, rp1=-2.20, rp3=4.0,
             pp1=0.73, pp3=-0.04, mb=0.64, m0=-0.36),
}
#: Units of the Table II rows.
TABLE_II_UNITS = dict(xi='deg', theta='deg', alpha='deg', V='m/s', v1='m/s', v3='m/s',
                      rp1='cm', rp3='cm', pp1='kg m/s', pp3='kg m/s', mb='kg', m0='kg')


def table2(vehicle, rp3=0.04, speed=0.30):
    """Table II computed from the model, in the table's units.

    Returns
    -------
    dict
        ``{glide angle [deg]: {variable: value}}`` with the keys of :data:`TABLE_II`.
    """
    out = {}
    for key, eq in paper_glides(vehicle, rp3=rp3, speed=speed).items():
        out[key] = dict(
            xi=math.degrees(eq.xi), theta=math.degrees(eq.theta),
            alpha=math.degrees(eq.alpha), V=eq.speed, v1=eq.v1, v3=eq.v3, rp1=eq.rp1 * 100,
            rp3=eq.rp3 * 100, pp1=eq.pp1, pp3=eq.pp3, mb=eq.mb, m0=eq.m0)
    return out


def section4_experiment(vehicle, duration=120.0, dt=0.02, enable_time=5.0, rp3=None,
                        limits=False, start=-45, target=-30):
    """The section IV run: glide at ``start`` deg, LQR for ``target`` deg on at 5 s.

    Parameters
    ----------
    vehicle : Vehicle
    duration : float
        Simulated time [s].
    dt : float
        Integration step [s]; the continuous-time LQR law is evaluated at every step.
    limits : bool
        Enforce actuator limits (the paper's MATLAB run has none).
    start, target : int
        Keys of :func:`paper_glides` (-45, -30, 30, 45).

    Returns
    -------
    nonlinear : Trajectory
        The nonlinear model (19)-(29) in closed loop.
    linear : Trajectory
        The linearization (48) in closed loop from the nonlinear state at ``enable_time``.
    controller : GlideController
    """
    glides = paper_glides(vehicle, rp3=rp3)
    controller = GlideController.design(vehicle, glides[target])
    law = controller if limits else controller.command
    nonlinear = simulate(vehicle, glides[start].state(), law, duration, dt=dt,
                         enable_time=enable_time, limits=limits)
    k = nonlinear.at(enable_time)
    linear = simulate_linear(vehicle, glides[target], controller.K, nonlinear.s[k],
                             duration - nonlinear.t[k], dt=dt, t0=nonlinear.t[k])
    return nonlinear, linear, controller


def write_outputs(vehicle, out_dir, duration=120.0):
    """Write Table II and the section IV experiment to ``out_dir`` as CSV and PNG files.

    Returns
    -------
    list of str
        The paths written.
    """
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    computed = table2(vehicle)
    path = os.path.join(out_dir, 'table2.csv')
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(['variable', 'unit'] + [f'{k} computed' for k in TABLE_II]
                        + [f'{k} paper' for k in TABLE_II])
        for var, unit in TABLE_II_UNITS.items():
            writer.writerow([var, unit] + [f'{computed[k][var]:.6g}' for k in TABLE_II]
                            + [TABLE_II[k][var] for k in TABLE_II])
    paths.append(path)

    nonlinear, linear, _ = section4_experiment(vehicle, duration)
    path = os.path.join(out_dir, 'section4.csv')
    _write_trajectory(path, nonlinear, linear)
    paths.append(path)
    paths += plot_section4(nonlinear, linear, out_dir)
    return paths


def _write_trajectory(path, nonlinear, linear):
    names = list(STATE_NAMES)
    offset = nonlinear.at(linear.t[0])
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(['t'] + names + ['u1', 'u3', 'u4', 'xi_deg', 'V']
                        + [f'lin_{n}' for n in names] + ['lin_u1', 'lin_u3', 'lin_u4'])
        xi = np.degrees(nonlinear.glide_angle)
        for k, t in enumerate(nonlinear.t):
            row = [f'{t:.4f}'] + [f'{v:.9g}' for v in nonlinear.s[k]]
            row += [f'{v:.9g}' for v in nonlinear.u[k]] + [f'{xi[k]:.6f}',
                                                           f'{nonlinear.speed[k]:.9g}']
            j = k - offset
            if 0 <= j < len(linear.t):
                row += [f'{v:.9g}' for v in linear.s[j]] + [f'{v:.9g}' for v in linear.u[j]]
            else:
                row += [''] * 14
            writer.writerow(row)


@dataclass
class Curve:
    """One line of the figures: a label, times [s], and values by name (states of
    :data:`~glider_dynamics.model.STATE_NAMES`, inputs of
    :data:`~glider_dynamics.model.INPUT_NAMES`, in SI units and radians); a figure's panel
    draws the curves that have its quantity. ``style``: matplotlib keyword arguments."""

    label: str
    t: np.ndarray
    values: Mapping[str, np.ndarray]
    style: Mapping = field(default_factory=dict)


def trajectory_curve(traj, label, **style):
    """The :class:`Curve` of a :class:`~glider_dynamics.simulate.Trajectory` (states and
    inputs)."""
    values = {name: traj.s[:, IX[name]] for name in STATE_NAMES}
    values.update({name: traj.u[:, k] for k, name in enumerate(INPUT_NAMES)})
    return Curve(label, traj.t, values, style)


#: The panels of Figs. 9 and 10: (quantity, axis label, scale from SI).
FIG9_PANELS = (('x', 'x [m]', 1.0), ('z', 'z [m]', 1.0), ('theta', 'theta [deg]', 180 / math.pi),
               ('omega2', 'Omega2 [deg/s]', 180 / math.pi), ('v1', 'v1 [m/s]', 1.0),
               ('v3', 'v3 [m/s]', 1.0))
FIG10_PANELS = (('rp1', 'r_p1 [cm]', 100.0), ('rp3', 'r_p3 [cm]', 100.0),
                ('mb', 'm_b [kg]', 1.0), ('u1', 'u1 [N]', 1.0), ('u3', 'u3 [N]', 1.0),
                ('u4', 'u4 [kg/s]', 1.0))


def plot_section4(nonlinear, linear, out_dir):
    """Figs. 8-10 style PNGs of a section IV run; returns the paths."""
    curves = [trajectory_curve(nonlinear, 'nonlinear'),
              trajectory_curve(linear, 'linear', linestyle='--')]
    return [
        fig8_glide_path(curves, os.path.join(out_dir, 'fig8_glide_path.png'),
                        'Fig. 8: glide path, 45 deg down to 30 deg down'),
        fig9_states(curves, os.path.join(out_dir, 'fig9_states.png'),
                    'Fig. 9: position, pitch and velocities'),
        fig10_actuators(curves, os.path.join(out_dir, 'fig10_actuators.png'),
                        'Fig. 10: moving mass, ballast and controls'),
    ]


def fig8_glide_path(curves, path, title):
    """Fig. 8: the glide path of each curve with states in the x-z plane, depth down;
    writes the PNG ``path`` and returns it."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for c in curves:
        if 'x' in c.values and 'z' in c.values:
            ax.plot(c.values['x'], c.values['z'], label=c.label, **c.style)
    ax.invert_yaxis()
    ax.set_xlabel('x [m]')
    ax.set_ylabel('z (depth) [m]')
    ax.set_title(title)
    ax.set_aspect('equal', adjustable='datalim')
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, path)


def fig9_states(curves, path, title, panels=FIG9_PANELS):
    """Fig. 9: position, pitch and velocities versus time; writes ``path``, returns it."""
    return _panel_figure(curves, panels, path, title)


def fig10_actuators(curves, path, title, panels=FIG10_PANELS):
    """Fig. 10: moving mass, ballast and the controls versus time; writes ``path``,
    returns it."""
    return _panel_figure(curves, panels, path, title)


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _panel_figure(curves, panels, path, title):
    plt = _pyplot()
    fig, axes = plt.subplots(3, 2, figsize=(9, 8), sharex=True)
    for ax, (key, label, scale) in zip(axes.flat, panels):
        for c in curves:
            if key in c.values:
                ax.plot(c.t, np.asarray(c.values[key]) * scale, label=c.label, **c.style)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel('t [s]')
    fig.suptitle(title)
    return _save(fig, path)


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path
