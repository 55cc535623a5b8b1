"""One campaign run, and a batch of them: what a Dask worker executes (no Dask here).

Run ``i`` of a :class:`~glider_sim.campaign.spec.CampaignSpec`: its grid point and draws
and its noise seed from ``SeedSequence([seed, i])`` alone (so the row does not depend on
the worker, the batch or the order), the spec's parameters with the run's values set, the
configs built strictly by :func:`glider_sim.fast_time.flight_from_parameters`, the flight
flown by :func:`glider_sim.fast_time.fly`, its metrics and success. A run whose values
cannot be flown (an infeasible initial glide, a glide path outside the limits) is a row
with ``error`` set and no metrics; so is a run whose numbers break down (a numerical
error: ``LinAlgError``, ``OverflowError``, ``ZeroDivisionError``, ...: the row's error
names it), so that one such run does not stop the campaign. The vehicle lost in flight is a
failed run with ``lost`` set.
"""

import time
from collections import OrderedDict
from typing import Dict, Iterable, List

import numpy as np

from glider_dynamics import GliderError
from glider_ros.config import ConfigError
from glider_sim.campaign.metrics import SLOCUM_METRICS, SlocumTrack, flight_metrics, judge

#: Vehicles with changes, per worker process: {(spec key, changes): Vehicle}.
_VEHICLES: 'OrderedDict' = OrderedDict()


def _vehicle(spec, changes):
    from glider_sim.campaign.spec import changed_vehicle
    if not changes:
        return spec.vehicle
    key = (spec.key, tuple(sorted(changes.items())))
    vehicle = _VEHICLES.get(key)
    if vehicle is None:
        vehicle = _VEHICLES[key] = changed_vehicle(spec.vehicle, changes)
        while len(_VEHICLES) > 64:
            _VEHICLES.popitem(last=False)
    return vehicle


def _check_initial(sim):
    """A steady initial glide outside the true vehicle's actuator ranges is no glide the
    vehicle can fly (the simulator would clamp it at the first step)."""
    from glider_dynamics import IX
    lim = sim.true_vehicle.actuators
    s = sim.initial_state
    for name, lo, hi, unit in (('rp1', lim.rp1_min, lim.rp1_max, 'm'),
                               ('rp3', lim.rp3_min, lim.rp3_max, 'm'),
                               ('mb', lim.mb_min, lim.mb_max, 'kg')):
        if not lo <= s[IX[name]] <= hi:
            raise ConfigError(f'initial glide ({sim.initial.describe()}) outside the actuator '
                              f'ranges: {name} = {s[IX[name]]:.4g} {unit} not in '
                              f'[{lo:g}, {hi:g}]')


def run_one(spec, index: int) -> Dict:
    """The results row of run ``index`` (the columns of ``spec.columns()``)."""
    from glider_sim import fast_time
    start = time.perf_counter()
    levels, drawn, seed = spec.draw_run(index)
    row = {'run': index, 'seed': seed, **levels, **drawn}
    params, changes = spec.overrides(levels, drawn)
    metrics = None
    error = ''
    try:
        vehicle = _vehicle(spec, changes)
        flight = fast_time.flight_from_parameters(spec.flight, params, strict=True,
                                                  vehicle=vehicle)
        _check_initial(flight.simulator)
        slocum = None
        if any(m in spec.metrics for m in SLOCUM_METRICS):
            slocum = SlocumTrack(flight.observer.glide.alpha)
        result = fast_time.fly(flight, seed=seed, duration=spec.duration,
                               on_measurement=slocum)
        metrics = flight_metrics(result, flight, spec, slocum)
    except (ConfigError, GliderError) as exc:
        error = ' '.join(str(exc).split())
    except (np.linalg.LinAlgError, ArithmeticError) as exc:     # the numbers broke down
        error = ' '.join(f'{type(exc).__name__}: {exc}'.split())
    if metrics is None:
        row.update({m: None for m in spec.metrics})
        row.update(success=False, failed='error')
    else:
        failed = judge(metrics, spec)
        row.update({m: metrics[m] for m in spec.metrics})
        row.update(success=not failed, failed=','.join(failed))
    row.update(error=error, wall_s=time.perf_counter() - start)
    return row


def run_batch(spec, indices: Iterable[int]) -> List[Dict]:
    """The rows of runs ``indices``, in that order (a Dask task)."""
    return [run_one(spec, int(i)) for i in indices]


def warm_up() -> bool:
    """A first short flight in this process (imports and first-call costs), e.g. on every
    worker before a timed campaign: ``client.run(warm_up)``."""
    from glider_sim import fast_time
    fast_time.fly(fast_time.load_flight('section4'), seed=0, duration=1.0)
    return True


def process_cpu_seconds() -> float:
    """CPU time of this process so far [s] (user + system)."""
    import resource
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime
