"""The campaign spec: a YAML mapping, validated into a :class:`CampaignSpec` (no rclpy, no
Dask).

``CampaignSpec.from_parameters(mapping, base_dir=...)`` is the one home of the spec's
defaults and checks; it is always strict: the first problem raises
:class:`~glider_ros.config.ConfigError` naming the key (``runs=-3: must be a whole number
>= 1``, ``draw.simulator:mismatch.K_L: unknown distribution 'gauss' ...``). The keys (see
docs/campaigns.md for the reference):

``mission``
    ``section4`` (the paper's 45 to 30 deg experiment), ``sawtooth`` (the 3-yo mission) or
    ``glide_step`` (section IV's files from ``glide_step.start`` to ``glide_step.target``).
``runs``, ``seed``
    Runs per grid point (>= 1) and the master seed (>= 0). Run ``i`` draws its values and
    its noise seed from ``numpy.random.SeedSequence([seed, i])`` alone.
``duration``, ``vehicle``, ``params_files``, ``parameters``
    Simulated time [s]; the vehicle (a shipped name, a file, or ``{file, set}`` with dotted
    vehicle keys changed); more ROS parameter files; fixed ``node:key`` values.
``grid``, ``draw``
    Axes (every combination is flown, ``runs`` times each) and per-run distributions
    (``uniform: [lo, hi]``, ``normal: [mean, std]`` with ``truncate: [lo, hi]``, ``choice:
    [...]``). An entry's name is a target (``simulator:mismatch.K_L``,
    ``simulator:disturbance.current[1]``, ``vehicle:actuators.u4_max``) or a level name
    with ``sets: [targets]`` (or none: a level that distributions refer to, as in
    ``uniform: [1 - delta, 1 + delta]``).
``success``, ``metrics``, ``plot``
    The success criteria, the metric columns kept, the standard plot.

Every value drawn maps to the flat parameter names of the nodes, so a run is the shipped
parameter files plus these overrides, built by ``SimulatorConfig``/``ObserverConfig``/
``ControllerConfig``/``MissionConfig.from_parameters(..., strict=True)``.
"""

import copy
import dataclasses
import hashlib
import json
import math
import re
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from glider_ros.config import ConfigError, ParameterReader

#: Missions and the fast-time flight each flies.
MISSIONS = {'section4': 'section4', 'sawtooth': 'sawtooth', 'glide_step': 'section4'}
#: The top-level keys of a spec.
KEYS = ('campaign', 'name', 'mission', 'runs', 'seed', 'duration', 'vehicle', 'glide_step',
        'params_files', 'parameters', 'grid', 'draw', 'success', 'metrics', 'plot')
#: Keys that do not change the runs (left out of the campaign's key: a resumed campaign
#: may rename itself or change its plot).
PRESENTATION = ('name', 'plot')
#: The spec format this code reads (``campaign: 1``).
FORMAT = 1
NODES = ('simulator', 'observer', 'controller', 'mission')
#: The glide step's defaults: from the steady 45 deg dive to the 30 deg dive, 0.3 m/s.
GLIDE_STEP = {'start': {'glide_angle': -45.0, 'speed': 0.3},
              'target': {'glide_angle': -30.0, 'speed': 0.3}}
SUCCESS_KEYS = ('glide_within', 'speed_within', 'by', 'window', 'no_actuator_stops',
                'no_loss', 'mission_done')
PLOT_KINDS = {'envelope': ('x', 'metrics', 'label', 'xlabel'),
              'region': ('x', 'y', 'panels', 'xlabel', 'ylabel'),
              'histogram': ('columns', 'bins', 'ratio')}
#: Columns every results table has, besides the axes, the draws and the metrics.
RUN_COLUMNS = ('run', 'seed')
OUTCOME_COLUMNS = ('success', 'failed', 'error', 'wall_s')
#: The most runs a campaign may have (``runs`` times the grid points): its list of runs and
#: its table must fit in the client's memory (10 million rows are about 2 GB of table).
MAX_RUNS = 10_000_000
#: The most values a ``linspace`` axis may have (each value is checked when the spec is
#: read; a grid is a product of its axes, so :data:`MAX_RUNS` bounds it as a whole).
MAX_LINSPACE = 10_000
#: The longest simulated time of a run [s] (about 28 h; the longest shipped flight is
#: 30000 s): a run keeps its trajectory in memory.
MAX_DURATION = 100_000.0

_TARGET = re.compile(r'^(?P<node>[a-z_]+):(?P<key>[A-Za-z0-9_.]+)(?:\[(?P<index>\d+)\])?$')
_NUM = r'[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?'
_LEVEL_EXPR = re.compile(rf'^\s*(?:(?P<a>{_NUM})\s*(?P<op>[-+])\s*)?(?:(?P<b>{_NUM})\s*\*\s*)?'
                         r'(?P<neg>-)?\s*(?P<name>[A-Za-z_]\w*)\s*$')
_NAME = re.compile(r'^[A-Za-z_][\w.]*$')


def _fail(where: str, message: str):
    raise ConfigError(f'{where}: {message}' if where else message)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _finite(value) -> bool:
    return _is_number(value) and math.isfinite(value)


