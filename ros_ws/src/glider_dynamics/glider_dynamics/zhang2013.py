"""Reproduction of the Seawing spirals of Zhang, Yu, Zhang and Zhang (2013), "Spiraling
motion of underwater gliders: modeling, analysis, and experimental results", Ocean
Engineering 60, 1-13: turning radius and glide angle against the rotation angle of the
movable mass.

The paper's tables and figures were not available to us (only its abstract is in the stored
corpora). What we use instead, and why, is in docs/model3d.md:

* The Seawing parameters (their Tables 1 and 3) as transcribed by two public
  re-implementations, which agree on every value but the signs of ``K_M0`` and ``K_MY``
  (:data:`ZHANG_PARAMETERS`; the signs here reproduce the spiral below).
* One spiral of the paper's recursive algorithm as listed by one of them (Ivarsak,
  github.com/Ivarsak/Underwater-Glider-6DOF-Nonlinear-Dynamics, ``Glider_main.m``):
  :data:`LISTED_SPIRAL`, for ``gamma = 45 deg``, ``r_rx = 0.4216 m``, ``m_b = 0.3 kg``.
* Zhang's own equations (their general inertia matrix with the rotating block's inertia
  and the added-mass coupling, written with momenta), re-implemented here for steady
  spirals only (:func:`reference_spiral`): an independent formulation to compare this
  package's 3-D model against along the whole sweep.

Zhang's rotation angle ``gamma`` moves the block to port (``r_r2 = -R_r sin gamma``); this
package's roll-mass angle is its negative. Zhang's ``m_b`` is the net buoyancy; the Seawing
vehicle file carries 0.5 kg of it as ballast, so ``mb = m_b + 0.5``.
"""

import csv
import math
import os

import numpy as np

from .model3d import GliderModel3D
from .spiral import SpiralEquilibrium, sweep_spirals
from .vehicle import shipped_vehicle

#: Zhang et al. (2013), Tables 1 and 3, as transcribed (SI units, their symbols).
ZHANG_PARAMETERS = dict(
    m_s=54.28, r_s=(-0.0814, 0.0, 0.0032), m_r=11.0, R_r=0.014, m=65.28,
    I_s=(0.60, 15.27, 15.32), I_r=(0.02, 10.16, 0.17), M_A=(1.48, 49.58, 65.92),
    I_A=(0.53, 7.88, 10.18), C_A=((0.0, 0.0, 0.0), (0.0, 0.0, 3.61), (0.0, 2.57, 0.0)),
    K_D0=7.19, K_D=386.29, K_beta=-115.65, K_L0=-0.36, K_alpha=440.99, K_MR=-58.27,
    K_p=-19.83, K_M0=0.28, K_M=-65.84, K_q=-205.64, K_MY=34.10, K_r=-389.30, g=9.81)
#: The spiral listed for gamma = 45 deg, r_rx = 0.4216 m, m_b = 0.3 kg (angles in degrees;
#: the turn rate omega to two significant figures).
LISTED_SPIRAL = dict(gamma=45.0, r_rx=0.4216, m_b=0.3, speed=0.490, alpha=1.267,
                     beta=-1.283, pitch=-35.641, roll=-13.703, turn_rate=0.0039)
#: Offset between Zhang's net buoyancy and the vehicle file's ballast [kg].
BALLAST_OFFSET = 0.5
#: The rotation angles of the sweep [deg] (Zhang's sign).
SWEEP_GAMMA_DEG = tuple(range(5, 91, 5))


def settings(gamma_deg, r_rx=LISTED_SPIRAL['r_rx'], m_b=LISTED_SPIRAL['m_b']):
    """This package's ``(rp1 [m], roll_angle [rad], mb [kg])`` of Zhang's ``(gamma [deg],
    r_rx [m], m_b [kg])``."""
    return r_rx, -math.radians(gamma_deg), m_b + BALLAST_OFFSET


