"""The C backend of the generated 3-D kernel (glider_dynamics.kernel3d_c) against the Python
kernel it is translated from: the same trajectories to the bit, for every shipped vehicle and
every variant that tests/test_dynamics_model3d_kernel.py flies; the fallback to Python when
no compiler works (one warning); the cache (a second build loads without compiling, a corrupt
library is rebuilt, never loaded, the least recently loaded libraries beyond its limit are
removed); the background build of the default ``'auto'`` backend.

The C code performs the operations of the Python code in the same order under IEEE flags, so
the results are equal, not close: ``np.array_equal``. ``math.hypot`` is the one library call
whose C counterpart (glibc's ``hypot``) rounds differently; the kernel carries CPython's
algorithm, checked here against ``math.hypot`` itself.

The libraries of the identity tests go to the user's cache (a warm cache makes them cheap:
each variant costs 0.4-0.8 s of compilation once); the suite flies 11 of the 31 variants
(``SUITE_CASES``), ``GLIDER_KERNEL_ALL=1`` all of them; the cache and fallback tests use
their own temporary cache.
"""

import ast
import ctypes
import logging
import math
import os
import time

import numpy as np
import pytest

from glider_dynamics import kernel3d, kernel3d_c
from glider_dynamics.model3d import GliderModel3D, MassServo, mass_position
from glider_dynamics.vehicle import shipped_vehicle

from test_dynamics_model3d_kernel import _asymmetric_seawing, _current, _start

PERIOD, SUBSTEP = 0.1, 0.02
STEPS = int(round(PERIOD / SUBSTEP))


def _fly(model, s0, u, pack, periods):
    s = s0.tolist()
    out = [s]
    for _ in range(periods):
        s = model._kernel.rk4(s, *u, SUBSTEP, STEPS, pack)
        out.append(s)
    return np.array(out)


def _case(name, case, axes=None):
    """(model keyword arguments, vehicle, s0, u, servo pack, periods) of a case of
    tests/test_dynamics_model3d_kernel.py."""
    vehicle = _asymmetric_seawing() if name == 'asymmetric' else shipped_vehicle(name)
    td = vehicle.three_d
    s0, rp1 = _start(vehicle)
    kw = {}
    delta = 0.15 if td.rudder is not None else 0.0
    gamma = 0.4 if td.roll_mass is not None else 0.0
    u = [0.0, 0.0, 0.0, 0.0, delta]

    def servo(target, ax):
        return MassServo(tuple(target), td.servo_omega, td.servo_zeta, ax).packed()
    pack = servo(mass_position(vehicle, rp1, gamma), (True, True, True))
    periods = 100
    if case == 'turn':
        periods = 300
        if td.rudder is not None:
            pack = servo(mass_position(vehicle, rp1), (True, True, True))
            u[4] = 0.2
        else:
            u[4] = 0.0
            pack = servo(mass_position(vehicle, rp1, 0.5), (True, True, True))
    elif case == 'paper':
        kw['form'] = 'paper'
    elif case == 'roll_axes':
        pack = servo(mass_position(vehicle, rp1, gamma), (False, True, True))
        u[0] = 0.3
    elif case == 'pump':
        u[3] = -0.5 * vehicle.actuators.u4_max
    elif case == 'no_hydro':
        kw['hydrodynamics'] = False
        periods = 50
    elif case == 'forces':
        pack = None
        u[0], u[2] = 0.02, -0.01
    elif case == 'axes':
        target = mass_position(vehicle, rp1, 0.3 if td.roll_mass else 0.0)
        pack = servo(target, axes)
        u = [0.0 if a else f for a, f in zip(axes, (0.3, 0.02, -0.01))] + [0.0, 0.0]
        periods = 50
    return kw, vehicle, s0, u, pack, periods


ALL_CASES = ([(n, c, None) for n in ('slocum', 'seawing', 'rogue')
              for c in ('turn', 'paper', 'roll_axes', 'pump', 'no_hydro', 'forces')]
             + [('asymmetric', c, None) for c in ('turn', 'roll_axes', 'pump')]
             + [(n, 'axes', a) for n in ('slocum', 'seawing')
                for a in ((True, False, False), (False, True, False), (False, False, True),
                          (True, True, False), (True, False, True))])
#: The suite's cases: every vehicle's turn (rudder, roll mass, the general mass matrix with
#: and without symmetry), and each other feature of the generator once (the force form, the
#: roll-mass axes, the pump, no hydrodynamics, forced inputs without a servo, one and two
#: servo axes): 11 compilations on an empty cache instead of 31. GLIDER_KERNEL_ALL=1 runs
#: all 31.
SUITE_CASES = [('slocum', 'turn', None), ('seawing', 'turn', None), ('rogue', 'turn', None),
               ('asymmetric', 'turn', None), ('seawing', 'paper', None),
               ('seawing', 'roll_axes', None), ('slocum', 'pump', None),
               ('rogue', 'no_hydro', None), ('rogue', 'forces', None),
               ('slocum', 'axes', (True, False, False)), ('seawing', 'axes', (True, False, True))]
CASES = ALL_CASES if os.environ.get('GLIDER_KERNEL_ALL') == '1' else SUITE_CASES


@pytest.mark.parametrize('name, case, axes', CASES)
def test_c_kernel_flies_the_python_kernels_trajectory_to_the_bit(name, case, axes):
    kw, vehicle, s0, u, pack, periods = _case(name, case, axes)
    c = GliderModel3D(vehicle, kernel='c', **kw)
    py = GliderModel3D(vehicle, kernel='python', **kw)
    got, expected = _fly(c, s0, u, pack, periods), _fly(py, s0, u, pack, periods)
    assert set(c._kernel.backends().values()) == {'c'}
    assert set(py._kernel.backends().values()) == {'python'}
    assert np.all(np.isfinite(expected))
    assert np.array_equal(got, expected)
    if case == 'turn':                        # and the right-hand side on the way
        for s in expected[::50]:
            assert np.array_equal(c._kernel.rhs(list(s), *u, pack),
                                  py._kernel.rhs(list(s), *u, pack))
        assert np.ptp(expected[:, 1]) > 1.0                      # it turned


def test_models_with_python_callbacks_run_the_python_kernel():
    """A depth profile of the current (and a displaced-mass law, hydrostatics) is a Python
    callback inside the kernel: those models keep the Python kernel, without a warning."""
    vehicle = shipped_vehicle('slocum')
    model = GliderModel3D(vehicle, current=_current, kernel='c')
    assert model.kernel_backend == 'python'
    s0, _ = _start(vehicle)
    model.integrate(s0, [0.0] * 5, 0.1, 0.02)
    assert set(model._kernel.backends().values()) == {'python'}


def test_non_finite_results_and_exceptions_are_the_python_kernels():
    """A zero quaternion divides by zero: the C kernel hands the call to the Python variant,
    which raises the same ZeroDivisionError; a state with an infinity gives the same NaNs."""
    vehicle = shipped_vehicle('rogue')
    s0, _ = _start(vehicle)
    u = [0.01, 0.0, 0.0, 0.0, 0.0]
    bad = s0.copy()
    bad[3:7] = 0.0
    inf = s0.copy()
    inf[10] = math.inf
    results = []
    for kernel in ('c', 'python'):
        model = GliderModel3D(vehicle, form='paper', kernel=kernel)
        with pytest.raises(ZeroDivisionError):
            model._kernel.rk4(bad.tolist(), *u, SUBSTEP, STEPS, None)
        results.append(model._kernel.rk4(inf.tolist(), *u, SUBSTEP, STEPS, None))
    assert np.array_equal(results[0], results[1], equal_nan=True)
    assert not np.all(np.isfinite(results[0]))