@dataclasses.dataclass(frozen=True)
class Target:
    """Where a value goes: a node's flat parameter (``node:key`` or ``node:key[i]`` for an
    element of a list) or a field of the vehicle (``vehicle:K_D``,
    ``vehicle:actuators.u4_max``), which every node then assumes."""

    node: str
    key: str
    index: Optional[int] = None

    def __str__(self):
        return f'{self.node}:{self.key}' + ('' if self.index is None else f'[{self.index}]')


@dataclasses.dataclass(frozen=True)
class Value:
    """A distribution argument: ``constant + coefficient * level`` (a number, or an
    expression of a grid level such as ``1 - delta``, ``0.5 * delta``)."""

    constant: float
    coefficient: float = 0.0
    level: Optional[str] = None

    def __call__(self, levels: Mapping[str, Any]) -> float:
        if self.level is None:
            return self.constant
        return self.constant + self.coefficient * float(levels[self.level])

    def __str__(self):
        if self.level is None:
            return repr(self.constant)
        return f'{self.constant!r} + {self.coefficient!r} * {self.level}'


@dataclasses.dataclass(frozen=True)
class Axis:
    """A grid axis: its name (the table column), values and the targets it sets (none: a
    level only). An axis of named cases has labels for values and, per label, its own
    ``((target, value), ...)`` in ``cases``."""

    name: str
    values: Tuple[Any, ...]
    sets: Tuple[Target, ...] = ()
    cases: Optional[Tuple[Tuple[Tuple[Target, Any], ...], ...]] = None

    def settings(self, value):
        """``((target, value), ...)`` that the axis value ``value`` sets."""
        if self.cases is not None:
            return self.cases[self.values.index(value)]
        return tuple((target, value) for target in self.sets)


@dataclasses.dataclass(frozen=True)
class Draw:
    """A per-run distribution: ``uniform`` (args lo, hi), ``normal`` (mean, std, optionally
    truncated to ``truncate`` by the inverse CDF) or ``choice`` (the values)."""

    name: str
    kind: str
    args: Tuple[Any, ...]
    truncate: Optional[Tuple[float, float]] = None
    sets: Tuple[Target, ...] = ()

    def bounds(self, levels: Mapping[str, Any]) -> Tuple[Any, ...]:
        """The arguments evaluated at ``levels``."""
        if self.kind == 'choice':
            return self.args
        return tuple(a(levels) for a in self.args)

    def sample(self, rng: np.random.Generator, levels: Mapping[str, Any]):
        """One value, from ``rng`` (one call whatever the arguments, so that each draw uses
        the same stream position however the others are set)."""
        u = rng.random()
        if self.kind == 'choice':
            return self.args[min(int(u * len(self.args)), len(self.args) - 1)]
        a, b = self.bounds(levels)
        if self.kind == 'uniform':
            return a + (b - a) * u
        from scipy.special import ndtr, ndtri
        if b == 0.0:
            return a
        lo, hi = (0.0, 1.0) if self.truncate is None else (
            float(ndtr((self.truncate[0] - a) / b)), float(ndtr((self.truncate[1] - a) / b)))
        p = lo + (hi - lo) * u
        if self.truncate is None and not 0.0 < p < 1.0:
            p = min(max(p, 1e-300), 1.0 - 1e-16)
        x = a + b * float(ndtri(p))
        if self.truncate is not None:
            x = min(max(x, self.truncate[0]), self.truncate[1])
        return x


@dataclasses.dataclass(frozen=True)
class Success:
    """The success criteria. Single-path missions (``section4``, ``glide_step``): the true
    glide angle within ``glide_within`` [deg] and the speed within ``speed_within`` [m/s]
    of the target glide path at every step from ``by`` [s] to the end; the sawtooth: the
    same tolerances on the mean glide of the last ``window`` [s] of every dive and climb,
    and the mission done. Both: no actuator travel stop (moving mass, ballast tank) hit and
    no loss of the vehicle, unless turned off."""

    glide_within: float = 1.0
    speed_within: float = 0.01
    by: Optional[float] = None
    window: float = 20.0
    no_actuator_stops: bool = True
    no_loss: bool = True
    mission_done: bool = False


@dataclasses.dataclass(frozen=True)
class PlotSpec:
    """The standard plot of a campaign: ``envelope`` (the success rate, with its confidence
    interval, and ``metrics`` against the level ``x``), ``region`` (success over the grid
    ``x`` by ``y``, one panel per combination of ``panels``) or ``histogram`` (the
    distributions of ``columns``, and of a dimensionless metric ``ratio`` beside them)."""

    kind: str
    x: Optional[str] = None
    y: Optional[str] = None
    panels: Tuple[str, ...] = ()
    metrics: Tuple[str, ...] = ()
    columns: Tuple[str, ...] = ()
    bins: int = 30
    ratio: Optional[str] = None
    label: Optional[str] = None
    xlabel: Optional[str] = None
    ylabel: Optional[str] = None


@dataclasses.dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign; :meth:`from_parameters` (or :meth:`from_yaml`) makes one.

    Attributes
    ----------
    name, mission, flight : str
        The campaign's name, its mission and the fast-time flight that flies it.
    runs, seed : int
        Runs per grid point and the master seed.
    duration : float
        Simulated time of a run [s].
    vehicle : Vehicle
        The vehicle of every node (the simulator applies its mismatch to it).
    params : dict
        ``{node: flat parameters}``: the shipped files, ``params_files`` and ``parameters``.
    grid, draw : tuple
        The :class:`Axis` and :class:`Draw` entries, in the spec's order.
    success : Success
    metrics : tuple of str
        The metric columns kept (:data:`glider_sim.campaign.metrics.METRICS`).
    plot : PlotSpec or None
    source : dict
        The spec as given (for the record and the identity).
    key : str
        The campaign's identity: a hash of the spec (but its name and plot), the parameters
        it resolved to and the vehicle (a resumed campaign must have the same).
    """

    name: str
    mission: str
    flight: str
    runs: int
    seed: int
    duration: float
    vehicle: Any
    params: Dict[str, dict]
    grid: Tuple[Axis, ...] = ()
    draw: Tuple[Draw, ...] = ()
    success: Success = Success()
    metrics: Tuple[str, ...] = ()
    plot: Optional[PlotSpec] = None
    source: dict = dataclasses.field(default_factory=dict)
    key: str = ''

    @property
    def shape(self) -> Tuple[int, ...]:
        """The grid's shape (axes in the spec's order)."""
        return tuple(len(a.values) for a in self.grid)

    @property
    def points(self) -> int:
        """Grid points (1 without a grid)."""
        return math.prod(self.shape) if self.grid else 1

    @property
    def total(self) -> int:
        """Runs in all: ``runs`` per grid point."""
        return self.points * self.runs

    @property
    def single_path(self) -> bool:
        """The mission flies one glide path (not the sawtooth)."""
        return self.mission != 'sawtooth'

    def levels(self, index: int) -> Dict[str, Any]:
        """``{axis name: value}`` of run ``index``'s grid point (runs of one point are
        consecutive: ``index = point * runs + repeat``)."""
        if not 0 <= index < self.total:
            raise IndexError(f'run {index} is not in 0..{self.total - 1}')
        if not self.grid:
            return {}
        point = np.unravel_index(index // self.runs, self.shape)
        return {a.name: a.values[int(i)] for a, i in zip(self.grid, point)}

    def draw_run(self, index: int):
        """``(levels, drawn, noise_seed)`` of run ``index``: from
        ``SeedSequence([seed, index])`` alone (its first child draws the values in the
        spec's order, its second gives the simulator's noise seed)."""
        levels = self.levels(index)
        draws, noise = np.random.SeedSequence([self.seed, index]).spawn(2)
        rng = np.random.default_rng(draws)
        drawn = {d.name: d.sample(rng, levels) for d in self.draw}
        return levels, drawn, int(noise.generate_state(1)[0])

    def overrides(self, levels: Mapping[str, Any], drawn: Mapping[str, Any]):
        """``(params, vehicle changes)`` of a run: ``{node: flat parameters}`` (copies) with
        the run's values set, and ``{dotted vehicle key: value}``."""
        params = {node: dict(p) for node, p in self.params.items()}
        vehicle = {}
        for axis in self.grid:
            for target, value in axis.settings(levels[axis.name]):
                _set(params, vehicle, target, value)
        for entry in self.draw:
            for target in entry.sets:
                _set(params, vehicle, target, drawn[entry.name])
        return params, vehicle

    def columns(self) -> Tuple[str, ...]:
        """The results table's columns, in order."""
        return (RUN_COLUMNS + tuple(a.name for a in self.grid) + tuple(d.name for d in self.draw)
                + self.metrics + OUTCOME_COLUMNS)

    def record(self) -> dict:
        """What a results folder keeps to recognise the campaign: its key, the spec as
        given and what it resolved to."""
        return {'format': FORMAT, 'key': self.key, 'name': self.name, 'total': self.total,
                'mission': self.mission, 'runs': self.runs,
                'grid': [{'name': a.name, 'values': list(a.values),
                          'sets': [str(t) for t in a.sets]} for a in self.grid],
                'metrics': list(self.metrics),
                'success': dataclasses.asdict(self.success),
                'plot': None if self.plot is None else dataclasses.asdict(self.plot),
                'spec': self.source, 'resolved': _resolved(self)}

    @classmethod
    def from_yaml(cls, path) -> 'CampaignSpec':
        """Read and validate a spec file (relative paths in it are from its folder)."""
        import yaml
        path = Path(path)
        try:
            data = yaml.safe_load(path.read_text(encoding='utf-8'))
        except FileNotFoundError:
            raise ConfigError(f'campaign spec {path}: no such file') from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f'campaign spec {path}: cannot be read ({exc})') from exc
        except yaml.YAMLError as exc:
            raise ConfigError(f'campaign spec {path} is not valid YAML: '
                              + ' '.join(str(exc).split())) from exc
        return cls.from_parameters(data, base_dir=path.parent)

    @classmethod
    def from_parameters(cls, data: Mapping, *, base_dir=None) -> 'CampaignSpec':
        """Validate a spec mapping (strict: the first problem raises ConfigError naming
        the key); ``base_dir``: the folder of relative paths (default: the current one)."""
        from glider_sim import fast_time
        from glider_sim.campaign.metrics import metric_names

        if not isinstance(data, dict):
            _fail('', 'a campaign spec must be a mapping of the keys '
                  + ', '.join(KEYS))
        for key in data:
            if key not in KEYS:
                _fail('', f'unknown key {key!r} (the keys: {", ".join(KEYS)})')
        base = Path('.') if base_dir is None else Path(base_dir)
        version = data.get('campaign', FORMAT)
        if version != FORMAT:
            _fail('campaign', f'format {version!r} is not {FORMAT}, the one this code reads')
        for key in ('mission', 'runs', 'seed'):
            if key not in data:
                _fail('', f'missing key {key!r}')
        mission = data['mission']
        if not isinstance(mission, str) or mission not in MISSIONS:
            _fail('mission', f'{mission!r} is not one of {", ".join(MISSIONS)}')
        runs = _count('runs', data['runs'], 1)
        seed = _count('seed', data['seed'], 0)
        name = data.get('name', mission)
        if not isinstance(name, str) or not name.strip():
            _fail('name', 'must be a non-empty string')
        vehicle = _vehicle(data.get('vehicle'), base)

        # The base parameters: the mission's files, params_files, the glide step, fixed ones.
        files = data.get('params_files', [])
        if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
            _fail('params_files', 'must be a list of file names')
        paths = [_file(f, base, f'params_files[{i}]') for i, f in enumerate(files)]
        flight = MISSIONS[mission]
        try:
            params = fast_time.flight_parameters(flight, paths)
        except ConfigError as exc:
            _fail('params_files', str(exc))
        for node in params:
            params[node].pop('vehicle_file', None)
        if mission == 'glide_step':
            _glide_step(params, data.get('glide_step', {}))
        elif 'glide_step' in data:
            _fail('glide_step', 'is for mission glide_step only')
        fixed = data.get('parameters', {})
        if not isinstance(fixed, dict):
            _fail('parameters', 'must be a mapping of node:key to values')
        vehicle_changes = {}
        for key, value in fixed.items():
            target = _target(key, f'parameters.{key}', params)
            _set(params, vehicle_changes, target, value)
            _check_value(target, value, params, vehicle, f'parameters.{key}')
        if vehicle_changes:
            vehicle = _changed_vehicle(vehicle, vehicle_changes, 'parameters')
        if 'duration' in data:
            duration = data['duration']
            if not (_finite(duration) and duration > 0):
                _fail('duration', f'{duration!r}: must be a finite number > 0 [s]')
            if duration > MAX_DURATION:
                _fail('duration', f'{duration!r}: at most {MAX_DURATION:g} s (MAX_DURATION)')
            duration = float(duration)
        else:
            duration = float(params['simulator'].get('duration', 0.0))
        if runs > MAX_RUNS:
            _fail('', f'runs={runs!r}: at most {MAX_RUNS} runs in a campaign (MAX_RUNS)')

        grid = _grid(data.get('grid', {}), params, vehicle)
        points = math.prod(len(a.values) for a in grid)
        if points * runs > MAX_RUNS:
            _fail('grid', f'{points} grid points x {runs} runs = {points * runs} runs: at most '
                  f'{MAX_RUNS} runs in a campaign (MAX_RUNS)')
        levels = {a.name: a.values for a in grid}
        draw = _draws(data.get('draw', {}), params, vehicle, levels)
        _no_overlap(grid, draw)
        success = _success(data.get('success', {}), mission, duration)
        available = metric_names(mission)
        metrics = data.get('metrics', list(available))
        if not isinstance(metrics, list) or not metrics:
            _fail('metrics', 'must be a non-empty list of metric names')
        for m in metrics:
            if m not in available:
                _fail('metrics', f'unknown metric {m!r} for mission {mission} (choose from '
                      f'{", ".join(available)})')
        if len(set(metrics)) != len(metrics):
            _fail('metrics', 'lists a metric twice')
        names = [a.name for a in grid] + [d.name for d in draw]
        clash = set(names) & (set(metrics) | set(RUN_COLUMNS) | set(OUTCOME_COLUMNS))
        if clash:
            _fail('grid/draw', f'{sorted(clash)[0]!r} is also the name of a column')
        plot = _plot(data.get('plot'), grid, metrics, names)

        # The base flight must build (catches bad fixed parameters and infeasible paths).
        try:
            fast_time.flight_from_parameters(flight, params, strict=True, vehicle=vehicle)
        except ConfigError as exc:
            _fail('parameters', f'the flight does not build: {exc}')
        source = json.loads(json.dumps(data, default=str))
        spec = cls(name=name, mission=mission, flight=flight, runs=runs, seed=seed,
                   duration=duration, vehicle=vehicle, params=params, grid=grid, draw=draw,
                   success=success, metrics=tuple(metrics), plot=plot, source=source)
        runs_only = {k: v for k, v in source.items() if k not in PRESENTATION}
        key = hashlib.sha256(json.dumps(
            {'spec': runs_only, 'resolved': _resolved(spec)}, sort_keys=True,
            default=repr).encode()).hexdigest()
        return dataclasses.replace(spec, key=key)


def _resolved(spec):
    return {'params': spec.params, 'vehicle': spec.vehicle.to_mapping(),
            'duration': spec.duration}


# -- pieces -----------------------------------------------------------------------------------
def _count(key, value, minimum):
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        _fail('', f'{key}={value!r}: must be a whole number >= {minimum}')
    return value


def _file(name, base, where):
    """A file name of the spec: ``{package/folder/name}`` (an installed file) or a path
    (relative: from the spec's folder); it must exist."""
    from glider_sim import fast_time
    if name.startswith('{') and name.endswith('}'):
        parts = name[1:-1].split('/')
        if len(parts) != 3:
            _fail(where, f'{name!r}: a package file is {{package/folder/name}}')
        path = Path(fast_time.share_file(parts[0], parts[2], parts[1]))
    else:
        path = Path(name)
        if not path.is_absolute():
            path = base / path
    if not path.is_file():
        _fail(where, f'{name!r}: no such file ({path})')
    return str(path)


def _vehicle(value, base):
    from glider_dynamics import GliderError, Vehicle, load_vehicle
    from glider_dynamics.vehicle import SHIPPED_VEHICLES, shipped_vehicle
    changes = {}
    if value is None:
        value = 'rogue'
    if isinstance(value, dict):
        for key in value:
            if key not in ('file', 'set'):
                _fail('vehicle', f'unknown key {key!r} (file, set)')
        changes = value.get('set', {})
        if not isinstance(changes, dict):
            _fail('vehicle.set', 'must be a mapping of vehicle keys to values')
        value = value.get('file', 'rogue')
    if not isinstance(value, str):
        _fail('vehicle', 'must be a shipped vehicle name, a file or {file, set}')
    try:
        if value in SHIPPED_VEHICLES:
            vehicle = shipped_vehicle(value)
        else:
            vehicle = load_vehicle(_file(value, base, 'vehicle'))
    except GliderError as exc:
        _fail('vehicle', str(exc))
    assert isinstance(vehicle, Vehicle)
    return _changed_vehicle(vehicle, changes, 'vehicle.set') if changes else vehicle


def _flat_vehicle(vehicle):
    out = {}
    for key, value in vehicle.to_mapping().items():
        if key == 'actuators':
            out.update({f'actuators.{k}': v for k, v in value.items()})
        elif _is_number(value):
            out[key] = value
    return out


def changed_vehicle(vehicle, changes: Mapping[str, float]):
    """``vehicle`` with the dotted planar keys of ``changes`` set (validated again);
    raise :class:`~glider_dynamics.GliderError`."""
    from glider_dynamics import Vehicle
    data = vehicle.to_mapping()
    for key, value in changes.items():
        node = data
        parts = key.split('.')
        for part in parts[:-1]:
            node = node[part]
        node[parts[-1]] = value
    return Vehicle.from_mapping(data, name=data.get('name', 'vehicle'))


def _changed_vehicle(vehicle, changes, where):
    from glider_dynamics import GliderError
    known = _flat_vehicle(vehicle)
    for key, value in changes.items():
        if key not in known:
            _fail(where, f'unknown vehicle key {key!r}')
        if not _finite(value):
            _fail(where, f'{key}={value!r}: must be a finite number')
    try:
        return changed_vehicle(vehicle, changes)
    except GliderError as exc:
        _fail(where, str(exc))


def _glide_step(params, value):
    if not isinstance(value, dict):
        _fail('glide_step', 'must be a mapping with start and target')
    step = copy.deepcopy(GLIDE_STEP)
    for part, given in value.items():
        if part not in step:
            _fail('glide_step', f'unknown key {part!r} (start, target)')
        if not isinstance(given, dict):
            _fail(f'glide_step.{part}', 'must be a mapping with glide_angle and speed')
        for key, v in given.items():
            if key not in step[part]:
                _fail(f'glide_step.{part}', f'unknown key {key!r} (glide_angle, speed)')
            if not _finite(v) or (key == 'speed' and v <= 0):
                _fail(f'glide_step.{part}.{key}', f'{v!r}: must be a finite number'
                      + (' > 0' if key == 'speed' else ''))
            step[part][key] = float(v)
    sim = params['simulator']
    sim['initial.glide_angle'] = step['start']['glide_angle']
    sim['initial.speed'] = step['start']['speed']
    sim['initial.ballast'] = math.nan
    for node in ('controller', 'observer'):
        params[node]['glide_path.angle'] = step['target']['glide_angle']
        params[node]['glide_path.speed'] = step['target']['speed']


def _schema(node):
    from glider_control.config import CONTROLLER_SCHEMA, MISSION_SCHEMA
    from glider_estimator.config import SCHEMA as OBSERVER_SCHEMA
    from glider_sim.config import SCHEMA as SIMULATOR_SCHEMA
    return {'simulator': SIMULATOR_SCHEMA, 'observer': OBSERVER_SCHEMA,
            'controller': CONTROLLER_SCHEMA, 'mission': MISSION_SCHEMA}[node]


