"""The generated 3-D kernel (:mod:`~glider_dynamics.kernel3d`) compiled as C.

:func:`c_source` translates the Python source that :mod:`~glider_dynamics.kernel3d` writes for
one variant (and its ballast function) into C, statement for statement and operation for
operation: every Python expression becomes the fully parenthesized C expression of the same
tree, so the C code performs the same IEEE double operations in the same order. It is
compiled with ``-O2 -fPIC -shared -ffp-contract=off -fno-fast-math`` (no fused multiply-add,
no reassociation: the compiler may only make changes that give the same bits), and called
through :mod:`ctypes`. ``sqrt`` and ``atan2`` are libm's, as Python's :mod:`math` calls them;
``math.hypot`` is not libm's ``hypot`` (CPython computes it with its own correctly rounded
algorithm; glibc's differs in the last bit for about 0.2 % of arguments), so the C code carries
:c:func:`py_hypot`, the same algorithm (scaling by a power of two, Veltkamp-Dekker splitting,
compensated sums and a differential correction of the square root). The results are those
of the Python kernel to the bit (tests/test_dynamics_model3d_ckernel.py).

Libraries are cached under :func:`cache_dir`, named by the SHA-256 (:func:`key`) of what
the C source is made from (the generated Python source and this translator), the compiler
(its path, size and time stamp) and the flags; a sidecar file holds the SHA-256 of
the library, checked before it is loaded (a corrupt file is rebuilt, never loaded). A build
is serialised by a lock file, written to a temporary file and moved into place with
:func:`os.replace`, so parallel processes never load a half-written library. Loading a
library refreshes its time stamp; after a build, the least recently loaded libraries beyond
:func:`cache_limit` are removed (:func:`_evict`), so a campaign of perturbed vehicles (the
vehicle's constants are part of the generated source, so each has its own library) does not
grow the cache without bound. A failed build leaves nothing of its key, and a build removes
what a process killed mid-build left an hour or more before (:func:`_sweep`).

Environment: ``GLIDER_KERNEL`` (``auto``, ``c`` or ``python``: the default backend, see
:class:`~glider_dynamics.kernel3d.Kernel`), ``GLIDER_KERNEL_CC`` (the compiler; else ``CC``,
else ``cc``), ``GLIDER_KERNEL_CACHE`` (the cache directory), ``GLIDER_KERNEL_CACHE_MAX``
(the libraries it keeps, default :data:`MAX_LIBRARIES`).
"""

import ast
import contextlib
import ctypes
import hashlib
import math
import os
import platform
import shlex
import shutil
import subprocess
import tempfile
import time
from array import array
from typing import Tuple

#: The compiler flags: IEEE semantics as Python's floats (no contraction into FMA, no fast
#: math), position-independent shared library.
FLAGS = ('-O2', '-fPIC', '-shared', '-ffp-contract=off', '-fno-fast-math')
#: Bumped when the translation changes (part of the cache key).
FORMAT = 1
#: Libraries the cache keeps by default (``GLIDER_KERNEL_CACHE_MAX``): about 55 kB each with
#: their digest and C source (about 14 MB in all).
MAX_LIBRARIES = 256
#: Compilations in this process, and their total time [s] (statistics for the benchmark and
#: the tests).
STATS = {'compiled': 0, 'compile_s': 0.0, 'loaded': 0, 'load_s': 0.0, 'evicted': 0}

_loaded = {}


class KernelBuildError(ValueError):
    """The C kernel cannot be built here (no compiler, a failed compilation, an unwritable
    cache, or a model the translation does not cover)."""


class _Unsupported(KernelBuildError):
    """The generated Python uses something the translation does not cover (a callback)."""


_PRELUDE = r"""
#include <math.h>
#include <float.h>

/* Python's math.hypot(a, b) for finite or special a, b: CPython's vector norm for two
   coordinates, step for step (not libm's hypot, which rounds differently). */
static double py_hypot(double a, double b)
{
    const double T27 = 134217729.0;
    double x, t, hi, lo, h, scale, old, csum = 1.0, f1 = 0.0, f2 = 0.0, f3 = 0.0;
    double v[2];
    int e, i;
    double mx;
    v[0] = fabs(a);
    v[1] = fabs(b);
    if (isinf(v[0]) || isinf(v[1])) return INFINITY;
    if (isnan(v[0]) || isnan(v[1])) return NAN;
    mx = v[0] > v[1] ? v[0] : v[1];
    if (mx == 0.0) return mx;
    frexp(mx, &e);
    if (e < -1023) {
        for (i = 0; i < 2; i++) {
            x = v[i] / mx;
            x = x * x;
            old = csum;
            csum += x;
            f1 += (old - csum) + x;
        }
        return mx * sqrt(csum - 1.0 + f1);
    }
    scale = ldexp(1.0, -e);
    for (i = 0; i < 2; i++) {
        x = v[i] * scale;
        t = x * T27;
        hi = t - (t - x);
        lo = x - hi;
        x = hi * hi;
        old = csum;
        csum += x;
        f1 += (old - csum) + x;
        x = 2.0 * hi * lo;
        old = csum;
        csum += x;
        f2 += (old - csum) + x;
        f3 += lo * lo;
    }
    h = sqrt(csum - 1.0 + (f1 + f2 + f3));
    x = h;
    t = x * T27;
    hi = t - (t - x);
    lo = x - hi;
    x = -hi * hi;
    old = csum;
    csum += x;
    f1 += (old - csum) + x;
    x = -2.0 * hi * lo;
    old = csum;
    csum += x;
    f2 += (old - csum) + x;
    x = -lo * lo;
    old = csum;
    csum += x;
    f3 += (old - csum) + x;
    x = csum - 1.0 + (f1 + f2 + f3);
    return (h + x / (2.0 * h)) / scale;
}
"""

_INVERSE = r"""
/* kernel3d._inverse: Gauss-Jordan with partial pivoting (the first largest pivot), the
   same operations in the same order. Returns 0 when the matrix is singular. */
static int inverse(int n, const double *a, double *out)
{
    double m[6][12];
    int i, j, c, p;
    for (i = 0; i < n; i++)
        for (j = 0; j < 2 * n; j++)
            m[i][j] = j < n ? a[i * n + j] : (j - n == i ? 1.0 : 0.0);
    for (c = 0; c < n; c++) {
        p = c;
        for (i = c + 1; i < n; i++)
            if (fabs(m[i][c]) > fabs(m[p][c])) p = i;
        if (m[p][c] == 0.0) return 0;
        for (j = 0; j < 2 * n; j++) {
            double t = m[c][j];
            m[c][j] = m[p][j];
            m[p][j] = t;
        }
        double piv = m[c][c];
        for (j = 0; j < 2 * n; j++) m[c][j] = m[c][j] / piv;
        for (i = 0; i < n; i++) {
            if (i != c && m[i][c] != 0.0) {
                double f = m[i][c];
                for (j = 0; j < 2 * n; j++) m[i][j] = m[i][j] - f * m[c][j];
            }
        }
    }
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            out[i * n + j] = m[i][n + j];
    return 1;
}
"""

_FUNCS = {'sqrt': 'sqrt', 'sqrt_': 'sqrt', 'atan2': 'atan2', 'atan2_': 'atan2',
          'hypot': 'py_hypot', 'hypot_': 'py_hypot'}
_OPS = {ast.Add: '+', ast.Sub: '-', ast.Mult: '*', ast.Div: '/'}
_CMP = {ast.Gt: '>', ast.Lt: '<', ast.GtE: '>=', ast.LtE: '<=', ast.Eq: '==', ast.NotEq: '!='}
_STATE = 20
_SERVO = ('t1', 't2', 't3', 'kp', 'kd')
#: The C function's parameters (the array ``par``), in order.
_PARAMS = ('v_u1', 'v_u2', 'v_u3', 'v_u4', 'v_dl', 'v_h') + tuple('sv_' + n for n in _SERVO)


