"""The generated 3-D kernel (glider_dynamics.kernel3d) against the kernel of main b7e6a44
(tests/model3d_reference.py, kept as the oracle): the same flights within 1e-12 of each
entry's size (1 m, 1 rad, ... at least).

The kernels differ in rounding only: the generated one folds constants, takes K^-1 by blocks
in closed form, writes the servo through W = K^-1 Y' and solves it by L D L', writes the exact
form's moment with the Jacobi identity, and sums the RK4 stages as ``(k1 + k4) + 2 (k2 +
k3)``. Measured differences (2026-12-17): 2.3e-13 on ROGUE's 300 s turn (its moving mass is
18 % of it), 1.0e-14 on Seawing's, 4.6e-15 on the Slocum's.

Each shipped vehicle flies 300 s at the simulator's 0.02 s substep in 0.1 s periods, from a
straight start into a turn (its own turning actuator, the mass servo on all three axes as in
bench/model3d_speed.py), and shorter runs cover the kernel's other paths: the printed form,
the simulator's servo on the roll mass's axes with the e1 force from the input, the pump
running (the ballast terms recomputed every stage), a depth-dependent current with a
displaced-mass law, no water forces, and the paper's force inputs without a servo; a Seawing
made asymmetric (its hull's centre of mass 2 mm to starboard) flies the full 6 x 6 path.
"""

import math

import numpy as np
import pytest

from glider_dynamics.model3d import GliderModel3D, MassServo, mass_position, quaternion_from_euler
from glider_dynamics.vehicle import Vehicle, shipped_vehicle

from model3d_reference import reference_kernel

PERIOD, SUBSTEP = 0.1, 0.02


def _start(vehicle):
    lim = vehicle.actuators
    rp1 = 0.5 * (lim.rp1_min + lim.rp1_max)
    s0 = np.zeros(20)
    s0[2] = 30.0
    s0[3:7] = quaternion_from_euler(0.0, -0.5, 0.3)
    s0[10] = 0.3
    s0[13:16] = mass_position(vehicle, rp1)
    s0[16:19] = vehicle.m_bar * s0[10:13]
    s0[19] = vehicle.neutral_ballast + 0.6 * (lim.mb_max - vehicle.neutral_ballast)
    return s0, rp1


def _fly(kernel, s0, u, pack, duration):
    """States at the end of each 0.1 s period (five 0.02 s RK4 steps)."""
    s = s0.tolist()
    out = [s]
    for _ in range(int(round(duration / PERIOD))):
        s = kernel.rk4(s, *u, SUBSTEP, int(round(PERIOD / SUBSTEP)), pack)
        out.append(s)
    return np.array(out)


def _same_flight(model, s0, u, pack, duration):
    new = _fly(model._kernel, s0, u, pack, duration)
    old = _fly(reference_kernel(model), s0, u, pack, duration)
    assert np.all(np.isfinite(old))
    # relative to the size of each entry, 1 m (1 rad, ...) at least
    err = np.max(np.abs(new - old) / np.maximum(1.0, np.abs(old)))
    assert err <= 1e-12
    return new


@pytest.mark.parametrize('name, turn', [('slocum', 'rudder'), ('seawing', 'roll'),
                                        ('rogue', 'roll')])
def test_300_s_turn_flies_the_reference_kernels_trajectory(name, turn):
    vehicle = shipped_vehicle(name)
    model = GliderModel3D(vehicle)
    s0, rp1 = _start(vehicle)
    if turn == 'roll':
        servo, u = model.servo(rp1, 0.5), [0.0] * 5
    else:
        servo, u = model.servo(rp1), [0.0, 0.0, 0.0, 0.0, 0.2]
    traj = _same_flight(model, s0, u, servo.packed(), 300.0)
    heading = [math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))
               for q in traj[:, 3:7]]
    assert np.ptp(np.unwrap(heading)) > 1.0                     # it did turn


def _current(z):
    return (0.1 + 0.001 * z, -0.05, 0.0)


def _displaced(z):
    return 65.28 * (1.0 + 2e-6 * z) if z > 0 else 65.28


@pytest.mark.parametrize('name', ['slocum', 'seawing', 'rogue'])
@pytest.mark.parametrize('case', ['paper', 'roll_axes', 'pump', 'water', 'no_hydro', 'forces'])
def test_other_paths_fly_the_reference_kernels_trajectories(name, case):
    vehicle = shipped_vehicle(name)
    td = vehicle.three_d
    s0, rp1 = _start(vehicle)
    kw = {}
    if case == 'paper':
        kw['form'] = 'paper'
    elif case == 'water':
        kw['current'] = _current
        kw['displaced_mass'] = (lambda z: vehicle.m * _displaced(z) / 65.28)
    elif case == 'no_hydro':
        kw['hydrodynamics'] = False
    model = GliderModel3D(vehicle, **kw)
    delta = 0.15 if td.rudder is not None else 0.0
    gamma = 0.4 if td.roll_mass is not None else 0.0
    u = [0.0, 0.0, 0.0, 0.0, delta]
    pack = model.servo(rp1, gamma).packed()
    if case == 'roll_axes':              # the simulator's servo: e1 driven by the input force
        target = mass_position(vehicle, rp1, gamma)
        pack = MassServo(tuple(target), td.servo_omega, td.servo_zeta,
                         (False, True, True)).packed()
        u[0] = 0.3
    elif case == 'pump':
        u[3] = -0.5 * vehicle.actuators.u4_max
    elif case == 'forces':
        pack = None
        u[0], u[2] = 0.02, -0.01
    # Without water forces the vehicles tumble, and a tumble amplifies any rounding
    # difference exponentially (ROGUE: 7e-13 after 10 s, 3e-14 after 5 s): 5 s of it.
    _same_flight(model, s0, u, pack, 5.0 if case == 'no_hydro' else 10.0)