def test_hypot_is_pythons_to_the_bit(tmp_path, monkeypatch):
    """The kernel's py_hypot against math.hypot on 200,000 random pairs over the whole
    exponent range, subnormals, zeros, infinities and NaNs."""
    monkeypatch.setenv('GLIDER_KERNEL_CACHE', str(tmp_path))
    source = kernel3d_c._PRELUDE + (
        'void hyp(const double *a, const double *b, double *o, long n)\n'
        '{ for (long i = 0; i < n; i++) o[i] = py_hypot(a[i], b[i]); }\n')
    cc = kernel3d_c.compiler()
    lib = tmp_path / 'hyp.so'
    kernel3d_c._compile(source, cc, str(lib), str(tmp_path))
    hyp = ctypes.CDLL(str(lib)).hyp
    rng = np.random.default_rng(15)
    n = 200_000
    a = rng.uniform(-1.0, 1.0, n) * 2.0 ** rng.integers(-1074, 1023, n)
    with np.errstate(over='ignore'):                             # infinities are cases too
        b = a * rng.uniform(-3.0, 3.0, n) * 2.0 ** rng.integers(-60, 60, n)
    b[: n // 4] = rng.uniform(-2.0, 2.0, n // 4)                  # the kernel's range
    a[: n // 4] = rng.uniform(-2.0, 2.0, n // 4)
    special = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
               math.inf, -math.inf, math.nan, 1.0, 3.0]
    pairs = np.array([(x, y) for x in special for y in special])
    a = np.ascontiguousarray(np.concatenate([a, pairs[:, 0]]))
    b = np.ascontiguousarray(np.concatenate([b, pairs[:, 1]]))
    out = np.empty_like(a)
    ptr = ctypes.POINTER(ctypes.c_double)
    hyp(a.ctypes.data_as(ptr), b.ctypes.data_as(ptr), out.ctypes.data_as(ptr),
        ctypes.c_long(len(a)))
    expected = np.array([math.hypot(x, y) for x, y in zip(a.tolist(), b.tolist())])
    assert np.array_equal(out, expected, equal_nan=True)


@pytest.fixture
def own_cache(tmp_path, monkeypatch):
    """An empty cache, nothing loaded in this process, the fallback not yet warned of."""
    monkeypatch.setenv('GLIDER_KERNEL_CACHE', str(tmp_path))
    monkeypatch.setattr(kernel3d_c, '_loaded', {})
    monkeypatch.setattr(kernel3d, '_warned', [])
    monkeypatch.delenv('GLIDER_KERNEL', raising=False)
    return tmp_path


def _rogue_flight(kernel, periods=20, form='paper'):
    """ROGUE in the force form without a servo: the smallest variant (cheap to compile)."""
    vehicle = shipped_vehicle('rogue')
    s0, _ = _start(vehicle)
    model = GliderModel3D(vehicle, form=form, kernel=kernel)
    return model, _fly(model, s0, [0.01, 0.0, -0.01, 0.0, 0.0], None, periods)


def test_second_build_loads_from_the_cache_and_a_corrupt_library_is_rebuilt(own_cache):
    _, expected = _rogue_flight('python')
    compiled = kernel3d_c.STATS['compiled']
    model, got = _rogue_flight('c')
    assert kernel3d_c.STATS['compiled'] == compiled + 1
    assert np.array_equal(got, expected)
    libs = sorted(own_cache.glob('k3d-*.so'))
    assert len(libs) == 1 and libs[0].with_suffix('.so.sha256').exists()
    assert libs[0].with_suffix('.c').exists()
    assert not list(own_cache.glob('.tmp-*'))
    # a new process (nothing loaded): the library is loaded, not compiled
    kernel3d_c._loaded.clear()
    model, got = _rogue_flight('c')
    assert kernel3d_c.STATS['compiled'] == compiled + 1
    assert set(model._kernel.backends().values()) == {'c'}
    assert np.array_equal(got, expected)
    # corrupt the library (as a new file: the loaded one stays mapped untouched)
    kernel3d_c._loaded.clear()
    garbage = own_cache / 'garbage'
    garbage.write_bytes(b'\x7fELF' + os.urandom(4000))
    os.replace(garbage, libs[0])
    model, got = _rogue_flight('c')
    assert kernel3d_c.STATS['compiled'] == compiled + 2            # rebuilt, not loaded
    assert set(model._kernel.backends().values()) == {'c'}
    assert np.array_equal(got, expected)
    assert kernel3d_c._valid(str(libs[0]), str(libs[0]) + '.sha256')


def _entry(cache, k, loaded):
    """The files of a cache entry of key ``k`` (library, digest, C source, lock file), its
    library last loaded at ``loaded`` [s, epoch]."""
    names = (f'k3d-{k}.so', f'k3d-{k}.so.sha256', f'k3d-{k}.c', f'k3d-{k}.lock')
    for name in names:
        (cache / name).write_bytes(b'')
    os.utime(cache / names[0], (loaded, loaded))
    return set(names)


def test_a_build_removes_the_least_recently_loaded_libraries_beyond_the_limit(
        own_cache, monkeypatch):
    """Four entries and a new build with ``GLIDER_KERNEL_CACHE_MAX=3``: the two oldest go
    with their digest, C source and lock file, except one whose lock another process holds
    (building it): it is passed over and the next oldest goes instead."""
    import fcntl
    monkeypatch.setenv('GLIDER_KERNEL_CACHE_MAX', '3')
    old = {k: _entry(own_cache, k, loaded) for k, loaded in (
        ('old-1', 100), ('old-2', 200), ('old-3', 300), ('old-4', 400))}
    _, expected = _rogue_flight('python')
    with open(own_cache / 'k3d-old-1.lock', 'a') as building:
        fcntl.flock(building, fcntl.LOCK_EX)
        model, got = _rogue_flight('c')
    assert model.kernel_backend == 'c' and np.array_equal(got, expected)
    names = {p.name for p in own_cache.iterdir()}
    new = {n for n in names if not n.startswith('k3d-old-')}
    assert len([n for n in new if n.endswith('.so')]) == 1 and len(new) == 4
    assert names == old['old-1'] | old['old-4'] | new
    assert len(list(own_cache.glob('k3d-*.so'))) == 3


def test_a_library_the_build_cannot_remove_is_passed_over_and_the_build_stands(
        own_cache, monkeypatch):
    """Eviction is best effort: an entry whose lock file cannot be opened (here a folder in
    its place; another user's file in a shared cache) stays, and the build succeeds."""
    monkeypatch.setenv('GLIDER_KERNEL_CACHE_MAX', '1')
    _entry(own_cache, 'old-1', 100)
    (own_cache / 'k3d-old-1.lock').unlink()
    (own_cache / 'k3d-old-1.lock').mkdir()
    _, expected = _rogue_flight('python')
    model, got = _rogue_flight('c')
    assert model.kernel_backend == 'c' and np.array_equal(got, expected)
    assert (own_cache / 'k3d-old-1.so').exists()
    assert len(list(own_cache.glob('k3d-*.so'))) == 2


def test_a_build_removes_what_a_process_killed_mid_build_left_an_hour_before(
        own_cache, monkeypatch):
    """A key with a C source, digest or lock file but no library, all of it older than an
    hour, goes at the next build; a younger one, one with a young file beside old ones, one
    whose lock another process holds (building it) and a library with its files stay, as do
    the temporary files of the last hour."""
    import fcntl
    day = time.time() - 86400

    def orphan(k, when, files=('.c', '.lock')):
        for suffix in files:
            (own_cache / f'k3d-{k}{suffix}').write_bytes(b'')
            os.utime(own_cache / f'k3d-{k}{suffix}', (when, when))
        return {f'k3d-{k}{suffix}' for suffix in files}

    gone = orphan('dead-1', day) | orphan('dead-2', day, ('.so.sha256',)) \
        | orphan('dead-3', day, ('.c',))
    kept = orphan('young', time.time() - 60) | orphan('held', day) \
        | orphan('mixed', day, ('.lock',)) | orphan('mixed', time.time() - 60, ('.c',)) \
        | _entry(own_cache, 'old', day)
    (own_cache / '.tmp-young').write_bytes(b'')
    (own_cache / '.tmp-old').write_bytes(b'')
    os.utime(own_cache / '.tmp-old', (day, day))
    with open(own_cache / 'k3d-held.lock', 'a') as building:
        fcntl.flock(building, fcntl.LOCK_EX)
        model, _ = _rogue_flight('c')
    assert model.kernel_backend == 'c'
    names = {p.name for p in own_cache.iterdir()}
    assert not names & gone and kept <= names and '.tmp-young' in names
    assert '.tmp-old' not in names
    new = {n for n in names - kept if n != '.tmp-young'}
    assert len(new) == 4 and len({n.split('.')[0] for n in new}) == 1     # the new entry


def test_a_build_interrupted_after_its_compilation_leaves_nothing_of_its_key(
        own_cache, monkeypatch):
    """Ctrl-C while the digest of a compiled library is written: the interrupt goes on, and
    the library, its C source and its lock file go (a library without its digest would be
    rebuilt anyway; the next build starts clean)."""
    write = kernel3d_c._write_atomic

    def interrupted(path, data, directory):
        if path.endswith('.sha256'):
            raise KeyboardInterrupt
        write(path, data, directory)

    monkeypatch.setattr(kernel3d_c, '_write_atomic', interrupted)
    compiled = kernel3d_c.STATS['compiled']
    with pytest.raises(KeyboardInterrupt):
        _rogue_flight('c')
    assert kernel3d_c.STATS['compiled'] == compiled + 1         # it was compiled
    assert not list(own_cache.iterdir())


def test_loading_a_library_from_the_cache_makes_it_the_most_recently_loaded(own_cache):
    _rogue_flight('c')
    lib, = own_cache.glob('k3d-*.so')
    os.utime(lib, (100, 100))
    kernel3d_c._loaded.clear()                    # a new process
    compiled = kernel3d_c.STATS['compiled']
    model, _ = _rogue_flight('c')
    assert kernel3d_c.STATS['compiled'] == compiled and model.kernel_backend == 'c'
    assert lib.stat().st_mtime > 1e9               # now, not 100 s after the epoch


def test_a_lock_file_removed_while_it_is_waited_for_is_opened_again(tmp_path, monkeypatch):
    """A process that opened a key's lock file and then gets its lock after an eviction
    removed it holds a file no other process can find: it opens the one at the path."""
    import fcntl
    path = tmp_path / 'k3d-x.lock'
    flock, files = fcntl.flock, []

    def evicted_meanwhile(f, operation):
        if operation & fcntl.LOCK_EX:
            files.append(f)
            if len(files) == 1:
                os.unlink(path)         # between this process's open and its lock
        return flock(f, operation)

    monkeypatch.setattr(fcntl, 'flock', evicted_meanwhile)
    with kernel3d_c._locked(str(path)) as held:
        assert held and len(files) == 2 and files[0].closed   # the removed one, let go
        assert os.fstat(files[1].fileno()).st_ino == os.stat(path).st_ino   # the one there


#: A process that flies one period of each vehicle named on its command line on the C kernel
#: and prints ``[(backend, state), ...]``.
BUILDER = '''
import sys
from glider_dynamics import kernel3d_c
from glider_dynamics.model3d import GliderModel3D
from glider_dynamics.vehicle import shipped_vehicle
from test_dynamics_model3d_kernel import _start
out = []
for name in sys.argv[1:]:
    vehicle = shipped_vehicle(name)
    model = GliderModel3D(vehicle, form='paper', kernel='c')
    s = model._kernel.rk4(_start(vehicle)[0].tolist(), 0.01, 0.0, -0.01, 0.0, 0.0, 0.02, 5, None)
    out.append((model.kernel_backend, s))
print(repr(out))
print('evicted', kernel3d_c.STATS['evicted'], file=sys.stderr)
'''


def test_two_processes_building_and_evicting_in_one_cache_each_get_the_c_kernel(
        own_cache, monkeypatch):
    """Two processes build three variants into one cache that keeps two, in opposite orders:
    they build the same keys at once and remove each other's libraries. Each flies every
    variant on C with the Python kernel's bits, and the cache is left consistent: no
    temporary files, every library matching its digest, no file without its library. A
    fourth variant built after them leaves the cache at its limit."""
    import subprocess
    import sys
    names = ['rogue', 'slocum', 'seawing']
    expected = []
    for name in names:
        vehicle = shipped_vehicle(name)
        model = GliderModel3D(vehicle, form='paper', kernel='python')
        expected.append(('python', model._kernel.rk4(
            _start(vehicle)[0].tolist(), 0.01, 0.0, -0.01, 0.0, 0.0, 0.02, 5, None)))
    env = dict(os.environ, GLIDER_KERNEL_CACHE=str(own_cache), GLIDER_KERNEL_CACHE_MAX='2',
               PYTHONPATH=os.pathsep.join([os.path.dirname(__file__),
                                           os.environ.get('PYTHONPATH', '')]))
    procs = [subprocess.Popen([sys.executable, '-c', BUILDER, *order], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for order in (names, names[::-1])]
    for proc, order in zip(procs, (names, names[::-1])):
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        print(' '.join(order), err.strip())         # how many each removed (-s shows it)
        got = dict(zip(order, ast.literal_eval(out)))
        for name, (_, s) in zip(names, expected):
            assert got[name] == ('c', s), name
    files = {p.name for p in own_cache.iterdir()}
    assert not [n for n in files if n.startswith('.tmp-')]
    libs = {n for n in files if n.endswith('.so')}
    assert 1 <= len(libs) <= 3
    for lib in libs:
        assert kernel3d_c._valid(str(own_cache / lib), str(own_cache / f'{lib}.sha256'))
    for name in files - libs:
        assert name.split('.')[0] + '.so' in libs, name
    monkeypatch.setenv('GLIDER_KERNEL_CACHE_MAX', '2')
    evicted = kernel3d_c.STATS['evicted']
    model, _ = _rogue_flight('c', form='exact')         # a fourth variant, alone
    assert model.kernel_backend == 'c'
    assert len(list(own_cache.glob('k3d-*.so'))) == 2
    assert kernel3d_c.STATS['evicted'] == evicted + len(libs) - 1


@pytest.mark.parametrize('value', ['0', '-3', 'many', '2.5'])
def test_a_bad_cache_limit_is_a_build_error(monkeypatch, value):
    monkeypatch.setenv('GLIDER_KERNEL_CACHE_MAX', value)
    with pytest.raises(kernel3d_c.KernelBuildError,
                       match=f"GLIDER_KERNEL_CACHE_MAX='{value}': must be an integer >= 1"):
        kernel3d_c.cache_limit()
    monkeypatch.setenv('GLIDER_KERNEL_CACHE_MAX', ' ')
    assert kernel3d_c.cache_limit() == kernel3d_c.MAX_LIBRARIES


@pytest.mark.parametrize('cc', ['/nonexistent/bin/cc', 'false'])
def test_no_working_compiler_falls_back_to_python_with_one_warning(own_cache, monkeypatch,
                                                                   caplog, cc):
    monkeypatch.setenv('GLIDER_KERNEL_CC', cc)
    _, expected = _rogue_flight('python')
    with caplog.at_level(logging.WARNING, logger='glider_dynamics.kernel3d'):
        first, got = _rogue_flight('c')
        second, again = _rogue_flight(None)
    warnings = [r for r in caplog.records if 'C kernel cannot be built' in r.getMessage()]
    assert len(warnings) == 1
    assert first.kernel_backend == second.kernel_backend == 'python'
    assert set(first._kernel.backends().values()) == {'python'}
    assert np.array_equal(got, expected) and np.array_equal(again, expected)
    # A failed build leaves nothing of its key (no C source, no lock file).
    assert not list(own_cache.glob('k3d-*'))


def test_a_compiler_command_of_several_words_builds_the_same_bits(own_cache, monkeypatch):
    """``CC='ccache gcc'`` or ``'gcc -m64'``: the command is split as a shell would, and its
    words are part of the cache key."""
    plain = kernel3d_c.compiler()
    monkeypatch.setenv('GLIDER_KERNEL_CC', f"'{plain[0]}' -DGLIDER_CC_WORDS=1")
    assert kernel3d_c.compiler() == (plain[0], '-DGLIDER_CC_WORDS=1')
    _, expected = _rogue_flight('python')
    compiled = kernel3d_c.STATS['compiled']
    model, got = _rogue_flight('c')
    assert kernel3d_c.STATS['compiled'] == compiled + 1
    assert model.kernel_backend == 'c' and np.array_equal(got, expected)
    with_words = kernel3d_c.key('a', 'b')
    monkeypatch.setenv('GLIDER_KERNEL_CC', plain[0])
    assert kernel3d_c.key('a', 'b') != with_words


def test_a_compiler_command_that_does_not_split_is_a_build_error(monkeypatch):
    monkeypatch.setenv('GLIDER_KERNEL_CC', "gcc '-O2")
    with pytest.raises(kernel3d_c.KernelBuildError, match='C compiler'):
        kernel3d_c.compiler()
    monkeypatch.setenv('GLIDER_KERNEL_CC', '   ')
    with pytest.raises(kernel3d_c.KernelBuildError, match='no C compiler'):
        kernel3d_c.compiler()


def test_auto_builds_in_the_background_after_its_threshold(own_cache, monkeypatch):
    """'auto' with an empty cache: Python first; after COMPILE_AFTER steps the library is
    built in a thread (the flight goes on) and the variant switches to it when it is done."""
    monkeypatch.setattr(kernel3d, 'COMPILE_AFTER', 50)
    _, expected = _rogue_flight('python', 40)
    vehicle = shipped_vehicle('rogue')
    s0, _ = _start(vehicle)
    model = GliderModel3D(vehicle, form='paper')
    u = [0.01, 0.0, -0.01, 0.0, 0.0]
    first = _fly(model, s0, u, None, 5)              # 25 steps: below the threshold
    assert set(model._kernel.backends().values()) == {'python'}
    assert not model._kernel._pending
    second = _fly(model, first[-1], u, None, 15)     # passes it: the build starts
    assert model._kernel._pending
    assert model._kernel.wait(120.0)
    assert set(model._kernel.backends().values()) == {'c'}
    third = _fly(model, second[-1], u, None, 20)
    assert np.array_equal(np.concatenate([first, second[1:], third[1:]]), expected)
    # a later model of the same vehicle loads it at once
    again = GliderModel3D(vehicle, form='paper')
    _fly(again, s0, u, None, 1)
    assert set(again._kernel.backends().values()) == {'c'}


def test_bad_backend_is_a_value_error(monkeypatch, caplog):
    with pytest.raises(ValueError, match='kernel must be one of'):
        GliderModel3D(shipped_vehicle('rogue'), kernel='fortran')
    monkeypatch.setattr(kernel3d, '_warned', [])
    monkeypatch.setenv('GLIDER_KERNEL', 'fortran')
    with caplog.at_level(logging.WARNING, logger='glider_dynamics.kernel3d'):
        assert kernel3d.select_backend() == 'auto'
        assert kernel3d.select_backend() == 'auto'
    assert len([r for r in caplog.records if 'GLIDER_KERNEL' in r.getMessage()]) == 1
    monkeypatch.setenv('GLIDER_KERNEL', 'python')
    assert GliderModel3D(shipped_vehicle('rogue')).kernel_backend == 'python'
