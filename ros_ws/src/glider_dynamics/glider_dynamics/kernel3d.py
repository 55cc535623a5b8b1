"""Straight-line right-hand side and RK4 of the 3-D model, generated per model.

:func:`make_kernel` writes, for one :class:`~glider_dynamics.model3d.GliderModel3D`, the
Python source of its right-hand side (18) and of its RK4 loop with the four stages written
out, compiles it and returns the functions. What the generated code leaves out is decided
when it is written, from the model's constants:

- the vehicle's constants are float literals (``repr`` round-trips them exactly); a product
  with a constant that is exactly zero (an absent rudder, hull offset, current, added-mass
  cross term, a zero hydrodynamic coefficient) is not written;
- the mass matrix ``K`` is inverted by its connected blocks (the entries of ``K^-1``
  between two blocks are exact zeros and are never written: Seawing's ``K`` splits into the
  longitudinal ``(v1, v3, Omega2)`` and lateral ``(v2, Omega1, Omega3)`` motions);
- each combination of the servo's axes, of forced or zero ``u_bar`` inputs and of a running
  or idle pump is its own variant, generated on first use: without a servo and with zero
  inputs, ``P_p`` is constant and its stages are not computed; with the pump idle the
  ballast terms are read once per call;
- the RK4 stages are fused: each stage's derivatives stay in local variables, the stage
  inputs of the states that do not enter the right-hand side (``x``, ``y``, and ``z`` without
  a depth-dependent current or buoyancy) are not formed, the quaternion's rate is kept as
  ``2 q'`` with the 1/2 folded into the step's coefficients, and a quantity whose every term
  is negative is stored negated with the sign carried into its uses.

The physics is the one of :mod:`~glider_dynamics.model3d` (its module docstring); the kernel
before this one is kept as tests/model3d_reference.py, and tests/test_dynamics_model3d_kernel.py
flies both (the same trajectories within 1e-12). The generated source of a variant is
:meth:`Kernel.source`; docs/model3d.md (Speed) says how it is built and how to read it.
Each variant also runs as C (:mod:`~glider_dynamics.kernel3d_c`, the same operations
compiled: the same bits), selected by :class:`Kernel`'s backend.
"""

import linecache
import logging
import math
import os
import re
import threading
from typing import Optional

import numpy as np

#: State entries that a stage of RK4 may need as input (x and y never enter the right-hand
#: side; z only through a depth profile of the current or of the displaced mass).
_INPUTS = ('z', 'q0', 'q1', 'q2', 'q3', 'w1', 'w2', 'w3', 'v1', 'v2', 'v3',
           'r1', 'r2', 'r3', 'p1', 'p2', 'p3')
#: The derivatives the right-hand side computes (m_b's is u4), in state order.
_OUTPUTS = ('x', 'y', 'z', 'q0', 'q1', 'q2', 'q3', 'w1', 'w2', 'w3', 'v1', 'v2', 'v3',
            'r1', 'r2', 'r3', 'p1', 'p2', 'p3')
#: Derivatives kept scaled: the stored value is the derivative divided by this.
_SCALE = {'q0': 0.5, 'q1': 0.5, 'q2': 0.5, 'q3': 0.5}
_NU = ('v1', 'v2', 'v3', 'w1', 'w2', 'w3')          # order of K's rows and columns

_code_cache = {}
#: Inline the temporaries read once (:func:`_inline_once`); bench/model3d_profile.py turns it
#: off to count the work by section (the float operations are the same).
INLINE = True


def _lit(x):
    """A float literal (negative ones in parentheses)."""
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f'non-finite model constant {x!r}')
    text = repr(x)
    return f'({text})' if text.startswith('-') else text


class _Writer:
    """Lines of generated code with a table of symbols.

    A symbol is a name of the physics (``'F1'``, ``'k04'``, ``'r2'``) bound to ``None``
    (exactly zero) or to ``(variable, sign)``: its value is ``sign * variable``. Sums are
    written from terms ``(coefficient, symbol, symbol, ...)``; a term with a zero symbol or
    coefficient is dropped, and a sum whose terms are all negative is stored negated.
    """

    def __init__(self):
        self.lines = []
        self.sym = {}
        self.num = {}                  # the symbols that are constants: their values
        self.depth = 1
        self._anon = 0

    def line(self, text):
        self.lines.append('    ' * self.depth + text)

    def bind(self, name, var, sign=1):
        self.sym[name] = (var, sign)
        self.num.pop(name, None)

    def zero(self, name):
        self.sym[name] = None
        self.num.pop(name, None)

    def const(self, name, x):
        """Bind ``name`` to the constant ``x`` (folded into the terms that use it)."""
        x = float(x)
        if x == 0.0:
            self.zero(name)
            return
        self.sym[name] = (_lit(abs(x)), 1 if x > 0.0 else -1)
        self.num[name] = x

    def expr(self, terms):
        """``(text, sign)`` of the sum of the terms, or None when it is exactly zero; a
        ``float`` when it is a constant."""
        pos, neg = [], []
        cst = 0.0
        for term in terms:
            coef, names = float(term[0]), term[1:]
            if coef == 0.0:
                continue
            sign = 1 if coef > 0.0 else -1
            mag = abs(coef)
            factors = []
            dead = False
            for name in names:
                s = self.sym[name]
                if s is None:
                    dead = True
                    break
                if name in self.num:
                    mag *= abs(self.num[name])
                else:
                    factors.append(s[0])
                sign *= s[1]
            if dead:
                continue
            if not factors:
                cst += sign * mag
                continue
            if mag != 1.0:
                factors.insert(0, _lit(mag))
            (pos if sign > 0 else neg).append(' * '.join(factors))
        if cst > 0.0:
            pos.append(_lit(cst))
        elif cst < 0.0:
            neg.append(_lit(-cst))
        if not pos and not neg:
            return None
        if not pos and len(neg) == 1 and cst != 0.0:
            return cst
        if len(pos) == 1 and not neg and cst != 0.0:
            return cst
        if pos:
            return ' + '.join(pos) + ''.join(' - ' + t for t in neg), 1
        return ' + '.join(neg), -1

    def let(self, name, terms, var=None, positive=False):
        """Write ``var = sum of terms`` and bind ``name`` to it (None when it is zero).
        ``positive``: store the value itself, never its negation."""
        e = self.expr(terms)
        if e is None:
            self.zero(name)
            return None
        if isinstance(e, float):
            if var is None:
                self.const(name, e)
                return None
            e = (_lit(abs(e)), 1 if e > 0.0 else -1)
        text, sign = e
        if var is None and not positive and text.isidentifier():
            self.bind(name, text, sign)              # a copy of one symbol: an alias
            return text
        var = var or name
        if sign < 0 and positive:
            text, sign = f'-({text})', 1
        self.line(f'{var} = {text}')
        self.bind(name, var, sign)
        return var

    def group(self, terms):
        """An anonymous symbol for a parenthesized sum (None when zero)."""
        e = self.expr(terms)
        self._anon += 1
        name = f'#{self._anon}'
        if e is None:
            self.zero(name)
        elif isinstance(e, float):
            self.const(name, e)
        else:
            text, sign = e
            self.bind(name, text if len(terms) == 1 and ' ' not in text else f'({text})', sign)
        return name

    def value(self, name):
        """Source text of a symbol's value with its sign (``0.0`` when zero)."""
        s = self.sym[name]
        if s is None:
            return '0.0'
        return s[0] if s[1] > 0 else f'(-{s[0]})'


class _Spec:
    """What one model's generated code depends on (constants and structure)."""

    def __init__(self, model):
        p, td = model.vehicle, model.three_d
        self.name = p.name
        self.exact = model.form == 'exact'
        self.hydro = bool(model.hydrodynamics)
        self.law = model.displaced_mass
        cur = model.current
        self.cur_fn = cur if callable(cur) else None
        self.cur = (0.0, 0.0, 0.0) if self.cur_fn is not None else tuple(float(c) for c in cur)
        self.m_h, self.m_bar, self.g, self.m = p.m_h, p.m_bar, p.g, p.m
        self.mf = (p.m_f1, td.m_f2, p.m_f3)
        self.J = (td.J1, p.J2, td.J3)
        self.coef = dict(K_D0=p.K_D0, K_D=p.K_D, K_L0=p.K_L0, K_L=p.K_L, K_M0=p.K_M0,
                         K_M=p.K_M, K_b=td.K_beta, K_MR=td.K_MR, K_p=td.K_p, K_q=td.K_q,
                         K_MY=td.K_MY, K_r=td.K_r)
        rud = td.rudder
        self.K_SFd, self.K_MYd = (rud.K_SF_delta, rud.K_MY_delta) if rud is not None \
            else (0.0, 0.0)
        self.rudder = self.K_SFd != 0.0 or self.K_MYd != 0.0
        self.hull_cg = tuple(float(c) for c in td.hull_cg)
        hx, hy, hz = self.hull_cg
        skew = np.array([[0.0, -hz, hy], [hz, 0.0, -hx], [-hy, hx, 0.0]])
        #: C: the block of K coupling v (rows) with Omega (columns)
        self.C = (np.array(td.D_f, dtype=float).T - p.m_h * skew).tolist()
        # connected blocks of K (v_i and Omega_j joined where C_ij != 0)
        parent = list(range(6))

        def root(i):
            while parent[i] != i:
                i = parent[i]
            return i
        for i in range(3):
            for j in range(3):
                if self.C[i][j] != 0.0:
                    parent[root(i)] = root(3 + j)
        groups = {}
        for i in range(6):
            groups.setdefault(root(i), []).append(i)
        self.blocks = sorted(groups.values())
        where = {i: b for b in range(len(self.blocks)) for i in self.blocks[b]}
        #: the entries (i, j) of K^-1 that are not structurally zero
        self.kinv = tuple((i, j) for i in range(6) for j in range(6) if where[i] == where[j])
        #: the entries of K^-1's top-left block that the servo's A_c takes (upper triangle)
        self.ka = tuple((i, j) for i, j in self.kinv if i <= j < 3)
        self.inv_mbar = 1.0 / self.m_bar
        #: hydrostatics h(z, zeta) -> (displaced mass, its first moment): the hull at the
        #: surface (it replaces the displaced-mass law in the equations of motion)
        self.hull = getattr(model, 'hydrostatics', None)
        #: the net weight is constant for a ballast value (a ballast term)
        self.const_weight = self.law is None and self.hull is None
        #: Python callbacks in the generated code (the C kernel does not take them)
        self.callbacks = not (self.law is None and self.hull is None and self.cur_fn is None)
        self.key = (self.exact, self.hydro, self.law is None, self.hull is None,
                    self.cur_fn is None, self.cur,
                    self.m_h, self.m_bar, self.g, self.m, self.mf, self.J,
                    tuple(sorted(self.coef.items())), self.K_SFd, self.K_MYd, self.hull_cg,
                    tuple(map(tuple, self.C)))

    def ballast_names(self):
        names = ['m1', 'm2', 'm3']
        if self.const_weight:
            names.append('w0')
        names += [f'k{i}{j}' for i, j in self.kinv]
        names += [f'ka{i}{j}' for i, j in self.ka]
        return names


def _ballast_code(w, sp, mb):
    """Write the ballast terms (:meth:`_Spec.ballast_names`) at the ballast in variable
    ``mb``: the masses, the net weight, K^-1 by blocks (closed forms up to 3 x 3) and the
    servo's ``ka``. Entries that do not depend on the ballast become literals."""
    w.line(f'ms = {_lit(sp.m_h)} + {mb}')
    for i in range(3):
        w.line(f'm{i + 1} = ms + {_lit(sp.mf[i])}')
        w.bind(f'm{i + 1}', f'm{i + 1}')
    if sp.const_weight:
        w.line(f'w0 = (ms + {_lit(sp.m_bar)} - {_lit(sp.m)}) * {_lit(sp.g)}')
        w.bind('w0', 'w0')

    const = w.const
    for bi, b in enumerate(sp.blocks):
        n = len(b)
        # the block's entries as symbols K<i><j>
        for i in b:
            for j in b:
                name = f'K{i}{j}'
                if i == j:
                    if i < 3:
                        w.sym[name] = w.sym[f'm{i + 1}']
                    else:
                        const(name, sp.J[i - 3])
                elif i < 3 <= j:
                    const(name, sp.C[i][j - 3])
                elif j < 3 <= i:
                    const(name, sp.C[j][i - 3])
                else:
                    w.zero(name)
        if n == 1:
            i = b[0]
            if i < 3:
                w.line(f'k{i}{i} = 1.0 / m{i + 1}')
                w.bind(f'k{i}{i}', f'k{i}{i}')
            else:
                const(f'k{i}{i}', 1.0 / sp.J[i - 3])
            continue
        if n > 3:
            rows = ', '.join('[' + ', '.join(w.value(f'K{i}{j}') for j in b) + ']' for i in b)
            w.line(f'inv{bi} = inverse([{rows}])')
            for ii, i in enumerate(b):
                for jj, j in enumerate(b):
                    w.line(f'k{i}{j} = inv{bi}[{ii}][{jj}]')
                    w.bind(f'k{i}{j}', f'k{i}{j}')
            continue
        x = [[f'K{i}{j}' for j in b] for i in b]
        if n == 2:
            cof = [[(1, x[1][1])], [(-1, x[0][1])]], [[(-1, x[1][0])], [(1, x[0][0])]]
            det = [(1, x[0][0], x[1][1]), (-1, x[0][1], x[1][0])]
        else:
            def c(i, j):
                # cofactor (j, i): the entry (i, j) of the adjugate
                r = [k for k in range(3) if k != j]
                s = [k for k in range(3) if k != i]
                sgn = 1 if (i + j) % 2 == 0 else -1
                return [(sgn, x[r[0]][s[0]], x[r[1]][s[1]]),
                        (-sgn, x[r[0]][s[1]], x[r[1]][s[0]])]
            cof = [[c(i, j) for j in range(3)] for i in range(3)]
            for i in range(3):
                for j in range(3):
                    w.let(f'cof{bi}{i}{j}', cof[i][j])
            cof = [[[(1, f'cof{bi}{i}{j}')] for j in range(3)] for i in range(3)]
            det = [(1, x[0][k], f'cof{bi}{k}0') for k in range(3)]
        w.let(f'det{bi}', det, positive=True)
        w.line(f'idet{bi} = 1.0 / det{bi}')
        w.bind(f'idet{bi}', f'idet{bi}')
        for ii, i in enumerate(b):
            for jj, j in enumerate(b):
                w.let(f'k{i}{j}', [t + (f'idet{bi}',) for t in cof[ii][jj]], var=f'k{i}{j}')
    inv_mbar = 1.0 / sp.m_bar
    for i, j in sp.ka:
        if i == j:
            w.let(f'ka{i}{j}', [(1, f'k{i}{j}'), (inv_mbar,)], var=f'ka{i}{j}')
        else:
            w.sym[f'ka{i}{j}'] = w.sym[f'k{i}{j}']


def ballast_function(sp):
    """Source of ``ballast(mb)``: the tuple of :meth:`_Spec.ballast_names` at ``mb``."""
    w = _Writer()
    w.depth = 0
    w.line('def ballast(mb):')
    w.depth = 1
    _ballast_code(w, sp, 'mb')
    w.line(f'return ({", ".join(w.value(n) for n in sp.ballast_names())},)')
    return '\n'.join(w.lines) + '\n'


def _inverse(a):
    """Inverse of a small nonsingular matrix (list of rows) by Gauss-Jordan elimination with
    partial pivoting, in plain floats."""
    n = len(a)
    if n == 1:
        return [[1.0 / a[0][0]]]
    m = [list(map(float, row)) + [1.0 if i == j else 0.0 for j in range(n)]
         for i, row in enumerate(a)]
    for c in range(n):
        p = max(range(c, n), key=lambda i: abs(m[i][c]))
        if m[p][c] == 0.0:
            raise ValueError('the mass matrix is singular')
        m[c], m[p] = m[p], m[c]
        piv = m[c][c]
        m[c] = [x / piv for x in m[c]]
        for i in range(n):
            if i != c and m[i][c] != 0.0:
                f = m[i][c]
                m[i] = [x - f * y for x, y in zip(m[i], m[c])]
    return [row[n:] for row in m]


def _core(w, sp, inp, out, axes, forced, law_z, cur_z):
    """Write one evaluation of the right-hand side.

    ``inp`` maps the state names of :data:`_INPUTS` (and ``'mb'``) to the variables holding
    this stage's input; ``out(name)`` gives the variable of the derivative of ``name``.
    Binds the symbols ``'d' + name`` of :data:`_OUTPUTS` (the derivatives, scaled by
    :data:`_SCALE`).
    """
    for name, var in inp.items():
        w.bind(name, var)
    L = w.let
    grp = w.group
    inv_mbar = 1.0 / sp.m_bar
    # -- dr_p/dt (14)
    w.line('# -- dr_p/dt (14)')
    for i, (a, b, c) in enumerate((('1', '2', '3'), ('2', '3', '1'), ('3', '1', '2'))):
        L('rd' + a, [(inv_mbar, 'p' + a), (-1, 'v' + a), (-1, 'w' + b, 'r' + c),
                     (1, 'w' + c, 'r' + b)], var=out('r' + a))
        w.sym['dr' + a] = w.sym['rd' + a]
    # -- attitude
    w.line('# -- attitude: R, R v, q\'')
    for a in '0123':
        L(f'q{a}{a}', [(1, 'q' + a, 'q' + a)])
    w.line('n2 = 2.0 / (q00 + q11 + q22 + q33)')
    w.bind('n2', 'n2')
    for a, b in ('01', '02', '03', '12', '13', '23'):
        L(f'q{a}{b}', [(1, 'q' + a, 'q' + b)])
    L('z1', [(1, grp([(1, 'q13'), (-1, 'q02')]), 'n2')])
    L('z2', [(1, grp([(1, 'q23'), (1, 'q01')]), 'n2')])
    L('z3', [(1.0,), (-1, grp([(1, 'q11'), (1, 'q22')]), 'n2')])
    cx, cy, cz = sp.cur
    if cur_z:
        w.line(f'c1, c2, c3 = cur({inp["z"]})')
        for c in ('c1', 'c2', 'c3'):
            w.bind(c, c)
        cterm = [[(1, 'c1')], [(1, 'c2')], [(1, 'c3')]]
    else:
        cterm = [[(cx,)], [(cy,)], [(cz,)]]
    # x' = R[0] v: v1 - ((q22 + q33) v1 - (q12 - q03) v2 - (q13 + q02) v3) n2, and y'
    L('dx', [(1, 'v1'), (-1, grp([(1, grp([(1, 'q22'), (1, 'q33')]), 'v1'),
                                  (-1, grp([(1, 'q12'), (-1, 'q03')]), 'v2'),
                                  (-1, grp([(1, 'q13'), (1, 'q02')]), 'v3')]), 'n2')]
      + cterm[0], var=out('x'))
    L('dy', [(1, 'v2'), (-1, grp([(1, grp([(1, 'q11'), (1, 'q33')]), 'v2'),
                                  (-1, grp([(1, 'q12'), (1, 'q03')]), 'v1'),
                                  (-1, grp([(1, 'q23'), (-1, 'q01')]), 'v3')]), 'n2')]
      + cterm[1], var=out('y'))
    L('dz', [(1, 'z1', 'v1'), (1, 'z2', 'v2'), (1, 'z3', 'v3')] + cterm[2], var=out('z'))
    # 2 q' = q (0, Omega)
    L('dq0', [(-1, 'q1', 'w1'), (-1, 'q2', 'w2'), (-1, 'q3', 'w3')], var=out('q0'))
    L('dq1', [(1, 'q0', 'w1'), (1, 'q2', 'w3'), (-1, 'q3', 'w2')], var=out('q1'))
    L('dq2', [(1, 'q0', 'w2'), (1, 'q3', 'w1'), (-1, 'q1', 'w3')], var=out('q2'))
    L('dq3', [(1, 'q0', 'w3'), (1, 'q1', 'w2'), (-1, 'q2', 'w1')], var=out('q3'))
    # -- water forces and moments
    w.line('# -- water forces and moments')
    fh = ('Fh1', 'Fh2', 'Fh3', 'Th1', 'Th2', 'Th3')
    if sp.hydro:
        k = sp.coef
        w.line(f'vxz = hypot_({inp["v1"]}, {inp["v3"]})')
        w.line('if vxz > 0.0:')
        w.depth += 1
        w.line(f'V = hypot_(vxz, {inp["v2"]})')
        w.line('V2 = V * V')
        w.bind('V2', 'V2')
        w.line(f'alpha = atan2_({inp["v3"]}, {inp["v1"]})')
        w.line(f'beta = atan2_({inp["v2"]}, vxz)')
        w.line('iv = 1.0 / vxz')
        for s in ('vxz', 'V', 'alpha', 'beta', 'iv'):
            w.bind(s, s)
        L('ca', [(1, 'v1', 'iv')])
        L('sa', [(1, 'v3', 'iv')])
        L('A1', [(1, 'V', 'v1')])                      # V^2 cos(alpha) cos(beta)
        L('A3', [(1, 'V', 'v3')])                      # V^2 sin(alpha) cos(beta)
        L('B2', [(1, 'V', 'v2')])                      # V^2 sin(beta)
        L('Bc', [(1, 'V', 'vxz')])                     # V^2 cos(beta)
        L('cs', [(1, 'B2', 'ca')])                     # V^2 cos(alpha) sin(beta)
        L('ss', [(1, 'B2', 'sa')])                     # V^2 sin(alpha) sin(beta)
        L('V2ca', [(1, 'V2', 'ca')])
        L('V2sa', [(1, 'V2', 'sa')])
        if sp.rudder:
            w.bind('sfd', 'sfd')
            w.bind('myd', 'myd')
        else:
            w.zero('sfd')
            w.zero('myd')
        # the current-frame coefficients over V^2: -drag, side force, lift; moments
        L('nd', [(-k['K_D0'],), (-k['K_D'], 'alpha', 'alpha')])
        L('sf', [(k['K_b'], 'beta'), (1, 'sfd')])
        L('lf', [(k['K_L0'],), (k['K_L'], 'alpha')])
        L('t1', [(k['K_MR'], 'beta'), (k['K_p'], 'w1')])
        L('t2', [(k['K_M0'],), (k['K_M'], 'alpha'), (k['K_q'], 'w2')])
        L('t3', [(k['K_MY'], 'beta'), (k['K_r'], 'w3'), (1, 'myd')])
        L('Fh1', [(1, 'nd', 'A1'), (-1, 'sf', 'cs'), (1, 'lf', 'V2sa')])
        L('Fh2', [(1, 'nd', 'B2'), (1, 'sf', 'Bc')])
        L('Fh3', [(1, 'nd', 'A3'), (-1, 'sf', 'ss'), (-1, 'lf', 'V2ca')])
        L('Th1', [(1, 't1', 'A1'), (-1, 't2', 'cs'), (-1, 't3', 'V2sa')])
        L('Th2', [(1, 't1', 'B2'), (1, 't2', 'Bc')])
        L('Th3', [(1, 't1', 'A3'), (-1, 't2', 'ss'), (1, 't3', 'V2ca')])
        w.depth -= 1
        w.line('else:')
        w.line('    ' + ' = '.join(w.sym[n][0] for n in fh if w.sym[n] is not None)
               + ' = 0.0')
    else:
        for n in fh:
            w.zero(n)
    # -- momenta, F_bar, T_bar
    w.line('# -- momenta, F_bar and T_bar')
    if sp.hull is not None:
        # the buoyancy of a hull breaking the surface, at its submerged part's centre
        w.line(f'm_disp, b1, b2, b3 = hull({inp["z"]}, {w.value("z1")}, {w.value("z2")}, '
               f'{w.value("z3")})')
        w.line(f'w0 = ({_lit(sp.m_h)} + {inp["mb"]} + {_lit(sp.m_bar)} - m_disp)'
               f' * {_lit(sp.g)}')
        for name in ('w0', 'b1', 'b2', 'b3'):
            w.bind(name, name)
    elif law_z:
        w.line(f'w0 = ({_lit(sp.m_h)} + {inp["mb"]} + {_lit(sp.m_bar)} - law({inp["z"]}))'
               f' * {_lit(sp.g)}')
        w.bind('w0', 'w0')
    # Pv = M v + C Omega, Pi' = C' v + J Omega: the momenta P = Pv + P_p and
    # Pi = Pi' + r_p x P_p without the moving mass's parts.
    # 'paper': F_bar = P x Omega + ..., T_bar = Pi x Omega + Pv x v + ... (the printed (18));
    # 'exact': T_bar = Pi x Omega + P x v - dr_p/dt x P_p + ..., which with (14) and the
    # Jacobi identity is Pi' x Omega + Pv x v + r_p x (P_p x Omega) + ...: r_p x P_p and
    # dr_p/dt x P_p are not formed. F_bar = P x Omega + ... in both forms.
    C = sp.C
    v, om = ('v1', 'v2', 'v3'), ('w1', 'w2', 'w3')
    cyc = ((1, 2), (2, 0), (0, 1))
    for i in range(3):
        L(f'Pv{i + 1}', [(1, f'm{i + 1}', v[i])] + [(C[i][j], om[j]) for j in range(3)])
    rxp = [[(1, 'r2', 'p3'), (-1, 'r3', 'p2')], [(1, 'r3', 'p1'), (-1, 'r1', 'p3')],
           [(1, 'r1', 'p2'), (-1, 'r2', 'p1')]]
    for j in range(3):
        L(f'Pi{j + 1}', [(C[i][j], v[i]) for i in range(3)] + [(sp.J[j], om[j])]
          + ([] if sp.exact else rxp[j]))
    if sp.exact:
        for i, (b, c) in enumerate(cyc):
            L(f'pO{i + 1}', [(1, f'p{b + 1}', om[c]), (-1, f'p{c + 1}', om[b])])
    for i in range(3):
        L(f'P{i + 1}', [(1, f'Pv{i + 1}'), (1, f'p{i + 1}')])
    u_on = [f'u{i + 1}' for i in range(3) if forced and not axes[i]]
    for i in range(3):
        if f'u{i + 1}' in u_on:
            w.bind(f'u{i + 1}', f'u{i + 1}')
        else:
            w.zero(f'u{i + 1}')
    for i, (b, c) in enumerate(cyc):
        # the same expression in both forms (their v' agree to the bit)
        L(f'F{i + 1}', [(1, f'P{b + 1}', om[c]), (-1, f'P{c + 1}', om[b]),
                        (1, 'w0', f'z{i + 1}'), (1, f'Fh{i + 1}'), (-1, f'u{i + 1}')])
    offset = any(sp.hull_cg)
    gm = sp.g * sp.m_bar
    if offset:
        for i in range(3):
            L(f'gc{i + 1}', [(gm, f'r{i + 1}'), (sp.g * sp.m_h * sp.hull_cg[i],)])
    for i, (b, c) in enumerate(cyc):
        B, Cc = str(b + 1), str(c + 1)
        terms = [(1, 'Pi' + B, om[c]), (-1, 'Pi' + Cc, om[b]),
                 (1, 'Pv' + B, v[c]), (-1, 'Pv' + Cc, v[b])]
        if sp.exact:
            terms += [(1, 'r' + B, 'pO' + Cc), (-1, 'r' + Cc, 'pO' + B)]
        if offset:
            terms += [(1, 'gc' + B, 'z' + Cc), (-1, 'gc' + Cc, 'z' + B)]
        else:
            terms.append((gm, grp([(1, 'r' + B, 'z' + Cc), (-1, 'r' + Cc, 'z' + B)])))
        terms += [(1, f'Th{i + 1}'), (-1, 'r' + B, 'u' + Cc), (1, 'r' + Cc, 'u' + B)]
        if sp.hull is not None:                  # the buoyancy's moment, -g h x zeta
            terms += [(-sp.g, 'b' + B, 'z' + Cc), (sp.g, 'b' + Cc, 'z' + B)]
        L(f'T{i + 1}', terms)
    # -- (v', Omega') = K^-1 (F_bar, T_bar)
    w.line("# -- (v', Omega') = K^-1 (F_bar, T_bar)")
    f = ('F1', 'F2', 'F3', 'T1', 'T2', 'T3')
    servo = any(axes)
    nu_name = [('dv1', 'dv2', 'dv3', 'dw1', 'dw2', 'dw3')[i] for i in range(6)]
    for i in range(6):
        terms = [(1, f'k{i}{j}', f[j]) for j in range(6) if (i, j) in sp.kinv]
        if servo:
            L('e' + nu_name[i], terms)
        else:
            L(nu_name[i], terms, var=out(_NU[i]))
    for i in range(3):
        name = f'u{i + 1}'
        if axes[i]:
            continue
        w.sym[f'dp{i + 1}'] = w.sym[name]           # P_p' = u_bar off the servo's axes
    if not servo:
        return
    S = [i for i in range(3) if axes[i]]
    # -- servo: g = a* + v' + Omega' x r_p + Omega x dr_p/dt on its axes (u_bar's term is
    # zero there)
    w.line('# -- servo: g')
    ev, ew = ('edv1', 'edv2', 'edv3'), ('edw1', 'edw2', 'edw3')
    r, rd = ('r1', 'r2', 'r3'), ('rd1', 'rd2', 'rd3')
    for i in S:
        b, c = cyc[i]
        L(f'g{i + 1}', [(1, f'kpt{i + 1}'), (-1, 'kp', r[i]), (-1, 'kd', rd[i]), (1, ev[i]),
                        (1, ew[b], r[c]), (-1, ew[c], r[b]), (1, om[b], rd[c]),
                        (-1, om[c], rd[b])])
    # -- servo: W = K^-1 Y' (6 x 3, Y' = [I; hat(r_p)]) on the servo's columns, and
    # A_c = I/m_bar + Y W = I/m_bar + W_v - hat(r_p) W_Omega (symmetric). With
    # K^-1 = [[A, B], [B', C]]: W_v = A + G, G = B hat(r_p); W_Omega = B' + C hat(r_p).
    w.line("# -- servo: A_c = I/m_bar + Y K^-1 Y'")
    # the nonzero entries of row i of hat(r_p): (column k, sign, r)
    hat = (((1, -1, 'r3'), (2, 1, 'r2')), ((0, 1, 'r3'), (2, -1, 'r1')),
           ((0, -1, 'r2'), (1, 1, 'r1')))

    def times_hat(row, j):
        # (K^-1[row, 3:6] hat(r_p))_j = sum_k K^-1[row][3 + k] hat(r_p)[k][j]
        return [(sgn, f'k{row}{3 + k}', rr) for k in range(3) for kk, sgn, rr in hat[k]
                if kk == j]
    for i in range(3):
        for j in S:
            # A_c's diagonal takes G_ii (with ka_ii = A_ii + 1/m_bar), W_v the sum
            L(f'G{i}{j}', times_hat(i, j))
            L(f'W{i}{j}', [(1, f'k{i}{j}'), (1, f'G{i}{j}')])
    for i in range(3, 6):
        for j in S:
            L(f'W{i}{j}', [(1, f'k{i}{j}')] + times_hat(i, j))
    for i in S:
        for j in S:
            if j < i:
                continue
            if i == j:
                terms = [(1, f'ka{i}{i}'), (1, f'G{i}{i}')]
            else:
                terms = [(1, f'W{i}{j}')]
            for k, sgn, rr in hat[i]:                 # - (hat(r_p) W_Omega)_ij
                terms.append((-sgn, rr, f'W{3 + k}{j}'))
            L(f'A{i}{j}', terms)
            if i != j:
                w.sym[f'A{j}{i}'] = w.sym[f'A{i}{j}']
    # -- servo: solve A_c u_S = g
    w.line('# -- servo: solve A_c u_S = g')
    sv = [out(f'p{i + 1}') for i in range(3)]         # u_S, the servo's P_p'

    def quot(name, num, den, var=None):
        # var = num / den as a symbol with the signs of both
        n, d = w.sym[num], w.sym[den]
        if n is None:
            w.zero(name)
            return
        var = var or name
        w.line(f'{var} = {n[0]} / {d[0]}')
        w.bind(name, var, n[1] * d[1])

    def qgroup(num, den):
        n, d = w.sym[num], w.sym[den]
        if n is None:
            return grp([])
        w._anon += 1
        name = f'#{w._anon}'
        w.bind(name, f'({n[0]} / {d[0]})', n[1] * d[1])
        return name
    if len(S) == 3:
        # A_c = L D L' (symmetric positive definite)
        quot('l10', 'A01', 'A00')
        quot('l20', 'A02', 'A00')
        L('d11', [(1, 'A11'), (-1, 'l10', 'A01')])
        L('c21', [(1, 'A12'), (-1, 'l20', 'A01')])
        quot('l21', 'c21', 'd11')
        L('y2', [(1, 'g2'), (-1, 'l10', 'g1')])
        L('num3', [(1, 'g3'), (-1, 'l20', 'g1'), (-1, 'l21', 'y2')])
        L('den3', [(1, 'A22'), (-1, 'l20', 'A02'), (-1, 'l21', 'c21')])
        quot('s3', 'num3', 'den3', var=sv[2])
        L('s2', [(1, qgroup('y2', 'd11')), (-1, 'l21', 's3')], var=sv[1])
        L('s1', [(1, qgroup('g1', 'A00')), (-1, 'l10', 's2'), (-1, 'l20', 's3')], var=sv[0])
    elif len(S) == 2:
        i, j = S
        a, b = i + 1, j + 1
        L('det', [(1, f'A{i}{i}', f'A{j}{j}'), (-1, f'A{i}{j}', f'A{i}{j}')])
        L('numa', [(1, f'A{j}{j}', f'g{a}'), (-1, f'A{i}{j}', f'g{b}')])
        L('numb', [(1, f'A{i}{i}', f'g{b}'), (-1, f'A{i}{j}', f'g{a}')])
        quot(f's{a}', 'numa', 'det', var=sv[i])
        quot(f's{b}', 'numb', 'det', var=sv[j])
    else:
        i = S[0]
        quot(f's{i + 1}', f'g{i + 1}', f'A{i}{i}', var=sv[i])
    for i in range(3):
        if axes[i]:
            w.sym[f'dp{i + 1}'] = w.sym[f's{i + 1}']
        else:
            w.zero(f's{i + 1}')
    # -- servo: (v', Omega') -= W u_S
    w.line("# -- servo: (v', Omega') -= K^-1 Y' u_S")
    for i in range(6):
        terms = [(1, 'e' + nu_name[i])] + [(-1, f'W{i}{j}', f's{j + 1}') for j in S]
        L(nu_name[i], terms, var=out(_NU[i]))


def _servo_inputs(servo, u1, u2, u3):
    """The servo's axes and the ``u_bar`` inputs with the servoed axes' set to 0."""
    if servo is None:
        return (False, False, False), u1, u2, u3
    axes = servo[3]
    return (axes, 0.0 if axes[0] else u1, 0.0 if axes[1] else u2,
            0.0 if axes[2] else u3)


class Kernel:
    """The generated right-hand side and RK4 of one model.

    ``rhs(s, u1, u2, u3, u4, delta, servo)`` returns the 20 derivatives (with a servo,
    entries 16-18 are its force); ``rk4(s, u1, u2, u3, u4, delta, h, n, servo)`` takes ``n``
    RK4 steps of ``h`` [s] and returns the state (a list). ``s`` is a sequence of 20 floats,
    ``servo`` :meth:`~glider_dynamics.model3d.MassServo.packed` or None.

    Each variant runs as Python (this module's generated code) or as its C translation
    (:mod:`~glider_dynamics.kernel3d_c`: the same results to the bit), by ``backend``
    (:func:`select_backend`):

    ``'auto'`` (the default)
        C when the variant's library is in the cache; otherwise Python, and once the variant
        has taken :data:`COMPILE_AFTER` steps its library is built in a background thread and
        replaces the Python variant when it is ready (a short run never waits for, nor pays
        for, a compiler).
    ``'c'``
        C, compiled on first use if it is not in the cache (the caller waits).
    ``'python'``
        Python.

    A model with a Python callback (a depth-dependent current, a displaced-mass law,
    hydrostatics) runs Python; so does every variant of every model once a C build has failed
    in the process (one warning is logged).
    """

    __slots__ = ('rhs', 'rk4', 'mode', '_spec', '_variants', '_python', '_ballast',
                 '_pending', '_model_name')

    def __init__(self, model, backend: Optional[str] = None):
        self._spec = _Spec(model)
        self.mode = select_backend(backend)
        if self._spec.callbacks or 'fallback' in _warned:      # a callback; a failed build
            self.mode = 'python'
        self._variants = {}
        self._python = {}
        self._pending = {}
        self._ballast = _ballast_cache(self._spec)
        variants = self._variants
        build = self._build

        def rhs(s, u1, u2, u3, u4, dl, servo=None):
            axes, u1, u2, u3 = _servo_inputs(servo, u1, u2, u3)
            key = ('rhs', axes, u1 != 0.0 or u2 != 0.0 or u3 != 0.0, False)
            fn = variants.get(key)
            if fn is None:
                fn = build(key)
            return fn(s, u1, u2, u3, u4, dl, servo)

        def rk4(s, u1, u2, u3, u4, dl, h, n, servo=None):
            axes, u1, u2, u3 = _servo_inputs(servo, u1, u2, u3)
            key = ('rk4', axes, u1 != 0.0 or u2 != 0.0 or u3 != 0.0, u4 != 0.0)
            fn = variants.get(key)
            if fn is None:
                fn = build(key)
            return fn(s, u1, u2, u3, u4, dl, h, n, servo)

        self.rhs = rhs
        self.rk4 = rk4

    @property
    def backend(self) -> str:
        """``'c'`` when the C kernel is used or may be (``'auto'`` or ``'c'`` and no build has
        failed), else ``'python'``; :meth:`backends` says what the built variants run."""
        return 'python' if self.mode == 'python' else 'c'

    def backends(self) -> dict:
        """``{variant key: 'c' or 'python'}`` for the variants built so far."""
        return {k: getattr(fn, 'backend', 'python') for k, fn in self._variants.items()}

    def wait(self, timeout: Optional[float] = None) -> bool:
        """Wait for the background builds started so far; True when none is left running."""
        for thread in list(self._pending.values()):
            thread.join(timeout)
        return not any(t.is_alive() for t in self._pending.values())

    def source(self, kind='rk4', axes=(True, True, True), forced=False, pumping=False):
        """The generated source of one variant (``kind`` ``'rk4'`` or ``'rhs'``)."""
        return _source(self._spec, (kind, tuple(bool(a) for a in axes), bool(forced),
                                    bool(pumping)))

    def c_source(self, kind='rk4', axes=(True, True, True), forced=False, pumping=False):
        """The C translation of :meth:`source` (:func:`kernel3d_c.c_source`)."""
        from . import kernel3d_c
        return kernel3d_c.c_source(self.source(kind, axes, forced, pumping),
                                   ballast_function(self._spec))

    def _build(self, key):
        fn = None
        if self.mode != 'python':
            fn = self._build_c(key)
        if fn is None:
            fn = self._python_variant(key)
        self._variants[key] = fn
        return fn

    def _texts(self, key):
        sp = self._spec
        tkey = ('text', sp.key, key, INLINE)
        texts = _code_cache.get(tkey)
        if texts is None:
            texts = (_source(sp, key), ballast_function(sp))
            _code_cache[tkey] = texts
        return texts

    def _build_c(self, key):
        """The C variant (or None: the Python variant runs, maybe while it is built)."""
        from . import kernel3d_c
        try:
            text, bal = self._texts(key)
            k = kernel3d_c.key(text, bal)
            cfn = kernel3d_c.cached(k)
            if cfn is None and self.mode == 'c':
                cfn = kernel3d_c.build(k, text, bal)
        except kernel3d_c.KernelBuildError as exc:
            self._failed(exc)
            return None
        if cfn is not None:
            return kernel3d_c.wrap(cfn, key[0], lambda: self._python_variant(key))
        return self._counting(key, k)

    def _failed(self, exc):
        _warn_fallback(exc)
        self.mode = 'python'

    def _counting(self, key, k):
        """The Python variant, counting its steps; at :data:`COMPILE_AFTER` the C build
        starts in the background and the plain Python variant takes over until it is done."""
        py = self._python_variant(key)
        count = [0]

        def start():
            self._variants[key] = py
            thread = threading.Thread(target=self._background, args=(key, k),
                                      name=f'kernel3d build {key[0]}', daemon=True)
            self._pending[key] = thread
            thread.start()
        if key[0] == 'rk4':
            def counted(s, u1, u2, u3, u4, dl, h, n, servo):
                count[0] += n
                if count[0] >= COMPILE_AFTER:
                    start()
                return py(s, u1, u2, u3, u4, dl, h, n, servo)
        else:
            def counted(s, u1, u2, u3, u4, dl, servo):
                count[0] += 1
                if count[0] >= COMPILE_AFTER:
                    start()
                return py(s, u1, u2, u3, u4, dl, servo)
        return counted

    def _background(self, key, k):
        from . import kernel3d_c
        try:
            text, bal = self._texts(key)
            cfn = kernel3d_c.build(k, text, bal)
        except kernel3d_c.KernelBuildError as exc:
            self._failed(exc)
            return
        except Exception as exc:                          # never kill the caller's process
            self._failed(kernel3d_c.KernelBuildError(f'unexpected {exc!r}'))
            return
        self._variants[key] = kernel3d_c.wrap(cfn, key[0], lambda: self._python_variant(key))

    def _python_variant(self, key):
        fn = self._python.get(key)
        if fn is not None:
            return fn
        sp = self._spec
        ckey = (sp.key, key, INLINE)
        code = _code_cache.get(ckey)
        if code is None:
            text = self._texts(key)[0]
            fname = (f'<glider_dynamics.kernel3d {sp.name} {key[0]} axes={key[1]} '
                     f'forced={key[2]} pumping={key[3]} #{len(_code_cache)}>')
            linecache.cache[fname] = (len(text), None, text.splitlines(True), fname)
            code = compile(text, fname, 'exec')
            if len(_code_cache) >= 512:
                _code_cache.clear()
            _code_cache[ckey] = code
        env = {'sqrt': math.sqrt, 'atan2': math.atan2, 'hypot': math.hypot,
               'ballast': self._ballast,
               'inverse': _inverse,
               'law': sp.law, 'cur': sp.cur_fn, 'hull': sp.hull}
        exec(code, env)
        fn = env['kernel']
        self._python[key] = fn
        return fn