def _hat(x):
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def reference_residual(x, gamma, r_rx, m_b, p=ZHANG_PARAMETERS):
    """Zhang's steady-spiral equations (momentum form, general 6 x 6 inertia):
    ``P x Omega + m_b g zeta + F = 0``, ``Pi x Omega + P x v + g (m_s r_s + m_r r_r) x zeta +
    T = 0``, for ``x = (V, alpha, beta, roll, pitch, omega)`` and ``Omega = omega zeta``."""
    V, a, b, phi, th, w = x
    r_s = np.array(p['r_s'])
    r_r = np.array([r_rx, -p['R_r'] * math.sin(gamma), p['R_r'] * math.cos(gamma)])
    Mt = (p['m_s'] + p['m_r']) * np.eye(3) + np.diag(p['M_A'])
    Ct = np.array(p['C_A']) - p['m_s'] * _hat(r_s) - p['m_r'] * _hat(r_r)
    It = (np.diag(p['I_s']) + _rx(gamma).T @ np.diag(p['I_r']) @ _rx(gamma) + np.diag(p['I_A'])
          - p['m_r'] * _hat(r_r) @ _hat(r_r) - p['m_s'] * _hat(r_s) @ _hat(r_s))
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    v = V * np.array([ca * cb, sb, sa * cb])
    zeta = np.array([-math.sin(th), math.sin(phi) * math.cos(th), math.cos(phi) * math.cos(th)])
    W = w * zeta
    P = Mt @ v + Ct @ W
    Pi = Ct.T @ v + It @ W
    V2 = V * V
    D = (p['K_D0'] + p['K_D'] * a * a) * V2
    SF = p['K_beta'] * b * V2
    L = (p['K_L0'] + p['K_alpha'] * a) * V2
    T = np.array([(p['K_MR'] * b + p['K_p'] * W[0]) * V2,
                  (p['K_M0'] + p['K_M'] * a + p['K_q'] * W[1]) * V2,
                  (p['K_MY'] * b + p['K_r'] * W[2]) * V2])
    Rbc = np.array([[ca * cb, -ca * sb, -sa], [sb, cb, 0.0], [sa * cb, -sa * sb, ca]])
    g = p['g']
    f = np.cross(P, W) + m_b * g * zeta + Rbc @ np.array([-D, SF, -L])
    t = (np.cross(Pi, W) + np.cross(P, v) + g * np.cross(p['m_s'] * r_s + p['m_r'] * r_r, zeta)
         + Rbc @ T)
    return np.concatenate([f, t])


def reference_spiral(gamma_deg, r_rx=LISTED_SPIRAL['r_rx'], m_b=LISTED_SPIRAL['m_b'],
                     x0=None):
    """Solve :func:`reference_residual`; returns ``x = (V, alpha, beta, roll, pitch, omega)``
    [m/s, rad, rad/s] or None when it does not converge."""
    L = LISTED_SPIRAL
    if x0 is None:
        x0 = [L['speed'], math.radians(L['alpha']), math.radians(L['beta']),
              math.radians(L['roll']), math.radians(L['pitch']), 0.005]
    from scipy.optimize import root
    sol = root(reference_residual, x0, args=(math.radians(gamma_deg), r_rx, m_b),
               method='hybr', options={'xtol': 1e-13})
    if not sol.success or np.max(np.abs(reference_residual(sol.x, math.radians(gamma_deg),
                                                           r_rx, m_b))) > 1e-9:
        return None
    return sol.x


def reference_glide_and_radius(x):
    """Glide angle [rad] and radius [m] of a reference solution."""
    V, a, b, phi, th, w = x
    vz = V * (-math.sin(th) * math.cos(a) * math.cos(b)
              + math.sin(phi) * math.cos(th) * math.sin(b)
              + math.cos(phi) * math.cos(th) * math.sin(a) * math.cos(b))
    xi = -math.asin(vz / V)
    return xi, V * math.cos(xi) / abs(w)


def sweep(gammas_deg=SWEEP_GAMMA_DEG, r_rx=LISTED_SPIRAL['r_rx'], m_b=LISTED_SPIRAL['m_b']):
    """The spirals of the sweep: ``{'exact': [...], 'paper': [...]}`` of this package's model
    (:class:`SpiralEquilibrium` or None) and ``'reference'``: Zhang's equations (arrays or
    None), for each rotation angle."""
    vehicle = shipped_vehicle('seawing')
    out = {}
    rp1, _, mb = settings(0.0, r_rx, m_b)
    for form in ('exact', 'paper'):
        model = GliderModel3D(vehicle, form=form)
        out[form] = sweep_spirals(model, rp1, mb,
                                  roll_angles=[settings(g, r_rx, m_b)[1] for g in gammas_deg])
    ref, x0 = [], None
    for g, eq in zip(gammas_deg, out['exact']):
        guess = x0 if x0 is not None else (eq.unknowns if eq is not None else None)
        x = reference_spiral(g, r_rx, m_b, guess)
        ref.append(x)
        x0 = x if x is not None else x0
    out['reference'] = ref
    return out