class _Translator:
    """C statements of one generated Python function (see :func:`c_source`)."""

    def __init__(self, params):
        self.params = set(params)
        self.names = set()                # the locals to declare
        self.arrays = {}                  # inverse results: name -> size
        self.lines = []
        self.depth = 1
        self.tmp = 0

    def out(self, text):
        self.lines.append('    ' * self.depth + text)

    def var(self, name):
        if name not in self.params:
            self.names.add(name)
        return 'v_' + name

    def expr(self, node):
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
                and not isinstance(node.value, bool):
            value = float(node.value)
            if not math.isfinite(value):
                raise _Unsupported(f'non-finite constant {value!r}')
            return repr(value)
        if isinstance(node, ast.Name):
            if node.id in self.arrays or not (node.id in self.names
                                              or node.id in self.params):
                raise _Unsupported(f'name {node.id!r} read before it is assigned')
            return 'v_' + node.id
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            return f'({self.expr(node.left)} {_OPS[type(node.op)]} {self.expr(node.right)})'
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return f'(-{self.expr(node.operand)})'
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id in _FUNCS and not node.keywords:
            args = ', '.join(self.expr(a) for a in node.args)
            return f'{_FUNCS[node.func.id]}({args})'
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Subscript) \
                and isinstance(node.value.value, ast.Name) \
                and node.value.value.id in self.arrays:
            n = self.arrays[node.value.value.id]
            i, j = node.value.slice.value, node.slice.value
            return f'a_{node.value.value.id}[{i * n + j}]'
        raise _Unsupported(f'expression {ast.unparse(node)!r}')

    def names_of(self, target):
        if isinstance(target, ast.Name):
            return [target.id]
        if isinstance(target, ast.Tuple):
            return [n for elt in target.elts for n in self.names_of(elt)]
        raise _Unsupported(f'target {ast.unparse(target)!r}')

    def assign(self, node):
        value = node.value
        if len(node.targets) > 1:                        # a = b = ... = value
            if not all(isinstance(t, ast.Name) for t in node.targets):
                raise _Unsupported(ast.unparse(node))
            text = self.expr(value)
            self.out(' = '.join(self.var(t.id) for t in node.targets) + f' = {text};')
            return
        target = node.targets[0]
        if isinstance(target, ast.Name):
            if isinstance(value, ast.Call) and isinstance(value.func, ast.Name) \
                    and value.func.id == 'inverse':
                rows = value.args[0].elts
                n = len(rows)
                entries = ', '.join(self.expr(e) for row in rows for e in row.elts)
                self.arrays[target.id] = n
                self.out(f'{{ const double m_[{n * n}] = {{{entries}}};')
                self.out(f'  if (!inverse({n}, m_, a_{target.id})) return 0; }}')
                return
            text = self.expr(value)
            self.out(f'{self.var(target.id)} = {text};')
            return
        names = self.names_of(target)
        if isinstance(value, ast.Name) and value.id == 's':
            if len(names) != _STATE:
                raise _Unsupported('state unpacking')
            for i, name in enumerate(names):
                self.out(f'{self.var(name)} = io[{i}];')
            return
        if isinstance(value, ast.Name) and value.id == 'servo':
            names = [n for n in names if n != '_']
            if len(names) != len(_SERVO):
                raise _Unsupported('servo unpacking')
            for name, src in zip(names, _SERVO):
                self.out(f'{self.var(name)} = sv_{src};')
            return
        if isinstance(value, ast.Call) and isinstance(value.func, ast.Name) \
                and value.func.id == 'ballast':
            arg = self.expr(value.args[0])
            self.out(f'{{ double b_[{len(names)}]; if (!ballast({arg}, b_)) return 0;')
            for i, name in enumerate(names):
                self.out(f'  {self.var(name)} = b_[{i}];')
            self.out('}')
            return
        if isinstance(value, ast.Tuple) and all(isinstance(e, ast.Name) and e.id in _FUNCS
                                                for e in value.elts):
            return                                       # sqrt_, ... = sqrt, ...: aliases
        if isinstance(value, ast.Tuple) and len(value.elts) == len(names) \
                and isinstance(target, ast.Tuple) \
                and all(isinstance(t, ast.Name) for t in target.elts):
            # a, b = e1, e2: evaluate all, then assign
            texts = [self.expr(e) for e in value.elts]
            self.tmp += 1
            tmps = [f't{self.tmp}_{i}' for i in range(len(names))]
            self.out('{ ' + ' '.join(f'const double {t} = {x};' for t, x in zip(tmps, texts)))
            self.out('  ' + ' '.join(f'{self.var(n)} = {t};' for n, t in zip(names, tmps))
                     + ' }')
            return
        raise _Unsupported(f'assignment {ast.unparse(node)!r}')

    def block(self, stmts, result):
        """:meth:`body` one level deeper (the inside of a C brace)."""
        self.depth += 1
        self.body(stmts, result)
        self.depth -= 1

    def body(self, stmts, result):
        for node in stmts:
            if isinstance(node, ast.Assign):
                self.assign(node)
            elif isinstance(node, ast.If):
                t = node.test
                if not (isinstance(t, ast.Compare) and len(t.ops) == 1
                        and type(t.ops[0]) in _CMP):
                    raise _Unsupported(ast.unparse(t))
                self.out(f'if ({self.expr(t.left)} {_CMP[type(t.ops[0])]} '
                         f'{self.expr(t.comparators[0])}) {{')
                self.block(node.body, result)
                if node.orelse:
                    self.out('} else {')
                    self.block(node.orelse, result)
                self.out('}')
            elif isinstance(node, ast.For):
                it = node.iter
                if not (isinstance(it, ast.Call) and isinstance(it.func, ast.Name)
                        and it.func.id == 'range' and len(it.args) == 1
                        and isinstance(it.args[0], ast.Name) and it.args[0].id == 'n'):
                    raise _Unsupported(ast.unparse(it))
                self.out('for (long it_ = 0; it_ < n; it_++) {')
                self.block(node.body, result)
                self.out('}')
            elif isinstance(node, ast.Return):
                result(node.value)
            elif isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
                continue
            else:
                raise _Unsupported(f'statement {ast.unparse(node)!r}')