#: The backends of :class:`Kernel` (:func:`select_backend`).
BACKENDS = ('auto', 'c', 'python')
#: Steps (RK4 steps, or right-hand side calls) a variant runs as Python under ``'auto'``
#: before its C library is built: about 0.2 s of the Python kernel, against a compilation
#: of 0.5-1.5 s of CPU that the C kernel pays back after some 20,000 steps.
COMPILE_AFTER = 5000
_log = logging.getLogger(__name__)
_warned = []


def select_backend(backend: Optional[str] = None) -> str:
    """The kernel backend (:data:`BACKENDS`): ``backend`` if given, else ``$GLIDER_KERNEL``,
    else ``'auto'``.

    Raises
    ------
    ValueError
        ``backend`` is not one of :data:`BACKENDS` (a bad ``$GLIDER_KERNEL`` is logged and
        ``'auto'`` used).
    """
    if backend is not None:
        if backend not in BACKENDS:
            raise ValueError(f'kernel must be one of {BACKENDS} (got {backend!r})')
        return backend
    env = os.environ.get('GLIDER_KERNEL', '').strip().lower()
    if env in BACKENDS:
        return env
    if env and ('env', env) not in _warned:
        _warned.append(('env', env))
        _log.warning('GLIDER_KERNEL=%r is not one of %s: using %r', env, BACKENDS, 'auto')
    return 'auto'