def listed_glide_and_radius():
    """Glide angle [rad] and radius [m] of :data:`LISTED_SPIRAL` (the radius from its
    two-figure turn rate: +-1.3 %)."""
    L = LISTED_SPIRAL
    x = [L['speed'], math.radians(L['alpha']), math.radians(L['beta']),
         math.radians(L['roll']), math.radians(L['pitch']), L['turn_rate']]
    return reference_glide_and_radius(x)


def compare_listed(eq: SpiralEquilibrium):
    """Differences of a spiral at the listed settings from :data:`LISTED_SPIRAL`: speed
    [m/s], angles [deg] and the relative turn-rate difference."""
    L = LISTED_SPIRAL
    return dict(speed=eq.speed - L['speed'], alpha=math.degrees(eq.alpha) - L['alpha'],
                beta=math.degrees(eq.beta) - L['beta'],
                pitch=math.degrees(eq.pitch) - L['pitch'],
                roll=math.degrees(eq.roll) - L['roll'],
                turn_rate=eq.turn_rate / L['turn_rate'] - 1.0)


def write_outputs(out_dir, gammas_deg=SWEEP_GAMMA_DEG):
    """Write ``spiral_seawing.csv``, ``spiral_radius.png`` and ``spiral_glide_angle.png``;
    returns the paths."""
    os.makedirs(out_dir, exist_ok=True)
    res = sweep(gammas_deg)
    path = os.path.join(out_dir, 'spiral_seawing.csv')
    cols = ['gamma_deg', 'radius_m', 'glide_angle_deg', 'turn_rate_rad_s', 'speed_m_s',
            'roll_deg', 'pitch_deg', 'alpha_deg', 'beta_deg', 'paper_form_radius_m',
            'paper_form_glide_angle_deg', 'zhang_model_radius_m', 'zhang_model_glide_angle_deg']
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(cols)
        for g, eq, pq, ref in zip(gammas_deg, res['exact'], res['paper'], res['reference']):
            row = [g]
            if eq is None:
                row += [''] * 8
            else:
                row += [f'{eq.radius:.6g}', f'{math.degrees(eq.glide_angle):.6g}',
                        f'{eq.turn_rate:.6g}', f'{eq.speed:.6g}',
                        f'{math.degrees(eq.roll):.6g}', f'{math.degrees(eq.pitch):.6g}',
                        f'{math.degrees(eq.alpha):.6g}', f'{math.degrees(eq.beta):.6g}']
            row += ([f'{pq.radius:.6g}', f'{math.degrees(pq.glide_angle):.6g}'] if pq
                    else ['', ''])
            if ref is not None:
                xi, R = reference_glide_and_radius(ref)
                row += [f'{R:.6g}', f'{math.degrees(xi):.6g}']
            else:
                row += ['', '']
            writer.writerow(row)
    return [path] + _plot(res, gammas_deg, out_dir)


def _plot(res, gammas, out_dir):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    L = LISTED_SPIRAL
    xi_l, listed_R = listed_glide_and_radius()
    paths = []
    for key, label, fname in (('radius', 'turning radius [m]', 'spiral_radius.png'),
                              ('glide', 'glide angle [deg]', 'spiral_glide_angle.png')):
        fig, ax = plt.subplots(figsize=(7, 4.2))
        for form, style, tag in (('exact', '-', 'this model (exact form)'),
                                 ('paper', '--', 'this model (printed (18))')):
            pts = [(g, e.radius if key == 'radius' else math.degrees(e.glide_angle))
                   for g, e in zip(gammas, res[form]) if e is not None]
            ax.plot(*zip(*pts), style, label=tag)
        ref = [(g, reference_glide_and_radius(x)) for g, x in zip(gammas, res['reference'])
               if x is not None]
        ax.plot([g for g, _ in ref],
                [r[1] if key == 'radius' else math.degrees(r[0]) for _, r in ref], ':',
                marker='.', label="Zhang et al.'s equations (re-implemented)")
        ax.plot([L['gamma']], [listed_R if key == 'radius' else math.degrees(xi_l)], 'kx',
                markersize=9, label='Zhang et al. 2013, as listed (gamma 45 deg)')
        ax.set_xlabel('rotation angle of the movable mass gamma [deg] (Zhang et al.)')
        ax.set_ylabel(label)
        if key == 'radius':
            ax.set_yscale('log')
        ax.grid(True, alpha=0.3)
        ax.set_title(f'Seawing spirals: r_rx = {L["r_rx"]} m, m_b = {L["m_b"]} kg')
        ax.legend(fontsize=8)
        path = os.path.join(out_dir, fname)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