def _target(text, where, params):
    if not isinstance(text, str):
        _fail(where, f'{text!r} is not a target (node:key)')
    m = _TARGET.match(text)
    if not m:
        _fail(where, f'{text!r} is not a target: node:key, node:key[index] or vehicle:key')
    node, key, index = m['node'], m['key'], m['index']
    index = None if index is None else int(index)
    if node == 'vehicle':
        if index is not None:
            _fail(where, f'{text!r}: vehicle keys take no index')
        return Target(node, key)
    if node not in NODES:
        _fail(where, f'{text!r}: unknown node {node!r} (the nodes: {", ".join(NODES)}, '
              'or vehicle)')
    if node not in params:
        _fail(where, f'{text!r}: this mission has no {node} node')
    schema = {p.name: p for p in _schema(node)}
    if key not in schema:
        _fail(where, f'{text!r}: the {node} has no parameter {key!r}')
    if key == 'vehicle_file':
        _fail(where, f'{text!r}: give the vehicle with the spec\'s vehicle key')
    default = schema[key].default
    if index is not None:
        current = params[node].get(key, default)
        if not isinstance(default, (list, tuple)) or not isinstance(current, (list, tuple)):
            _fail(where, f'{text!r}: {key} is not a list')
        if index >= len(current):
            _fail(where, f'{text!r}: {key} has {len(current)} values')
    return Target(node, key, index)


def _set(params, vehicle, target, value):
    if target.node == 'vehicle':
        vehicle[target.key] = value
        return
    node = params[target.node]
    if target.index is None:
        node[target.key] = value
    else:
        default = {p.name: p for p in _schema(target.node)}[target.key].default
        values = list(node.get(target.key, default))
        values[target.index] = value
        node[target.key] = values


def _check_value(target, value, params, vehicle, where):
    """A value set on ``target`` must pass its parameter's check (or the vehicle's)."""
    from glider_dynamics import GliderError
    if target.node == 'vehicle':
        known = _flat_vehicle(vehicle)
        if target.key not in known:
            _fail(where, f'{target}: unknown vehicle key {target.key!r}')
        if not _finite(value):
            _fail(where, f'{target}={value!r}: must be a finite number')
        try:
            changed_vehicle(vehicle, {target.key: value})
        except GliderError as exc:
            _fail(where, f'{target}={value!r}: {exc}')
        return
    trial = {n: dict(p) for n, p in params.items()}
    _set(trial, {}, target, value)
    try:
        ParameterReader(_schema(target.node), {target.key: trial[target.node][target.key]},
                        strict=True)
    except ConfigError as exc:
        reason = str(exc)
        if reason.startswith(f'{target.key}='):
            reason = reason.split(': ', 1)[-1]
        _fail(where, f'{value!r} for {target}: {reason}')


def _entry(name, where, value, params):
    """``(sets, rest)`` of a grid or draw entry."""
    if not isinstance(name, str) or not name or any(c.isspace() for c in name):
        _fail(where, f'{name!r} is not a name (a target node:key, or a level name)')
    if ':' not in name and not _NAME.match(name):
        _fail(where, f'{name!r} is not a level name (letters, digits, _ and .)')
    sets = None
    if isinstance(value, dict) and 'sets' in value:
        value = dict(value)
        sets = value.pop('sets')
        if isinstance(sets, str):
            sets = [sets]
        if not isinstance(sets, list):
            _fail(f'{where}.sets', 'must be a list of targets (node:key)')
        sets = tuple(_target(s, f'{where}.sets', params) for s in sets)
    elif ':' in name:
        sets = (_target(name, where, params),)
    else:
        sets = ()
    return sets, value


def _grid(grid, params, vehicle):
    if not isinstance(grid, dict):
        _fail('grid', 'must be a mapping of axis names to values')
    axes = []
    for name, value in grid.items():
        where = f'grid.{name}'
        if isinstance(value, dict) and set(value) == {'cases'}:
            axes.append(_cases(name, where, value['cases'], params, vehicle))
            continue
        sets, value = _entry(name, where, value, params)
        if isinstance(value, dict):
            if set(value) == {'values'}:
                value = value['values']
            elif set(value) == {'linspace'}:
                ls = value['linspace']
                if not (isinstance(ls, list) and len(ls) == 3 and _finite(ls[0])
                        and _finite(ls[1]) and isinstance(ls[2], int)
                        and not isinstance(ls[2], bool) and ls[2] >= 1):
                    _fail(f'{where}.linspace', f'{ls!r}: must be [start, stop, count >= 1]')
                if ls[2] > MAX_LINSPACE:
                    _fail(f'{where}.linspace', f'count {ls[2]}: at most {MAX_LINSPACE} values '
                          '(MAX_LINSPACE)')
                value = [float(v) for v in np.linspace(ls[0], ls[1], ls[2])]
            else:
                _fail(where, f'{sorted(value)!r}: give values: [...] or linspace: '
                      '[start, stop, count] (and sets: [...]), or cases: {label: '
                      '{target: value, ...}, ...}')
        if not isinstance(value, list) or not value:
            _fail(where, 'must be a non-empty list of values')
        if not (all(_finite(v) for v in value) or all(isinstance(v, str) for v in value)
                or all(isinstance(v, bool) for v in value)):
            _fail(where, 'values must be all finite numbers, all strings or all booleans')
        if len(set(map(repr, value))) != len(value):
            _fail(where, 'lists a value twice')
        if not sets and not all(_finite(v) for v in value):
            _fail(where, 'a level (an axis that sets nothing) must have numbers')
        for v in value:
            for target in sets:
                _check_value(target, v, params, vehicle, where)
        axes.append(Axis(name, tuple(value), sets))
    return tuple(axes)


