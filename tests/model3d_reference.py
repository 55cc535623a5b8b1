"""The 3-D model's right-hand side and RK4 as they were before the speed work (issue 15's
speed line), kept as the test oracle of tests/test_dynamics_model3d_kernel.py: the fast kernel
of glider_dynamics.model3d must fly the same trajectories to the last bits (or 1e-12).

Copied verbatim from glider_dynamics/model3d.py at main b7e6a44 (``_make_kernel`` and its
helpers); only the names changed (``reference_kernel``), and the hydrostatics hook that main
added to its kernel later (the hull at the surface) is added in the same terms. Do not
optimise this file.
"""

import math

import numpy as np

from glider_dynamics.model3d import _skew


def _solve_axes(A, g, axes):
    """Solve ``A[S, S] x_S = g_S`` on the axes S (``x`` is 0 elsewhere): 3 x 3 by cofactors,
    smaller systems by elimination."""
    if axes[0] and axes[1] and axes[2]:
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
        i00 = a11 * a22 - a12 * a21
        i01 = a02 * a21 - a01 * a22
        i02 = a01 * a12 - a02 * a11
        i10 = a12 * a20 - a10 * a22
        i11 = a00 * a22 - a02 * a20
        i12 = a02 * a10 - a00 * a12
        i20 = a10 * a21 - a11 * a20
        i21 = a01 * a20 - a00 * a21
        i22 = a00 * a11 - a01 * a10
        det = a00 * i00 + a01 * i10 + a02 * i20
        g1, g2, g3 = g
        return ((i00 * g1 + i01 * g2 + i02 * g3) / det, (i10 * g1 + i11 * g2 + i12 * g3) / det,
                (i20 * g1 + i21 * g2 + i22 * g3) / det)
    idx = [i for i in range(3) if axes[i]]
    out = [0.0, 0.0, 0.0]
    if len(idx) == 1:
        i = idx[0]
        out[i] = g[i] / A[i][i]
    elif len(idx) == 2:
        i, j = idx
        det = A[i][i] * A[j][j] - A[i][j] * A[j][i]
        out[i] = (A[j][j] * g[i] - A[i][j] * g[j]) / det
        out[j] = (A[i][i] * g[j] - A[j][i] * g[i]) / det
    return tuple(out)


class _Kernel:
    __slots__ = ('rhs', 'rk4')

    def __init__(self, rhs, rk4):
        self.rhs = rhs
        self.rk4 = rk4