def _function(tree, name):
    fns = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == name]
    if len(fns) != 1:
        raise _Unsupported(f'no function {name}')
    return fns[0]


def c_source(kernel_source: str, ballast_source: str) -> str:
    """C source of a generated variant: ``int k3d(double *io, const double *par, int n)``.

    ``io`` holds the 20 state entries on entry and the result on return (the state after
    ``n`` RK4 steps for an ``rk4`` variant, the derivatives for an ``rhs`` variant); ``par`` is
    ``(u1, u2, u3, u4, delta, h, t1, t2, t3, kp, kd)``, the inputs, the step and the servo's
    target and gains (ignored without a servo). It returns 1 when every
    entry of the result is finite, 0 otherwise (then the caller runs the Python kernel, for
    its exact behaviour with non-finite numbers and its exceptions).

    Parameters
    ----------
    kernel_source, ballast_source : str
        :meth:`~glider_dynamics.kernel3d.Kernel.source` of the variant and
        :func:`~glider_dynamics.kernel3d.ballast_function` of the model.

    Raises
    ------
    KernelBuildError
        The source uses something the translation does not cover (a Python callback: a
        depth-dependent current, a displaced-mass law, hydrostatics).
    """
    parts = [_PRELUDE]
    btree = _function(ast.parse(ballast_source), 'ballast')
    bt = _Translator(['mb'])
    bt.names.discard('mb')

    def bresult(value):
        if not isinstance(value, ast.Tuple):
            raise _Unsupported('ballast result')
        for i, e in enumerate(value.elts):
            bt.out(f'o[{i}] = {bt.expr(e)};')
        bt.out('return 1;')
    bt.body(btree.body, bresult)
    ktree = _function(ast.parse(kernel_source), 'kernel')
    params = [a.arg for a in ktree.args.args]
    scalars = ['u1', 'u2', 'u3', 'u4', 'dl', 'h']
    kt = _Translator(scalars)

    def kresult(value):
        if not isinstance(value, (ast.List, ast.Tuple)) or len(value.elts) != _STATE:
            raise _Unsupported('kernel result')
        texts = [kt.expr(e) for e in value.elts]
        for i, text in enumerate(texts):
            kt.out(f'r_[{i}] = {text};')
        kt.out(f'for (int i_ = 0; i_ < {_STATE}; i_++) io[i_] = r_[i_];')
        kt.out(f'for (int i_ = 0; i_ < {_STATE}; i_++) if (!isfinite(r_[i_])) return 0;')
        kt.out('return 1;')
    kt.body(ktree.body, kresult)
    if kt.arrays or bt.arrays:
        parts.append(_INVERSE)
    parts.append('static int ballast(double v_mb, double *o)\n{')
    if bt.names:
        parts.append('    double ' + ', '.join('v_' + n for n in sorted(bt.names)) + ';')
    for name, n in bt.arrays.items():
        parts.append(f'    double a_{name}[{n * n}];')
    parts.extend(bt.lines)
    parts.append('}\n')
    if 'h' not in params:
        kt.params.discard('h')
    parts.append('int k3d(double *io, const double *par, int n)\n{')
    parts.append(f'    double r_[{_STATE}];')
    parts.append('    const double ' + ', '.join(
        f'{name} = par[{i}]' for i, name in enumerate(_PARAMS)) + ';')
    if kt.names:
        parts.append('    double ' + ', '.join('v_' + n for n in sorted(kt.names)) + ';')
    for name, n in kt.arrays.items():
        parts.append(f'    double a_{name}[{n * n}];')
    parts.append('    ' + ' '.join(f'(void){name};' for name in _PARAMS + ('n',)))
    parts.extend(kt.lines)
    parts.append('}\n')
    return '\n'.join(parts)


