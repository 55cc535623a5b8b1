"""glider_dynamics: the underwater glider models of Leonard and Graver (2001).

ROS-free: every function takes and returns numpy arrays or plain floats, in SI units and
radians. The pieces are

- :mod:`~glider_dynamics.vehicle`: vehicle parameters and actuator limits (YAML; ROGUE default)
- :mod:`~glider_dynamics.environment`: in-situ density, buoyancy of a compressible hull
- :mod:`~glider_dynamics.model`: equations of motion (19)-(29), the 1-DOF variant (32), RK4
- :mod:`~glider_dynamics.equilibrium`: steady glide paths (33)-(47)
- :mod:`~glider_dynamics.linearization`: the linearization (48), controllability, observability
- :mod:`~glider_dynamics.control`: LQR design (section IV), with optional integral action
- :mod:`~glider_dynamics.simulate`: closed-loop runs of the nonlinear and the linear model
- :mod:`~glider_dynamics.model3d`: the 3-D equations of motion (18), quaternion attitude,
  turning actuators (roll mass, rudder), RK4, analytic Jacobian; :mod:`~.simulate3d` runs
- :mod:`~glider_dynamics.spiral`: steady spirals, their inverse and linearization
- :mod:`~glider_dynamics.buoyancy`: the net buoyancy (displaced-mass hook)
- :mod:`~glider_dynamics.zhang2013`: the Seawing spirals of Zhang et al. (2013)
"""

from .control import (
    INTEGRAL_OUTPUTS, PAPER_Q, PAPER_R, GlideController, design_integral_lqr, design_lqr, dlqr,
    integral_output_matrix, integral_outputs, lqr, saturate)
from .environment import DensityProfile, Environment, net_buoyancy
from .equilibrium import (
    GlideEquilibrium, angle_of_attack, feasible_glide_angles, paper_glides, steady_glide)
from .exceptions import (
    DesignError, DimensionError, GliderError, InfeasibleGlideError, InfeasibleSpiralError,
    VehicleParameterError)
from .linearization import (
    PAPER_STATE_NAMES, c2d, ctrb, ctrb_rank, linearize, linearize_1dof, linearize_full, obsv,
    obsv_rank, output_matrix, paper_state)
from .model import (
    INPUT_NAMES, IX, STATE_NAMES, GliderModel, GliderModel1DOF, apply_limits, glide_angle, speed)
from .model3d import (
    INPUT_NAMES_3D, IX3, STATE_NAMES_3D, GliderModel3D, MassServo, apply_limits3d,
    embed_planar, reduce_planar, saturate3d)
from .simulate import Trajectory, simulate, simulate_linear
from .simulate3d import Trajectory3D, simulate3d
from .spiral import (
    SpiralEquilibrium, linearize_spiral, locked_linearization, spiral_for, spiral_modes,
    steady_spiral, straight_glide3d)
from .vehicle import (
    ActuatorLimits, ThreeD, Vehicle, load_vehicle, rogue, rogue_path, shipped_vehicle,
    slocum_shallow, slocum_shallow_path, vehicle_path)

__all__ = [
    'INTEGRAL_OUTPUTS', 'PAPER_Q', 'PAPER_R', 'GlideController', 'design_integral_lqr',
    'design_lqr', 'dlqr', 'integral_output_matrix', 'integral_outputs', 'lqr', 'saturate',
    'DensityProfile', 'Environment', 'net_buoyancy', 'GlideEquilibrium', 'angle_of_attack',
    'feasible_glide_angles', 'paper_glides',
    'steady_glide', 'DesignError', 'DimensionError', 'GliderError', 'InfeasibleGlideError',
    'VehicleParameterError', 'InfeasibleSpiralError', 'PAPER_STATE_NAMES', 'c2d', 'ctrb',
    'ctrb_rank', 'linearize',
    'linearize_1dof', 'linearize_full', 'obsv', 'obsv_rank', 'output_matrix', 'paper_state',
    'INPUT_NAMES', 'IX', 'STATE_NAMES', 'GliderModel', 'GliderModel1DOF', 'apply_limits',
    'glide_angle', 'speed', 'Trajectory', 'simulate', 'simulate_linear', 'ActuatorLimits',
    'Vehicle', 'load_vehicle', 'rogue', 'rogue_path', 'ThreeD', 'shipped_vehicle',
    'vehicle_path', 'slocum_shallow', 'slocum_shallow_path',
    'INPUT_NAMES_3D', 'IX3', 'STATE_NAMES_3D', 'GliderModel3D', 'MassServo', 'apply_limits3d',
    'embed_planar', 'reduce_planar', 'saturate3d', 'Trajectory3D', 'simulate3d',
    'SpiralEquilibrium', 'linearize_spiral', 'locked_linearization', 'spiral_for',
    'spiral_modes', 'steady_spiral', 'straight_glide3d',
]