def _warn_fallback(exc):
    """Log once per process that the C kernel could not be built."""
    if 'fallback' not in _warned:
        _warned.append('fallback')
        _log.warning('glider_dynamics: the C kernel cannot be built (%s); using the Python '
                     'kernel', exc)


def _ballast_cache(sp):
    """``ballast(mb)`` of the model, keeping the values of the last ballast seen."""
    text = ballast_function(sp)
    env = {'inverse': _inverse}
    exec(compile(text, f'<glider_dynamics.kernel3d {sp.name} ballast>', 'exec'), env)
    compute = env['ballast']
    last = [None, None]

    def ballast(mb):
        if mb != last[0]:
            last[1] = compute(mb)
            last[0] = mb
        return last[1]
    return ballast


_IDENT = re.compile(r'(?<![\w.])[A-Za-z_]\w*')
_ASSIGN = re.compile(r'^(\s*)([A-Za-z_]\w*) = (.*)$')


def _inline_once(lines):
    """Inline the temporaries that are read once, in the same block of the same stage (a
    section starting at a ``# -- stage`` marker; the set-up, the RK4 sum and the loop are left
    alone): ``t = a * b`` and ``c = t + d`` become ``c = (a * b) + d``, the same operations in
    the same order without the store and load of ``t``. Within a stage every temporary is
    assigned once, so the operands of ``t`` are unchanged at its use."""
    lines = list(lines)
    n = len(lines)
    starts = [i for i, t in enumerate(lines)
              if t.strip().startswith('# -- stage') or t.strip().startswith('# -- dr_p/dt')]
    ends = [i for i, t in enumerate(lines) if t.strip().startswith('# -- the RK4 sum')
            or t.strip().startswith('return [')]
    region = [None] * n
    for s in starts:
        end = min(i for i in starts + ends if i > s)
        end = end + 1 if lines[end].strip().startswith('return') else end
        for i in range(s, end):
            region[i] = s
    assigns, reads = {}, {}
    parsed = []
    for i, text in enumerate(lines):
        m = _ASSIGN.match(text)
        first = m.start(3) if m else 0
        if m:
            assigns.setdefault(m.group(2), []).append(i)
        for k in _IDENT.finditer(text):
            if k.start() >= first:
                reads.setdefault(k.group(), []).append(i)
        parsed.append(m)
    keep = [True] * n
    for i in range(n):
        m = parsed[i]
        if m is None or region[i] is None:
            continue
        indent, name, _ = m.groups()
        mine = [j for j in assigns[name] if region[j] == region[i]]
        if len(mine) != 1:
            continue
        expr = _ASSIGN.match(lines[i]).group(3)
        if ' = ' in expr or any(expr[k.end():].lstrip().startswith('(')
                                for k in _IDENT.finditer(expr)):
            continue                     # a chained assignment, or a call: keep it
        later = [j for j in assigns[name] if j > i]
        stop = later[0] if later else n - 1
        uses = [j for j in reads.get(name, ()) if i < j <= stop]
        if len(uses) != 1:
            continue
        j = uses[0]
        if region[j] != region[i] or not lines[j].startswith(indent) \
                or lines[j][len(indent)] == ' ':
            continue                     # another block (the water forces' branch)
        mj = _ASSIGN.match(lines[j])
        first = mj.start(3) if mj else 0
        k = next(k for k in _IDENT.finditer(lines[j]) if k.group() == name and
                 k.start() >= first)
        lines[j] = lines[j][:k.start()] + f'({expr})' + lines[j][k.end():]
        keep[i] = False
    return [t for t, k in zip(lines, keep) if k]