def cache_dir() -> str:
    """The directory of the compiled kernels: ``$GLIDER_KERNEL_CACHE``, else
    ``$XDG_CACHE_HOME/glider_dynamics``, else ``~/.cache/glider_dynamics``."""
    path = os.environ.get('GLIDER_KERNEL_CACHE')
    if path:
        return path
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return os.path.join(base, 'glider_dynamics')


def cache_limit() -> int:
    """The number of libraries the cache keeps: ``$GLIDER_KERNEL_CACHE_MAX``, else
    :data:`MAX_LIBRARIES`.

    Raises
    ------
    KernelBuildError
        A value that is not an integer >= 1.
    """
    value = os.environ.get('GLIDER_KERNEL_CACHE_MAX', '')
    if not value.strip():
        return MAX_LIBRARIES
    try:
        limit = int(value)
    except ValueError:
        limit = 0
    if limit < 1:
        raise KernelBuildError(f'GLIDER_KERNEL_CACHE_MAX={value!r}: must be an integer >= 1')
    return limit


def compiler() -> Tuple[str, ...]:
    """The C compiler's command (``$GLIDER_KERNEL_CC``, ``$CC`` or ``cc``), split as a shell
    would (``CC='ccache gcc'`` or ``'gcc -m64'`` work), its program as a resolved path.

    Raises
    ------
    KernelBuildError
        No such compiler, or a command that does not split (an unmatched quote).
    """
    name = os.environ.get('GLIDER_KERNEL_CC') or os.environ.get('CC') or 'cc'
    try:
        words = shlex.split(name)
    except ValueError as exc:
        raise KernelBuildError(f'C compiler {name!r}: {exc}') from None
    path = shutil.which(words[0]) if words else None
    if path is None:
        raise KernelBuildError(f'no C compiler {name!r} found')
    return (os.path.realpath(path), *words[1:])


_SELF = []


def _translator_digest():
    """SHA-256 of this module's source: a change of the translation changes every key."""
    if not _SELF:
        with open(__file__, 'rb') as f:
            _SELF.append(hashlib.sha256(f.read()).hexdigest())
    return _SELF[0]


def key(kernel_source: str, ballast_source: str) -> str:
    """The cache key of a variant: the SHA-256 of the Python source it is translated from
    (the C source is a function of it and of this module, whose digest is part of the key),
    the compiler (its command words, its program's size and time stamp), the flags and the
    machine.

    Raises
    ------
    KernelBuildError
        No compiler (:func:`compiler`).
    """
    cc = compiler()
    st = os.stat(cc[0])
    h = hashlib.sha256()
    for part in (str(FORMAT), _translator_digest(), ' '.join(cc), str(st.st_size),
                 str(st.st_mtime_ns), ' '.join(FLAGS), platform.machine(), kernel_source,
                 ballast_source):
        h.update(part.encode())
        h.update(b'\0')
    return h.hexdigest()[:32]


def _digest(path):
    with open(path, 'rb') as f:
        return hashlib.sha256(f.read()).hexdigest()


def _valid(lib, sig):
    """True when the library exists and matches its sidecar digest."""
    try:
        with open(sig) as f:
            expected = f.read().strip()
        return _digest(lib) == expected
    except OSError:
        return False


@contextlib.contextmanager
def _locked(path, wait=True):
    """Hold the lock file ``path`` (``flock``): yields True, or False at once when ``wait``
    is False and another holds it. The file held is the one at ``path``: an evicted key's
    lock file is removed while it is held, so a process that had opened it before and then
    gets its lock opens the new one."""
    import fcntl
    while True:
        with open(path, 'a') as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
                busy = False
            except BlockingIOError:
                busy = True
            if busy:                    # outside the handler: no exception chained to it
                yield False
                return
            try:
                mine, there = os.fstat(f.fileno()), os.stat(path)
                current = (mine.st_dev, mine.st_ino) == (there.st_dev, there.st_ino)
            except FileNotFoundError:
                current = False
            try:
                if current:
                    yield True
                    return
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)


