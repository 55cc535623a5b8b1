"""Linearization about a steady glide (48), controllability and observability (section III).

The paper's linear state is ``x = (z', theta, Omega2, v1, v3, rp1, rp3, Pp1, Pp3, mb)`` with
``z'`` the distance to the desired glide line (30)-(31). A and B are derived here from the
analytic Jacobian of the nonlinear model, not copied from the printed (49)-(50): the printed
B has the signs of the ``1/m1`` and ``1/m3`` entries reversed with respect to (23)-(24).
"""

import math

import numpy as np

from .exceptions import DimensionError
from .model import IX, STATE_NAMES_1DOF, GliderModel, GliderModel1DOF

#: The paper's linear state of section III-B.
PAPER_STATE_NAMES = ('zp', 'theta', 'omega2', 'v1', 'v3', 'rp1', 'rp3', 'pp1', 'pp3', 'mb')
#: The linear state of the one-degree-of-freedom moving mass (r_p3 fixed).
PAPER_STATE_NAMES_1DOF = ('zp', 'theta', 'omega2', 'v1', 'v3', 'rp1', 'pp1', 'mb')
_FULL_OF_PAPER = [IX[name] for name in PAPER_STATE_NAMES[1:]]


def _with_zprime(A_full, B_full, xi_d, index, keep):
    # z' = sin(xi_d) x + cos(xi_d) z (30); nothing depends on x or z, so drop those columns.
    row_zp = math.sin(xi_d) * A_full[index['x']] + math.cos(xi_d) * A_full[index['z']]
    brow_zp = math.sin(xi_d) * B_full[index['x']] + math.cos(xi_d) * B_full[index['z']]
    n = len(keep) + 1
    A = np.zeros((n, n))
    A[0, 1:] = row_zp[keep]
    A[1:, 1:] = A_full[np.ix_(keep, keep)]
    B = np.vstack([brow_zp, B_full[keep]])
    return A, B


def linearize(vehicle, eq):
    """The linearization (48) about a steady glide, in the paper's coordinates.

    Parameters
    ----------
    vehicle : Vehicle
    eq : GlideEquilibrium
        The glide path, with ``eq.xi`` the desired glide angle of (30).

    Returns
    -------
    A : numpy.ndarray, shape (10, 10)
    B : numpy.ndarray, shape (10, 3)
        For ``x = (z', theta, Omega2, v1, v3, rp1, rp3, Pp1, Pp3, mb)``, ``u = (u1, u3, u4)``.
    """
    A_full, B_full = GliderModel(vehicle).jacobian(eq.state(), np.zeros(3))
    return _with_zprime(A_full, B_full, eq.xi, IX, _FULL_OF_PAPER)


def linearize_1dof(vehicle, eq):
    """The linearization about a steady glide with r_p3 fixed at ``eq.rp3``.

    Returns
    -------
    A : numpy.ndarray, shape (8, 8)
    B : numpy.ndarray, shape (8, 2)
        For ``x = (z', theta, Omega2, v1, v3, rp1, Pp1, mb)``, ``u = (u1, u4)``.
    """
    model = GliderModel1DOF(vehicle, eq.rp3)
    A_red, B_red = model.jacobian(model.reduce(eq.state()), np.zeros(2))
    index = {name: k for k, name in enumerate(STATE_NAMES_1DOF)}
    keep = [index[name] for name in PAPER_STATE_NAMES_1DOF[1:]]
    return _with_zprime(A_red, B_red, eq.xi, index, keep)


def linearize_full(vehicle, eq):
    """The linearization about a steady glide in the full 11-entry state (x, z, ...)."""
    return GliderModel(vehicle).jacobian(eq.state(), np.zeros(3))