def _source(sp, key):
    kind, axes, forced, pumping = key
    servo = any(axes)
    law_z = sp.law is not None
    cur_z = sp.cur_fn is not None
    needs_z = law_z or cur_z or sp.hull is not None
    w = _Writer()
    bal = sp.ballast_names()
    args = 's, u1, u2, u3, u4, dl, servo' if kind == 'rhs' else \
        's, u1, u2, u3, u4, dl, h, n, servo'
    w.depth = 0
    w.line(f'def kernel({args}):')
    w.depth = 1
    w.line('sqrt_, atan2_, hypot_ = sqrt, atan2, hypot')
    w.line('(x, y, z, q0, q1, q2, q3, w1, w2, w3, v1, v2, v3, r1, r2, r3, p1, p2, p3, mb) = s')
    bal_line = f'({", ".join(bal)},) = ballast'
    for name in bal:
        w.bind(name, name)
    # K^-1 entries that are structurally zero, and the servo's
    for i in range(6):
        for j in range(6):
            if (i, j) not in sp.kinv:
                w.zero(f'k{i}{j}')
    if sp.rudder:
        w.line(f'sfd = {_lit(sp.K_SFd)} * dl')
        w.line(f'myd = {_lit(sp.K_MYd)} * dl')
    if servo:
        w.line('(t1, t2, t3), kp, kd, _ = servo')
        for i in range(3):
            if axes[i]:
                w.line(f'kpt{i + 1} = kp * t{i + 1}')
                w.bind(f'kpt{i + 1}', f'kpt{i + 1}')
        w.bind('kp', 'kp')
        w.bind('kd', 'kd')

    if kind == 'rhs':
        w.line(bal_line + '(mb)')
        inp = {n: n for n in _INPUTS}
        inp['mb'] = 'mb'
        _core(w, sp, inp, lambda n: 'o_' + n, axes, forced, law_z, cur_z)
        vals = []
        for n in _OUTPUTS:
            s = w.sym['d' + n]
            if s is None:
                vals.append('0.0')
                continue
            text = s[0] if s[1] > 0 else f'-{s[0]}'
            if n in _SCALE:
                text = f'{_lit(_SCALE[n])} * {s[0]}' if s[1] > 0 else \
                    f'{_lit(-_SCALE[n])} * {s[0]}'
            vals.append(text)
        w.line(f'return [{", ".join(vals)}, u4]')
        return '\n'.join(_inline_once(w.lines) if INLINE else w.lines) + '\n'

    w.line('hh = 0.5 * h')
    w.line('h6 = h / 6.0')
    w.line('hq = 0.25 * h')
    w.line('h12 = h / 12.0')
    if pumping:
        w.line('hhu4, hu4 = hh * u4, h * u4')
        w.line('dmb = h6 * (u4 + 2.0 * u4 + 2.0 * u4 + u4)')
    else:
        w.line(bal_line + '(mb)')
    w.line('for _ in range(n):')
    w.depth = 2
    stage_in = {n: n for n in _INPUTS}
    stage_in['mb'] = 'mb'
    outs = {}
    prefixes = ('a_', 'b_', 'c_', 'd_')
    for k, pre in enumerate(prefixes):
        w.line(f'# -- stage {k + 1}')
        if k > 0:
            prev = prefixes[k - 1]
            full = k == 3
            for n in _INPUTS:
                if n == 'z' and not needs_z:
                    continue
                d = outs[prev][n]
                if d is None:
                    stage_in[n] = n
                    continue
                var, sign = d
                if n in _SCALE:
                    coef = 'hh' if full else 'hq'
                else:
                    coef = 'h' if full else 'hh'
                stage_in[n] = f'{n}_'
                w.line(f'{n}_ = {n} {"+" if sign > 0 else "-"} {coef} * {var}')
            if pumping:
                stage_in['mb'] = 'mbh' if k < 3 else 'mbd'
                if k == 1:
                    w.line('mbh = mb + hhu4')
                elif k == 3:
                    w.line('mbd = mb + hu4')
        if pumping and k in (0, 1, 3):
            _ballast_code(w, sp, stage_in['mb'])
        _core(w, sp, dict(stage_in), lambda n, pre=pre: pre + n, axes, forced, law_z, cur_z)
        outs[pre] = {n: w.sym['d' + n] for n in _OUTPUTS}
    w.line('# -- the RK4 sum, normalisation')
    for n in _OUTPUTS:
        a = outs['a_'][n]
        if a is None:
            continue
        sign = a[1]
        coef = 'h12' if n in _SCALE else 'h6'
        va, vb, vc, vd = (outs[p][n][0] for p in prefixes)
        op = '+' if sign > 0 else '-'
        w.line(f'{n} = {n} {op} {coef} * ({va} + {vd} + 2.0 * ({vb} + {vc}))')
    if pumping:
        w.line('mb = mb + dmb')
    w.line('nq = 1.0 / sqrt_(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)')
    w.line('q0, q1, q2, q3 = q0 * nq, q1 * nq, q2 * nq, q3 * nq')
    w.depth = 1
    w.line('return [x, y, z, q0, q1, q2, q3, w1, w2, w3, v1, v2, v3, r1, r2, r3, p1, p2, p3, mb]')
    return '\n'.join(_inline_once(w.lines) if INLINE else w.lines) + '\n'


def make_kernel(model, backend: Optional[str] = None) -> Kernel:
    """The :class:`Kernel` of a :class:`~glider_dynamics.model3d.GliderModel3D` (``backend``:
    :func:`select_backend`)."""
    return Kernel(model, backend)