def _asymmetric_seawing():
    data = shipped_vehicle('seawing').to_mapping()
    data['three_d']['hull_cg'] = [-0.0821568, 0.002, 0.0032297]
    return Vehicle.from_mapping(data)


@pytest.mark.parametrize('case', ['servo', 'roll_axes', 'pump'])
def test_full_mass_matrix_path_flies_the_reference_kernels_trajectory(case):
    vehicle = _asymmetric_seawing()
    model = GliderModel3D(vehicle)
    s0, rp1 = _start(vehicle)
    u = [0.0] * 5
    pack = model.servo(rp1, 0.4).packed()
    if case == 'roll_axes':
        pack = MassServo(tuple(mass_position(vehicle, rp1, 0.4)), vehicle.three_d.servo_omega,
                         vehicle.three_d.servo_zeta, (False, True, True)).packed()
        u[0] = 0.3
    elif case == 'pump':
        u[3] = -0.5 * vehicle.actuators.u4_max
    _same_flight(model, s0, u, pack, 10.0)


@pytest.mark.parametrize('name', ['slocum', 'seawing'])
@pytest.mark.parametrize('axes', [(True, False, False), (False, True, False),
                                  (False, False, True), (True, True, False),
                                  (True, False, True)])
def test_other_servo_axes_fly_the_reference_kernels_trajectory(name, axes):
    """The generated kernel writes each pattern of the servo's axes as its own variant (the
    reference solves them in _solve_axes): the axes off the servo take the input's force."""
    vehicle = shipped_vehicle(name)
    model = GliderModel3D(vehicle)
    s0, rp1 = _start(vehicle)
    target = mass_position(vehicle, rp1, 0.3 if vehicle.three_d.roll_mass else 0.0)
    pack = MassServo(tuple(target), vehicle.three_d.servo_omega, vehicle.three_d.servo_zeta,
                     axes).packed()
    u = [0.0 if a else f for a, f in zip(axes, (0.3, 0.02, -0.01))] + [0.0, 0.0]
    _same_flight(model, s0, u, pack, 5.0)


@pytest.mark.parametrize('name', ['slocum', 'seawing', 'rogue', 'asymmetric'])
def test_ballast_terms_are_the_inverse_of_the_mass_matrix(name):
    """The generated ballast code (K^-1 by blocks, in closed form) against numpy's inverse of
    GliderModel3D.mass_matrix over the ballast range: the entries between two blocks, which
    the kernel never writes, are zero in numpy's inverse too."""
    from glider_dynamics.kernel3d import _Spec, _ballast_cache
    vehicle = _asymmetric_seawing() if name == 'asymmetric' else shipped_vehicle(name)
    model = GliderModel3D(vehicle)
    spec = _Spec(model)
    ballast = _ballast_cache(spec)
    lim = vehicle.actuators
    for mb in np.linspace(lim.mb_min, lim.mb_max, 5):
        values = dict(zip(spec.ballast_names(), ballast(float(mb))))
        kinv = np.linalg.inv(model.mass_matrix(mb))
        got = np.zeros((6, 6))
        for i, j in spec.kinv:
            got[i, j] = values[f'k{i}{j}']
        assert np.max(np.abs(got - kinv)) <= 1e-14 * np.max(np.abs(kinv))
        for i, j in spec.ka:
            expected = kinv[i, j] + (i == j) / vehicle.m_bar
            assert values[f'ka{i}{j}'] == pytest.approx(expected, rel=1e-14)
        assert values['m1'] == model.mass_matrix(mb)[0, 0]
    assert len(spec.blocks) == {'slocum': 6, 'rogue': 6, 'seawing': 2, 'asymmetric': 1}[name]


@pytest.mark.parametrize('name', ['slocum', 'seawing'])
@pytest.mark.parametrize('case', ['servo', 'roll_axes', 'pump'])
def test_hull_at_the_surface_flies_the_reference_kernels_trajectory(name, case):
    """The hydrostatics hook (glider_dynamics.surface.HullSurface, the hull breaking the
    surface): buoyancy and its moment from the submerged part, from half out of the water."""
    from glider_dynamics.surface import HullSurface
    vehicle = shipped_vehicle(name)
    model = GliderModel3D(vehicle, hydrostatics=HullSurface().hydrostatics(vehicle))
    s0, rp1 = _start(vehicle)
    s0[2] = 0.02
    u = [0.0] * 5
    pack = model.servo(rp1).packed()
    if case == 'roll_axes':
        pack = MassServo(tuple(mass_position(vehicle, rp1)), vehicle.three_d.servo_omega,
                         vehicle.three_d.servo_zeta, (False, True, True)).packed()
        u[0] = 0.3
    elif case == 'pump':
        u[3] = 0.5 * vehicle.actuators.u4_max
    traj = _same_flight(model, s0, u, pack, 10.0)
    assert np.min(traj[:, 2]) < 0.1                 # it was at the surface