def reference_kernel(model):
    """Build the plain-float right-hand side and RK4 of one model (closures over constants)."""
    p, td = model.vehicle, model.three_d
    sqrt, atan2 = math.sqrt, math.atan2
    m_h, m_bar, g = p.m_h, p.m_bar, p.g
    mf1, mf2, mf3 = p.m_f1, td.m_f2, p.m_f3
    J1, J2, J3 = td.J1, p.J2, td.J3
    K_D0, K_D, K_L0, K_L, K_M0, K_M = p.K_D0, p.K_D, p.K_L0, p.K_L, p.K_M0, p.K_M
    K_b, K_MR, K_p, K_q, K_MY, K_r = td.K_beta, td.K_MR, td.K_p, td.K_q, td.K_MY, td.K_r
    rud = td.rudder
    K_SFd, K_MYd = (rud.K_SF_delta, rud.K_MY_delta) if rud is not None else (0.0, 0.0)
    exact = model.form == 'exact'
    hydro = model.hydrodynamics
    law = model.displaced_mass
    hull = getattr(model, 'hydrostatics', None)          # added with main's hook (below)
    m_const = p.m
    cur = model.current
    cur_fn = cur if callable(cur) else None
    c1, c2, c3 = (0.0, 0.0, 0.0) if cur_fn is not None else cur
    hx, hy, hz = (m_h * c for c in td.hull_cg)           # first moment of the hull mass
    general = td.has_hull_offset
    C = (np.array(td.D_f, dtype=float).T - p.m_h * _skew(td.hull_cg)).tolist()
    (C00, C01, C02), (C10, C11, C12), (C20, C21, C22) = C
    inv_mbar = 1.0 / m_bar
    iJ1, iJ2, iJ3 = 1.0 / J1, 1.0 / J2, 1.0 / J3

    def core(z, q0, q1, q2, q3, w1, w2, w3, v1, v2, v3, r1, r2, r3, p1, p2, p3, mb,
             u1, u2, u3, dl, servo):
        # Derivatives of every state but m_b (whose rate is u4); the last three are u_bar.
        # moving-mass velocity relative to the body, (14)
        rd1 = p1 * inv_mbar - v1 - (w2 * r3 - w3 * r2)
        rd2 = p2 * inv_mbar - v2 - (w3 * r1 - w1 * r3)
        rd3 = p3 * inv_mbar - v3 - (w1 * r2 - w2 * r1)
        if servo is not None:                    # the servo's axes: u_bar found below
            (t1, t2, t3), kp, kd, (a1, a2, a3) = servo
            if a1:
                u1 = 0.0
            if a2:
                u2 = 0.0
            if a3:
                u3 = 0.0
        # attitude
        q00, q11, q22, q33 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
        ni = 1.0 / (q00 + q11 + q22 + q33)
        n2 = 2.0 * ni
        q01, q02, q03 = q0 * q1, q0 * q2, q0 * q3
        q12, q13, q23 = q1 * q2, q1 * q3, q2 * q3
        R00 = (q00 + q11 - q22 - q33) * ni
        R01 = (q12 - q03) * n2
        R02 = (q13 + q02) * n2
        R10 = (q12 + q03) * n2
        R11 = (q00 - q11 + q22 - q33) * ni
        R12 = (q23 - q01) * n2
        z1 = (q13 - q02) * n2                            # zeta = R^T k, the third row
        z2 = (q23 + q01) * n2
        z3 = (q00 - q11 - q22 + q33) * ni
        if cur_fn is not None:
            c1, c2, c3 = cur_fn(z)
        else:
            c1, c2, c3 = cc
        xd = R00 * v1 + R01 * v2 + R02 * v3 + c1
        yd = R10 * v1 + R11 * v2 + R12 * v3 + c2
        zd = z1 * v1 + z2 * v2 + z3 * v3 + c3
        q0d = 0.5 * (-q1 * w1 - q2 * w2 - q3 * w3)
        q1d = 0.5 * (q0 * w1 + q2 * w3 - q3 * w2)
        q2d = 0.5 * (q0 * w2 + q3 * w1 - q1 * w3)
        q3d = 0.5 * (q0 * w3 + q1 * w2 - q2 * w1)
        # water forces and moments in the current frame, rotated to the body
        vxz2 = v1 * v1 + v3 * v3
        V2 = vxz2 + v2 * v2
        if vxz2 > 0.0 and hydro:
            vxz = sqrt(vxz2)
            V = sqrt(V2)
            alpha = atan2(v3, v1)
            beta = atan2(v2, vxz)
            ca, sa = v1 / vxz, v3 / vxz
            cb, sb = vxz / V, v2 / V
            D = (K_D0 + K_D * alpha * alpha) * V2
            SF = (K_b * beta + K_SFd * dl) * V2
            L = (K_L0 + K_L * alpha) * V2
            T1 = (K_MR * beta + K_p * w1) * V2
            T2 = (K_M0 + K_M * alpha + K_q * w2) * V2
            T3 = (K_MY * beta + K_r * w3 + K_MYd * dl) * V2
            cacb, casb, sacb, sasb = ca * cb, ca * sb, sa * cb, sa * sb
            Fh1 = -D * cacb - SF * casb + L * sa
            Fh2 = -D * sb + SF * cb
            Fh3 = -D * sacb - SF * sasb - L * ca
            Th1 = T1 * cacb - T2 * casb - T3 * sa
            Th2 = T1 * sb + T2 * cb
            Th3 = T1 * sacb - T2 * sasb + T3 * ca
        else:
            Fh1 = Fh2 = Fh3 = Th1 = Th2 = Th3 = 0.0
        ms = m_h + mb
        m1, m2, m3 = ms + mf1, ms + mf2, ms + mf3
        if hull is not None:
            # The hull at the surface (GliderModel3D's hydrostatics hook, added on main after
            # b7e6a44: these lines and the moment below are its kernel's, in this style).
            m_disp, b1, b2, b3 = hull(z, z1, z2, z3)
            m0 = ms + m_bar - m_disp
        else:
            m0 = ms + m_bar - (m_const if law is None else law(z))
        # momenta of the vehicle-fluid system: P = M v + C Omega + P_p, Pi = C' v + J Omega
        # + r_p x P_p
        if general:
            Pv1 = m1 * v1 + C00 * w1 + C01 * w2 + C02 * w3
            Pv2 = m2 * v2 + C10 * w1 + C11 * w2 + C12 * w3
            Pv3 = m3 * v3 + C20 * w1 + C21 * w2 + C22 * w3
            Pi1 = C00 * v1 + C10 * v2 + C20 * v3 + J1 * w1 + (r2 * p3 - r3 * p2)
            Pi2 = C01 * v1 + C11 * v2 + C21 * v3 + J2 * w2 + (r3 * p1 - r1 * p3)
            Pi3 = C02 * v1 + C12 * v2 + C22 * v3 + J3 * w3 + (r1 * p2 - r2 * p1)
        else:
            Pv1, Pv2, Pv3 = m1 * v1, m2 * v2, m3 * v3
            Pi1 = J1 * w1 + (r2 * p3 - r3 * p2)
            Pi2 = J2 * w2 + (r3 * p1 - r1 * p3)
            Pi3 = J3 * w3 + (r1 * p2 - r2 * p1)
        P1, P2, P3 = Pv1 + p1, Pv2 + p2, Pv3 + p3
        m0g = m0 * g
        F1 = (P2 * w3 - P3 * w2) + m0g * z1 + Fh1 - u1
        F2 = (P3 * w1 - P1 * w3) + m0g * z2 + Fh2 - u2
        F3 = (P1 * w2 - P2 * w1) + m0g * z3 + Fh3 - u3
        gc1 = g * (m_bar * r1 + hx)
        gc2 = g * (m_bar * r2 + hy)
        gc3 = g * (m_bar * r3 + hz)
        if exact:
            Q1, Q2, Q3 = P1, P2, P3
        else:
            Q1, Q2, Q3 = Pv1, Pv2, Pv3
        T1b = ((Pi2 * w3 - Pi3 * w2) + (Q2 * v3 - Q3 * v2) + (gc2 * z3 - gc3 * z2) + Th1
               - (r2 * u3 - r3 * u2))
        T2b = ((Pi3 * w1 - Pi1 * w3) + (Q3 * v1 - Q1 * v3) + (gc3 * z1 - gc1 * z3) + Th2
               - (r3 * u1 - r1 * u3))
        T3b = ((Pi1 * w2 - Pi2 * w1) + (Q1 * v2 - Q2 * v1) + (gc1 * z2 - gc2 * z1) + Th3
               - (r1 * u2 - r2 * u1))
        if hull is not None:                     # the buoyancy's moment, -g h x zeta
            T1b -= g * (b2 * z3 - b3 * z2)
            T2b -= g * (b3 * z1 - b1 * z3)
            T3b -= g * (b1 * z2 - b2 * z1)
        if exact:
            T1b -= rd2 * p3 - rd3 * p2
            T2b -= rd3 * p1 - rd1 * p3
            T3b -= rd1 * p2 - rd2 * p1
        if general:
            v1d, v2d, v3d, w1d, w2d, w3d = solve(F1, F2, F3, T1b, T2b, T3b, m1, m2, m3)
        else:
            v1d, v2d, v3d = F1 / m1, F2 / m2, F3 / m3
            w1d, w2d, w3d = T1b / J1, T2b / J2, T3b / J3
        if servo is not None:
            # Relative acceleration of the mass without the servo's force, and its response
            # to that force: d2r_p/dt2 = e + A_c u_S, A_c = I/m_bar + Y K^-1 Y',
            # Y (a, b) = a - r_p x b.
            e1 = u1 * inv_mbar - v1d - (w2d * r3 - w3d * r2) - (w2 * rd3 - w3 * rd2)
            e2 = u2 * inv_mbar - v2d - (w3d * r1 - w1d * r3) - (w3 * rd1 - w1 * rd3)
            e3 = u3 * inv_mbar - v3d - (w1d * r2 - w2d * r1) - (w1 * rd2 - w2 * rd1)
            g1 = -kp * (r1 - t1) - kd * rd1 - e1
            g2 = -kp * (r2 - t2) - kd * rd2 - e2
            g3 = -kp * (r3 - t3) - kd * rd3 - e3
            if general:
                (A00, A01, A02), (_, A11, A12), (_, _, A22) = response(r1, r2, r3, m1, m2, m3)
                A00, A11, A22 = A00 + inv_mbar, A11 + inv_mbar, A22 + inv_mbar
            else:
                # A_c = I/m_bar + M^-1 + hat(r) J^-1 hat(r)': symmetric
                r11, r22, r33 = r1 * r1, r2 * r2, r3 * r3
                A00 = inv_mbar + 1.0 / m1 + iJ2 * r33 + iJ3 * r22
                A11 = inv_mbar + 1.0 / m2 + iJ1 * r33 + iJ3 * r11
                A22 = inv_mbar + 1.0 / m3 + iJ1 * r22 + iJ2 * r11
                A01, A02, A12 = -iJ3 * r1 * r2, -iJ2 * r1 * r3, -iJ1 * r2 * r3
            if a1 and a2 and a3:
                i00 = A11 * A22 - A12 * A12
                i01 = A02 * A12 - A01 * A22
                i02 = A01 * A12 - A02 * A11
                i11 = A00 * A22 - A02 * A02
                i12 = A01 * A02 - A00 * A12
                i22 = A00 * A11 - A01 * A01
                di = 1.0 / (A00 * i00 + A01 * i01 + A02 * i02)
                s1 = (i00 * g1 + i01 * g2 + i02 * g3) * di
                s2 = (i01 * g1 + i11 * g2 + i12 * g3) * di
                s3 = (i02 * g1 + i12 * g2 + i22 * g3) * di
            else:
                s1, s2, s3 = _solve_axes([[A00, A01, A02], [A01, A11, A12], [A02, A12, A22]],
                                         (g1, g2, g3), (a1, a2, a3))
            u1, u2, u3 = u1 + s1, u2 + s2, u3 + s3
            if general:
                d1, d2, d3, d4, d5, d6 = solve(s1, s2, s3, r2 * s3 - r3 * s2, r3 * s1 - r1 * s3,
                                               r1 * s2 - r2 * s1, m1, m2, m3)
                v1d -= d1
                v2d -= d2
                v3d -= d3
                w1d -= d4
                w2d -= d5
                w3d -= d6
            else:
                v1d -= s1 / m1
                v2d -= s2 / m2
                v3d -= s3 / m3
                w1d -= (r2 * s3 - r3 * s2) * iJ1
                w2d -= (r3 * s1 - r1 * s3) * iJ2
                w3d -= (r1 * s2 - r2 * s1) * iJ3
        return (xd, yd, zd, q0d, q1d, q2d, q3d, w1d, w2d, w3d, v1d, v2d, v3d,
                rd1, rd2, rd3, u1, u2, u3)

    cc = (c1, c2, c3)

    cache = [None, None]

    def inverse(m1, m2, m3):
        # K^-1 for K = [[M, C], [C', J]], from the Schur complement S = J - C' M^-1 C; kept
        # for the last ballast (M changes only with m_b).
        if cache[0] == m1:
            return cache[1]
        Kinv = np.linalg.inv(np.block([[np.diag([m1, m2, m3]), np.array(C)],
                                       [np.array(C).T, np.diag([J1, J2, J3])]]))
        flat = tuple(float(x) for x in Kinv.ravel())
        cache[0], cache[1] = m1, flat
        return flat

    def solve(F1, F2, F3, T1, T2, T3, m1, m2, m3):
        (k00, k01, k02, k03, k04, k05, k10, k11, k12, k13, k14, k15,
         k20, k21, k22, k23, k24, k25, k30, k31, k32, k33, k34, k35,
         k40, k41, k42, k43, k44, k45, k50, k51, k52, k53, k54, k55) = inverse(m1, m2, m3)
        return (k00 * F1 + k01 * F2 + k02 * F3 + k03 * T1 + k04 * T2 + k05 * T3,
                k10 * F1 + k11 * F2 + k12 * F3 + k13 * T1 + k14 * T2 + k15 * T3,
                k20 * F1 + k21 * F2 + k22 * F3 + k23 * T1 + k24 * T2 + k25 * T3,
                k30 * F1 + k31 * F2 + k32 * F3 + k33 * T1 + k34 * T2 + k35 * T3,
                k40 * F1 + k41 * F2 + k42 * F3 + k43 * T1 + k44 * T2 + k45 * T3,
                k50 * F1 + k51 * F2 + k52 * F3 + k53 * T1 + k54 * T2 + k55 * T3)

    def response(r1, r2, r3, m1, m2, m3):
        # A_c - I/m_bar = Y K^-1 Y' with Y = [I, -hat(r_p)]: for K^-1 = [[A, B], [B', C]]
        # that is A + G + G' - hat(r) C hat(r), G = B hat(r).
        (a00, a01, a02, b00, b01, b02, _, a11, a12, b10, b11, b12,
         _, _, a22, b20, b21, b22, _, _, _, c00, c01, c02,
         _, _, _, _, c11, c12, _, _, _, _, _, c22) = inverse(m1, m2, m3)
        g00, g01, g02 = b01 * r3 - b02 * r2, b02 * r1 - b00 * r3, b00 * r2 - b01 * r1
        g10, g11, g12 = b11 * r3 - b12 * r2, b12 * r1 - b10 * r3, b10 * r2 - b11 * r1
        g20, g21, g22 = b21 * r3 - b22 * r2, b22 * r1 - b20 * r3, b20 * r2 - b21 * r1
        e01, e02 = c02 * r1 - c00 * r3, c00 * r2 - c01 * r1
        e10, e11, e12 = c11 * r3 - c12 * r2, c12 * r1 - c01 * r3, c01 * r2 - c11 * r1
        e20, e21, e22 = c12 * r3 - c22 * r2, c22 * r1 - c02 * r3, c02 * r2 - c12 * r1
        h00, h01, h02 = r2 * e20 - r3 * e10, r2 * e21 - r3 * e11, r2 * e22 - r3 * e12
        h11, h12 = r3 * e01 - r1 * e21, r3 * e02 - r1 * e22
        h22 = r1 * e12 - r2 * e02
        y01 = a01 + g01 + g10 - h01
        y02 = a02 + g02 + g20 - h02
        y12 = a12 + g12 + g21 - h12
        return ((a00 + 2.0 * g00 - h00, y01, y02), (y01, a11 + 2.0 * g11 - h11, y12),
                (y02, y12, a22 + 2.0 * g22 - h22))

    def rhs(s, u1, u2, u3, u4, dl, servo=None):
        d = core(*s[2:], u1, u2, u3, dl, servo)
        return list(d) + [u4]

    def rk4(s, u1, u2, u3, u4, dl, h, n, servo=None):
        (x, y, z, q0, q1, q2, q3, w1, w2, w3, v1, v2, v3, r1, r2, r3, p1, p2, p3, mb) = s
        hh = 0.5 * h
        h6 = h / 6.0
        f = core
        for _ in range(n):
            (ax, ay, az, aq0, aq1, aq2, aq3, aw1, aw2, aw3, av1, av2, av3, ar1, ar2, ar3,
             ap1, ap2, ap3) = f(z, q0, q1, q2, q3, w1, w2, w3, v1, v2, v3, r1, r2, r3,
                                p1, p2, p3, mb, u1, u2, u3, dl, servo)
            mbh = mb + hh * u4
            (bx, by, bz, bq0, bq1, bq2, bq3, bw1, bw2, bw3, bv1, bv2, bv3, br1, br2, br3,
             bp1, bp2, bp3) = f(z + hh * az, q0 + hh * aq0, q1 + hh * aq1, q2 + hh * aq2,
                                q3 + hh * aq3, w1 + hh * aw1, w2 + hh * aw2, w3 + hh * aw3,
                                v1 + hh * av1, v2 + hh * av2, v3 + hh * av3, r1 + hh * ar1,
                                r2 + hh * ar2, r3 + hh * ar3, p1 + hh * ap1, p2 + hh * ap2,
                                p3 + hh * ap3, mbh, u1, u2, u3, dl, servo)
            (cx, cy, cz, cq0, cq1, cq2, cq3, cw1, cw2, cw3, cv1, cv2, cv3, cr1, cr2, cr3,
             cp1, cp2, cp3) = f(z + hh * bz, q0 + hh * bq0, q1 + hh * bq1, q2 + hh * bq2,
                                q3 + hh * bq3, w1 + hh * bw1, w2 + hh * bw2, w3 + hh * bw3,
                                v1 + hh * bv1, v2 + hh * bv2, v3 + hh * bv3, r1 + hh * br1,
                                r2 + hh * br2, r3 + hh * br3, p1 + hh * bp1, p2 + hh * bp2,
                                p3 + hh * bp3, mbh, u1, u2, u3, dl, servo)
            (dx, dy, dz, dq0, dq1, dq2, dq3, dw1, dw2, dw3, dv1, dv2, dv3, dr1, dr2, dr3,
             dp1, dp2, dp3) = f(z + h * cz, q0 + h * cq0, q1 + h * cq1, q2 + h * cq2,
                                q3 + h * cq3, w1 + h * cw1, w2 + h * cw2, w3 + h * cw3,
                                v1 + h * cv1, v2 + h * cv2, v3 + h * cv3, r1 + h * cr1,
                                r2 + h * cr2, r3 + h * cr3, p1 + h * cp1, p2 + h * cp2,
                                p3 + h * cp3, mb + h * u4, u1, u2, u3, dl, servo)
            x = x + h6 * (ax + 2.0 * bx + 2.0 * cx + dx)
            y = y + h6 * (ay + 2.0 * by + 2.0 * cy + dy)
            z = z + h6 * (az + 2.0 * bz + 2.0 * cz + dz)
            q0 = q0 + h6 * (aq0 + 2.0 * bq0 + 2.0 * cq0 + dq0)
            q1 = q1 + h6 * (aq1 + 2.0 * bq1 + 2.0 * cq1 + dq1)
            q2 = q2 + h6 * (aq2 + 2.0 * bq2 + 2.0 * cq2 + dq2)
            q3 = q3 + h6 * (aq3 + 2.0 * bq3 + 2.0 * cq3 + dq3)
            w1 = w1 + h6 * (aw1 + 2.0 * bw1 + 2.0 * cw1 + dw1)
            w2 = w2 + h6 * (aw2 + 2.0 * bw2 + 2.0 * cw2 + dw2)
            w3 = w3 + h6 * (aw3 + 2.0 * bw3 + 2.0 * cw3 + dw3)
            v1 = v1 + h6 * (av1 + 2.0 * bv1 + 2.0 * cv1 + dv1)
            v2 = v2 + h6 * (av2 + 2.0 * bv2 + 2.0 * cv2 + dv2)
            v3 = v3 + h6 * (av3 + 2.0 * bv3 + 2.0 * cv3 + dv3)
            r1 = r1 + h6 * (ar1 + 2.0 * br1 + 2.0 * cr1 + dr1)
            r2 = r2 + h6 * (ar2 + 2.0 * br2 + 2.0 * cr2 + dr2)
            r3 = r3 + h6 * (ar3 + 2.0 * br3 + 2.0 * cr3 + dr3)
            p1 = p1 + h6 * (ap1 + 2.0 * bp1 + 2.0 * cp1 + dp1)
            p2 = p2 + h6 * (ap2 + 2.0 * bp2 + 2.0 * cp2 + dp2)
            p3 = p3 + h6 * (ap3 + 2.0 * bp3 + 2.0 * cp3 + dp3)
            mb = mb + h6 * (u4 + 2.0 * u4 + 2.0 * u4 + u4)
            nq = 1.0 / sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
            q0, q1, q2, q3 = q0 * nq, q1 * nq, q2 * nq, q3 * nq
        return [x, y, z, q0, q1, q2, q3, w1, w2, w3, v1, v2, v3, r1, r2, r3, p1, p2, p3, mb]

    return _Kernel(rhs, rk4)