def _write_atomic(path, data, directory):
    fd, tmp = tempfile.mkstemp(dir=directory, prefix='.tmp-')
    try:
        with os.fdopen(fd, 'wb') as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _compile(source, cc, lib, directory):
    fd, tmp = tempfile.mkstemp(dir=directory, prefix='.tmp-', suffix='.so')
    os.close(fd)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([*cc, *FLAGS, '-x', 'c', '-', '-o', tmp, '-lm'],
                              input=source.encode(), capture_output=True, timeout=300)
        if proc.returncode != 0:
            err = proc.stderr.decode(errors='replace').strip().splitlines()
            raise KernelBuildError(f'{" ".join(cc)} failed ({proc.returncode}): '
                                   f'{err[0] if err else "no message"}')
        os.replace(tmp, lib)
    except (OSError, subprocess.SubprocessError) as exc:
        raise KernelBuildError(f'compiling with {" ".join(cc)} failed: {exc}') from exc
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
    STATS['compiled'] += 1
    STATS['compile_s'] += time.perf_counter() - t0


def _paths(k, directory=None):
    """``(directory, library, digest, C source, lock file)`` of key ``k`` in the cache
    (default :func:`cache_dir`)."""
    directory = cache_dir() if directory is None else directory
    stem = os.path.join(directory, f'k3d-{k}')
    return directory, stem + '.so', stem + '.so.sha256', stem + '.c', stem + '.lock'


def _open(k, lib):
    t0 = time.perf_counter()
    try:
        handle = ctypes.CDLL(lib)
    except OSError as exc:
        raise KernelBuildError(f'loading {lib} failed: {exc}') from exc
    fn = handle.k3d
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
    fn.restype = ctypes.c_int
    with contextlib.suppress(OSError):
        os.utime(lib)                       # recently loaded: the last that _evict removes
    STATS['loaded'] += 1
    STATS['load_s'] += time.perf_counter() - t0
    _loaded[k] = fn
    return fn


def cached(k: str):
    """The ``k3d`` function of key ``k`` if it is loaded or valid in the cache (no
    compilation), else None."""
    fn = _loaded.get(k)
    if fn is not None:
        return fn
    _, lib, sig, _, _ = _paths(k)
    if _valid(lib, sig):
        with contextlib.suppress(KernelBuildError):
            return _open(k, lib)
    return None


def _unlink(*paths):
    """Remove the files that are there (best effort)."""
    for path in paths:
        with contextlib.suppress(OSError):
            os.unlink(path)


def _sweep(directory, keep, age=3600.0):
    """Remove what a process that died mid-build left, older than ``age`` [s]: temporary
    files, and the C source, digest and lock file of a key other than ``keep`` without a
    library, when all of them are that old (passed over while another process holds its
    lock: building it)."""
    now = time.time()
    newest = {}                         # key without a library -> its newest file [s]
    with contextlib.suppress(OSError), os.scandir(directory) as listing:
        entries = list(listing)
        libraries = {e.name for e in entries if e.name.startswith('k3d-')
                     and e.name.endswith('.so')}
        for entry in entries:
            name = entry.name
            with contextlib.suppress(OSError):
                if name.startswith('.tmp-'):
                    if now - entry.stat().st_mtime > age:
                        os.unlink(entry.path)
                    continue
                if not name.startswith('k3d-'):
                    continue
                for suffix in ('.c', '.so.sha256', '.lock'):
                    if name.endswith(suffix):
                        k = name[4:-len(suffix)]
                        if k != keep and f'k3d-{k}.so' not in libraries:
                            newest[k] = max(newest.get(k, 0.0), entry.stat().st_mtime)
                        break
    for k in sorted(k for k, mtime in newest.items() if now - mtime > age):
        _, lib, sig, src, lock = _paths(k, directory)
        with contextlib.suppress(OSError), _locked(lock, wait=False) as held:
            if held and not os.path.exists(lib):
                _unlink(sig, src, lock)                 # the lock: held, ours