def paper_state(s, xi_d, origin=(0.0, 0.0)):
    """Map a full state to the paper's 10-entry linear coordinates.

    Parameters
    ----------
    s : array_like, shape (11,)
        Full state (x, z, theta, ...).
    xi_d : float
        Desired glide angle [rad]; the desired line passes through ``origin`` (x, z) [m].

    Returns
    -------
    numpy.ndarray, shape (10,)
        ``(z', theta, Omega2, v1, v3, rp1, rp3, Pp1, Pp3, mb)`` with z' from (30).
    """
    s = np.asarray(s, dtype=float)
    if s.shape[-1] != len(IX):
        raise DimensionError(f'state must have 11 entries, got shape {s.shape}')
    dx = s[..., IX['x']] - origin[0]
    dz = s[..., IX['z']] - origin[1]
    zp = math.sin(xi_d) * dx + math.cos(xi_d) * dz
    return np.concatenate([np.asarray(zp)[..., None], s[..., _FULL_OF_PAPER]], axis=-1)


def _check_pair(A, M, name):
    A = np.asarray(A, dtype=float)
    M = np.asarray(M, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise DimensionError(f'A must be square, got shape {A.shape}')
    if M.ndim != 2:
        raise DimensionError(f'{name} must be 2-D, got shape {M.shape}')
    return A, M


def ctrb(A, B):
    """Controllability matrix ``[B, AB, ..., A^(n-1) B]``."""
    A, B = _check_pair(A, B, 'B')
    if B.shape[0] != A.shape[0]:
        raise DimensionError(f'B must have {A.shape[0]} rows, got {B.shape[0]}')
    blocks = [B]
    for _ in range(A.shape[0] - 1):
        blocks.append(A @ blocks[-1])
    return np.hstack(blocks)


def obsv(A, C):
    """Observability matrix ``[C; CA; ...; C A^(n-1)]``."""
    A, C = _check_pair(A, C, 'C')
    return ctrb(A.T, C.T).T


def _scaled_rank(M, tol=1e-9):
    # Rows of a Krylov matrix span many decades; normalise each column before the SVD so
    # that the rank reflects the geometry of the subspaces, not the units of the states.
    norms = np.linalg.norm(M, axis=0)
    cols = M[:, norms > 0] / norms[norms > 0]
    if cols.size == 0:
        return 0
    sv = np.linalg.svd(cols, compute_uv=False)
    return int(np.sum(sv > tol * sv[0]))


def ctrb_rank(A, B):
    """Rank of the controllability matrix, with columns normalised before the SVD.

    Cross-checked by the tests against the PBH test (:func:`pbh_uncontrollable_modes`).
    """
    return _scaled_rank(ctrb(A, B))


def obsv_rank(A, C):
    """Rank of the observability matrix (the dual of :func:`ctrb_rank`)."""
    return _scaled_rank(ctrb(np.asarray(A, dtype=float).T, np.asarray(C, dtype=float).T))


def pbh_uncontrollable_modes(A, B, tol=1e-9):
    """Eigenvalues of A at which ``[A - lambda I, B]`` loses rank (Popov-Belevitch-Hautus)."""
    A, B = _check_pair(A, B, 'B')
    n = A.shape[0]
    out = []
    for lam in np.linalg.eigvals(A):
        M = np.hstack([A - lam * np.eye(n), B])
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[-1] <= tol * max(1.0, sv[0]):
            out.append(lam)
    return out


def output_matrix(names, state_names=PAPER_STATE_NAMES):
    """Selection matrix C that measures the named states.

    Parameters
    ----------
    names : sequence of str
        Measured states, e.g. ``('rp1', 'rp3', 'mb')``.
    state_names : sequence of str
        The state the matrix acts on.
    """
    C = np.zeros((len(names), len(state_names)))
    for row, name in enumerate(names):
        if name not in state_names:
            raise DimensionError(f'{name!r} is not a state of {state_names}')
        C[row, state_names.index(name)] = 1.0
    return C


def c2d(A, B, dt):
    """Zero-order-hold discretization of ``dx/dt = A x + B u`` for a period ``dt`` [s].

    Returns
    -------
    F : numpy.ndarray
        ``expm(A dt)``.
    G : numpy.ndarray
        ``int_0^dt expm(A s) ds B``.
    """
    A, B = _check_pair(A, B, 'B')
    if not dt > 0.0:
        raise ValueError(f'the period must be > 0 s (got {dt})')
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    import scipy.linalg     # here: the simulator and the monitor never discretize
    E = scipy.linalg.expm(block * dt)
    return E[:n, :n], E[:n, n:]
