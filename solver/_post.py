"""Compiled post-processing: the sampled link fields of a result in spec units."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._kernel import _shear

__all__ = ["FIELDS", "sample_fields"]

FIELDS = ("u", "x", "y", "psi", "theta", "M", "N", "V")
"""Rows of :func:`sample_fields`' output, the :class:`~solver._result.LinkSamples` lists."""


@njit(cache=True, nogil=True)
def sample_fields(u, sigma, m, x, y, link_of, offsets, hs, vs, shear, strain, psi_known, inverse, start_xy, ell,
                  to_length, to_force, to_moment):  # pragma: no cover - compiled
    """Fields along all links (flat, link ``k`` owns ``[offsets[k], offsets[k+1])``).

    Parameters
    ----------
    u, sigma, m, x, y : ndarray, shape (N,)
        Sampled states (scaled units, see :class:`solver._shooting.Samples`).
    link_of : ndarray of int, shape (N,)
    offsets : ndarray of int, shape (l + 1,)
    hs, vs : ndarray, shape (N,)
        Internal force ``(h, v)`` at every sample (constant along a link without line loads).
    shear : ndarray, shape (l,)
        Scaled ``kappa G A`` of links running the thesis' shear model, else 0.
    strain : ndarray, shape (l, 2)
        Simo-Reissner compliances ``(1/EA, 1/(kappa G A))`` (zeros: none).
    psi_known : ndarray, shape (N,)
        Inverse analyses: the given deformed angle (unused otherwise).
    inverse : bool
    start_xy : ndarray, shape (l, 2)
        Inverse analyses: the (given) start joint of every link.
    ell : ndarray, shape (l,)
    to_length, to_force, to_moment : float
        Factors from scaled to spec units.

    Returns
    -------
    out : ndarray, shape (8, N)
        Rows :data:`FIELDS`: ``u``, position ``x, y``, section angle ``psi``, tangent angle
        ``theta`` (of the centre line), moment ``M``, axial force ``N = h cos a + v sin a`` and
        shear force ``V = v cos a - h sin a``, ``a = theta`` under the thesis' shear model, ``a = psi``
        (the section) otherwise.
    max_abs_M : ndarray, shape (l,)
    """
    n = u.shape[0]
    nl = offsets.shape[0] - 1
    out = np.empty((8, n))
    max_m = np.zeros(nl)
    for i in range(n):
        k = link_of[i]
        h = hs[i]
        v = vs[i]
        p = psi_known[i] if inverse else sigma[i]
        th = p
        frame = p  # the angle N and V refer to: the tangent (thesis' shear model) or the section (Reissner)
        if shear[k] > 0.0:
            th = p + _shear(h, v, p, shear[k])[0]
            frame = th
        cp, sp = math.cos(frame), math.sin(frame)
        if strain[k, 0] > 0.0 or strain[k, 1] > 0.0:
            # Simo-Reissner: the centre line's tangent r' ~ (1 + N / EA) t(psi) + V / GA n(psi)
            th = p + math.atan2(strain[k, 1] * (v * cp - h * sp), 1.0 + strain[k, 0] * (h * cp + v * sp))
        c = cp
        s = sp
        out[0, i] = u[i]
        out[3, i] = p
        out[4, i] = th
        mi = m[i] * to_moment
        out[5, i] = mi
        if abs(mi) > max_m[k]:
            max_m[k] = abs(mi)
        out[6, i] = (h * c + v * s) * to_force
        out[7, i] = (v * c - h * s) * to_force
        out[1, i] = x[i] * to_length
        out[2, i] = y[i] * to_length
    if inverse:
        # the deformed shape from the given angle (trapezoidal rule), from the link's start joint
        for k in range(nl):
            a, b = offsets[k], offsets[k + 1]
            px, py = start_xy[k, 0], start_xy[k, 1]
            out[1, a] = px * to_length
            out[2, a] = py * to_length
            for i in range(a + 1, b):
                du = u[i] - u[i - 1]
                px += ell[k] * 0.5 * (math.cos(out[4, i]) + math.cos(out[4, i - 1])) * du
                py += ell[k] * 0.5 * (math.sin(out[4, i]) + math.sin(out[4, i - 1])) * du
                out[1, i] = px * to_length
                out[2, i] = py * to_length
    return out, max_m