def _evict(directory, keep, limit):
    """Remove the least recently loaded libraries (their digest, C source and lock file too)
    until the cache holds ``limit`` with ``keep`` among them, as far as it can: a library
    whose lock another process holds (building it), or that it cannot remove, is passed over
    (a build never fails for it); a process that is loading one from the cache without the
    lock finds it invalid or gone, as if it had never been built."""
    libs = []
    with contextlib.suppress(OSError), os.scandir(directory) as entries:
        for entry in entries:
            name = entry.name
            if name.startswith('k3d-') and name.endswith('.so') and name[4:-3] != keep:
                with contextlib.suppress(OSError):
                    libs.append((entry.stat().st_mtime_ns, name[4:-3]))
    excess = len(libs) + 1 - limit
    for loaded, k in sorted(libs):
        if excess <= 0:
            break
        _, lib, sig, src, lock = _paths(k, directory)
        try:
            with _locked(lock, wait=False) as held:
                if not held:
                    continue
                try:
                    listed = os.stat(lib).st_mtime_ns == loaded
                except FileNotFoundError:
                    listed = None       # removed meanwhile (another evictor): one fewer
                if listed is False:
                    continue            # rebuilt or loaded since it was listed: recent
                if listed:
                    os.unlink(lib)
                    STATS['evicted'] += 1
                excess -= 1
                _unlink(sig, src, lock)                 # the lock: held, ours
        except OSError:
            continue                    # not ours to remove (permissions): passed over


def build(k: str, kernel_source: str, ballast_source: str):
    """The ``k3d`` function of a variant (:func:`key` ``k``): from the cache, else translated
    (:func:`c_source`), compiled into the cache and loaded.

    Raises
    ------
    KernelBuildError
        No compiler, a failed compilation, an unusable cache directory, a source the
        translation does not cover, or a bad :func:`cache_limit`.
    """
    fn = cached(k)
    if fn is not None:
        return fn
    cc = compiler()
    limit = cache_limit()
    directory, lib, sig, src, lock = _paths(k)
    try:
        os.makedirs(directory, exist_ok=True)
        with _locked(lock):
            built = not _valid(lib, sig)              # another process may have built it
            if built:
                try:
                    _sweep(directory, k)
                    source = c_source(kernel_source, ballast_source)
                    _write_atomic(src, source.encode(), directory)
                    _compile(source, cc, lib, directory)
                    _write_atomic(sig, _digest(lib).encode(), directory)
                except BaseException:       # nothing of the key stays (the lock: ours)
                    _unlink(lib, sig, src, lock)
                    raise
            fn = _open(k, lib)                        # under the lock: never evicted meanwhile
    except OSError as exc:
        raise KernelBuildError(f'cache directory {directory}: {exc}') from exc
    if built:
        _evict(directory, k, limit)
    return fn


def wrap(fn, kind, python_variant):
    """A function with the signature of the Python variant (``rk4`` or ``rhs``) that runs the
    C function ``fn``. ``python_variant()`` gives the Python variant: it runs instead when the
    C result is not finite (or the state is not 20 numbers, or ``n`` not a small int), so that
    non-finite numbers and exceptions (``ZeroDivisionError``) behave as in Python.

    The state and the parameters go to C in :class:`array.array` buffers (building one costs a
    quarter of a ctypes array's), always all 20 and all 11 entries that the C code reads."""
    int_max = 2 ** 31 - 1

    if kind == 'rk4':
        def kernel(s, u1, u2, u3, u4, dl, h, n, servo):
            if type(n) is int and 0 <= n <= int_max:
                try:
                    buf = array('d', s)
                    if servo is None:
                        par = array('d', (u1, u2, u3, u4, dl, h, 0.0, 0.0, 0.0, 0.0, 0.0))
                    else:
                        (t1, t2, t3), kp, kd, _ = servo
                        par = array('d', (u1, u2, u3, u4, dl, h, t1, t2, t3, kp, kd))
                except TypeError:                  # not floats: Python's way with them
                    buf = ()
                if len(buf) == _STATE and fn(buf.buffer_info()[0], par.buffer_info()[0], n):
                    return buf.tolist()
            return python_variant()(s, u1, u2, u3, u4, dl, h, n, servo)
    else:
        def kernel(s, u1, u2, u3, u4, dl, servo):
            try:
                buf = array('d', s)
                if servo is None:
                    par = array('d', (u1, u2, u3, u4, dl, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
                else:
                    (t1, t2, t3), kp, kd, _ = servo
                    par = array('d', (u1, u2, u3, u4, dl, 0.0, t1, t2, t3, kp, kd))
            except TypeError:
                buf = ()
            if len(buf) == _STATE and fn(buf.buffer_info()[0], par.buffer_info()[0], 0):
                out = buf.tolist()
                out[-1] = u4
                return out
            return python_variant()(s, u1, u2, u3, u4, dl, servo)
    kernel.backend = 'c'
    return kernel
