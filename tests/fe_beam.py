"""An Euler-Bernoulli finite-element cantilever: the tests' independent check of the beam model.

Nothing here comes from flexarm: the stiffness is assembled from Hermite cubic elements with
Gauss quadrature of EI, the loads are consistent nodal loads, and the tip values are read off
the solved displacement vector. Coordinates: x from the clamp (x = 0, the thesis' l = L) to the
free end (x = L, l = 0); v is the sag (downward), theta = dv/dx, so a clockwise tip rotation is
positive, as in conventions.md.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_banded

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(6)
_MIN_PER_PIECE = 4       # elements between two breaks or probes (tiny elements ruin the conditioning)


def _hermite(xi, h):
    """Shape functions N and their second x-derivatives on [0, h], xi in [0, 1]."""
    N = np.array([1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3),
                  3 * xi**2 - 2 * xi**3, h * (-xi**2 + xi**3)])
    B = np.array([-6 + 12 * xi, h * (-4 + 6 * xi), 6 - 12 * xi, h * (-2 + 6 * xi)]) / h**2
    return N, B


def cantilever(length, EI, G, *, Ft=0.0, M0=0.0, c=0.0, breaks=(), elements=160, probes=()):
    """Tip sag and rotation of a cantilever under a tip force Ft, tip moment M0 (both sagging)
    and the distributed weight c*G(l); EI and G are functions of l (distance from the free end).

    `breaks` are l values where a profile jumps (nodes are put there); `probes` are l values
    where the curvature v'' is returned as well: from the element's end moment (k_e u_e - f_e),
    which is far more accurate than differentiating the cubic twice, divided by EI there.
    Returns (D, dth, curvatures).
    """
    cuts = sorted({0.0, float(length), *map(float, breaks), *map(float, probes)})
    xs = [length - v for v in cuts[::-1]]          # node positions from the clamp
    nodes = [0.0]
    for a, b in zip(xs[:-1], xs[1:]):
        n = max(_MIN_PER_PIECE, int(round(elements * (b - a) / length)))
        nodes.extend(np.linspace(a, b, n + 1)[1:])
    nodes = np.array(nodes)
    ndof = 2 * len(nodes)
    K = np.zeros((ndof, ndof))
    f = np.zeros(ndof)
    elems = []
    for e in range(len(nodes) - 1):
        a, h = nodes[e], nodes[e + 1] - nodes[e]
        xi = (_GAUSS_X + 1) / 2
        ke, fe = np.zeros((4, 4)), np.zeros(4)
        for x_i, w_i in zip(xi, _GAUSS_W / 2):
            N, B = _hermite(x_i, h)
            lpos = length - (a + x_i * h)
            ke += w_i * h * EI(lpos) * np.outer(B, B)
            fe += w_i * h * c * G(lpos) * N
        idx = slice(2 * e, 2 * e + 4)
        elems.append((ke, fe))
        K[idx, idx] += ke
        f[idx] += fe
    f[-2] += Ft
    f[-1] += M0
    free = slice(2, ndof)                           # v = theta = 0 at the clamp
    Kf = K[free, free]
    bw = 3                                          # half bandwidth of the Hermite stiffness
    ab = np.zeros((2 * bw + 1, Kf.shape[0]))
    for k in range(-bw, bw + 1):
        diag = np.diagonal(Kf, k)
        if k >= 0:
            ab[bw - k, k:] = diag
        else:
            ab[bw - k, :k] = diag
    u = np.zeros(ndof)
    u[free] = solve_banded((bw, bw), ab, f[free])
    curv = []
    for p in probes:
        e = int(np.argmin(np.abs(nodes - (length - p))))      # the probe is a node: element e starts there
        ke, fe = elems[e]
        r = ke @ u[2 * e:2 * e + 4] - fe
        curv.append(float(-r[1] / EI(p)))
    return float(u[-2]), float(u[-1]), curv