def _cases(name, where, cases, params, vehicle):
    """An axis of named cases: ``{label: {target: value, ...}, ...}``."""
    if ':' in name or not _NAME.match(name):
        _fail(where, f'{name!r}: an axis of cases needs a level name (letters, digits, _)')
    if not isinstance(cases, dict) or not cases:
        _fail(f'{where}.cases', 'must be a mapping of labels to {target: value} mappings')
    labels, settings, sets = [], [], []
    for label, given in cases.items():
        if not isinstance(label, str):
            _fail(f'{where}.cases', f'{label!r}: the labels must be strings')
        if given is None:
            given = {}
        if not isinstance(given, dict):
            _fail(f'{where}.cases.{label}', 'must be a mapping of targets to values')
        case = []
        for key, v in given.items():
            target = _target(key, f'{where}.cases.{label}', params)
            _check_value(target, v, params, vehicle, f'{where}.cases.{label}')
            case.append((target, v))
            if target not in sets:
                sets.append(target)
        labels.append(label)
        settings.append(tuple(case))
    if vehicle is not None:
        for label, case in zip(labels, settings):
            changes = {t.key: v for t, v in case if t.node == 'vehicle'}
            if changes:
                _changed_vehicle(vehicle, changes, f'{where}.cases.{label}')
    return Axis(name, tuple(labels), tuple(sets), tuple(settings))


def _value(arg, where, levels):
    if _finite(arg):
        return Value(float(arg))
    if isinstance(arg, str):
        m = _LEVEL_EXPR.match(arg)
        if m:
            level = m['name']
            if level not in levels:
                _fail(where, f'{arg!r}: {level!r} is not a grid axis')
            if not all(_finite(v) for v in levels[level]):
                _fail(where, f'{arg!r}: the axis {level!r} is not numeric')
            coefficient = float(m['b']) if m['b'] else 1.0
            if m['neg']:
                coefficient = -coefficient
            constant = float(m['a']) if m['a'] else 0.0
            if m['op'] == '-':
                coefficient = -coefficient
            return Value(constant, coefficient, level)
    _fail(where, f'{arg!r}: a distribution argument is a finite number or an expression of '
          "a grid level ('1 - delta', '0.5 * delta')")


def _draws(draw, params, vehicle, levels):
    import itertools
    if not isinstance(draw, dict):
        _fail('draw', 'must be a mapping of names to distributions')
    out = []
    kinds = ('uniform', 'normal', 'choice')
    for name, value in draw.items():
        where = f'draw.{name}'
        sets, value = _entry(name, where, value, params)
        if not isinstance(value, dict):
            _fail(where, f'{value!r} is not a distribution (a mapping with one of '
                  f'{", ".join(kinds)})')
        kind = [k for k in value if k in kinds]
        extra = [k for k in value if k not in kinds + ('truncate',)]
        if len(kind) != 1 or extra:
            bad = extra[0] if extra else (kind[1] if kind else None)
            _fail(where, (f'unknown distribution {bad!r}' if bad and len(kind) != 2
                          else 'give exactly one distribution')
                  + f' (choose one of {", ".join(kinds)}; normal may add truncate)')
        kind = kind[0]
        args = value[kind]
        truncate = None
        if kind == 'choice':
            if not isinstance(args, list) or not args or not (
                    all(_finite(v) for v in args) or all(isinstance(v, str) for v in args)):
                _fail(f'{where}.choice', 'must be a non-empty list of numbers or of strings')
            args = tuple(args)
        else:
            if not isinstance(args, list) or len(args) != 2:
                _fail(f'{where}.{kind}', f'{args!r}: needs two values '
                      + ('[lo, hi]' if kind == 'uniform' else '[mean, std]'))
            args = tuple(_value(a, f'{where}.{kind}', levels) for a in args)
        if 'truncate' in value:
            tr = value['truncate']
            if kind != 'normal':
                _fail(f'{where}.truncate', 'is for the normal distribution')
            if not (isinstance(tr, list) and len(tr) == 2 and all(_finite(v) for v in tr)
                    and tr[0] < tr[1]):
                _fail(f'{where}.truncate', f'{tr!r}: must be [lo, hi] with lo < hi')
            truncate = (float(tr[0]), float(tr[1]))
        d = Draw(name, kind, args, truncate, sets)
        # The arguments at every grid point, and the values they allow, must be valid.
        used = sorted({a.level for a in args if isinstance(a, Value) and a.level})
        for combo in itertools.product(*(levels[u] for u in used)):
            at = dict(zip(used, combo))
            bounds = d.bounds(at)
            where_at = where + (f' (at {", ".join(f"{k}={v!r}" for k, v in at.items())})'
                                if at else '')
            if kind == 'uniform' and not bounds[0] <= bounds[1]:
                _fail(where_at, f'uniform [{bounds[0]!r}, {bounds[1]!r}]: lo > hi')
            if kind == 'normal' and not bounds[1] >= 0.0:
                _fail(where_at, f'normal std {bounds[1]!r}: must be >= 0')
            if kind == 'normal' and truncate and not truncate[0] <= bounds[0] <= truncate[1] \
                    and bounds[1] == 0.0:
                _fail(where_at, 'normal with std 0 outside its truncation')
            allowed = (bounds if kind != 'normal' else
                       truncate if truncate else (bounds[0],))
            for v in allowed:
                for target in sets:
                    _check_value(target, v, params, vehicle, where_at)
        out.append(d)
    return tuple(out)


def _no_overlap(grid, draw):
    seen = {}
    for entry in grid + draw:
        for target in entry.sets:
            if str(target) in seen:
                _fail('grid/draw', f'{target} is set by both {seen[str(target)]!r} and '
                      f'{entry.name!r}')
            seen[str(target)] = entry.name
    names = [e.name for e in grid + draw]
    for name in names:
        if names.count(name) > 1:
            _fail('grid/draw', f'{name!r} is both a grid axis and a draw')


def _success(value, mission, duration):
    if not isinstance(value, dict):
        _fail('success', 'must be a mapping of criteria')
    for key in value:
        if key not in SUCCESS_KEYS:
            _fail('success', f'unknown criterion {key!r} (choose from '
                  f'{", ".join(SUCCESS_KEYS)})')
    out = {}
    for key in ('glide_within', 'speed_within', 'window'):
        if key in value:
            v = value[key]
            if not (_finite(v) and v > 0):
                _fail(f'success.{key}', f'{v!r}: must be a finite number > 0')
            out[key] = float(v)
    for key in ('no_actuator_stops', 'no_loss', 'mission_done'):
        if key in value:
            if not isinstance(value[key], bool):
                _fail(f'success.{key}', f'{value[key]!r}: must be true or false')
            out[key] = value[key]
    if mission == 'sawtooth':
        if 'by' in value:
            _fail('success.by', 'the sawtooth is judged on the ends of its legs (window)')
        out.setdefault('mission_done', True)
    else:
        if value.get('mission_done'):
            _fail('success.mission_done', f'mission {mission} has no mission node')
        by = value.get('by', max(0.0, duration - 30.0))
        if not (_finite(by) and 0 <= by < duration):
            _fail('success.by', f'{by!r}: must be a time [s] in [0, duration {duration:g})')
        out['by'] = float(by)
    return Success(**out)


def _plot(value, grid, metrics, names):
    if value is None:
        return None
    if not isinstance(value, dict) or 'kind' not in value:
        _fail('plot', f'must be a mapping with kind ({", ".join(PLOT_KINDS)})')
    kind = value['kind']
    if not isinstance(kind, str) or kind not in PLOT_KINDS:
        _fail('plot.kind', f'{kind!r} is not one of {", ".join(PLOT_KINDS)}')
    for key in value:
        if key != 'kind' and key not in PLOT_KINDS[kind]:
            _fail('plot', f'unknown key {key!r} for a {kind} plot '
                  f'({", ".join(PLOT_KINDS[kind])})')
    axes = [a.name for a in grid]
    out = {'kind': kind}
    for key in ('x', 'y'):
        if key in PLOT_KINDS[kind]:
            if value.get(key) not in axes:
                _fail(f'plot.{key}', f'{value.get(key)!r} is not a grid axis '
                      f'({", ".join(axes) or "none"})')
            out[key] = value[key]
    for key, choices in (('panels', axes), ('metrics', metrics), ('columns', metrics)):
        if key in PLOT_KINDS[kind]:
            given = value.get(key, [])
            if not isinstance(given, list) or any(g not in choices for g in given):
                _fail(f'plot.{key}', f'{given!r}: must be a list of '
                      + ('grid axes' if key == 'panels' else 'kept metrics'))
            out[key] = tuple(given)
    if kind == 'histogram' and not out['columns']:
        _fail('plot.columns', 'a histogram needs columns')
    if 'ratio' in value:
        if value['ratio'] not in metrics:
            _fail('plot.ratio', f'{value["ratio"]!r}: must be a kept metric')
        out['ratio'] = value['ratio']
    if kind == 'region':
        rest = [a for a in axes if a not in (out['x'], out['y'])]
        if sorted(rest) != sorted(out.get('panels', ())):
            out['panels'] = tuple(rest)
    if 'bins' in value:
        if isinstance(value['bins'], bool) or not isinstance(value['bins'], int) \
                or value['bins'] < 1:
            _fail('plot.bins', 'must be a whole number >= 1')
        out['bins'] = value['bins']
    for key in ('label', 'xlabel', 'ylabel'):
        if key in value:
            out[key] = str(value[key])
    return PlotSpec(**out)
