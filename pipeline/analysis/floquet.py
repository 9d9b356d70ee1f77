"""Floquet multipliers of a periodic orbit from its Poincare return map, by finite differences.

The method is generic (it knows nothing of walkers) so that it can be tested on systems whose
multipliers are known in closed form (`tests/test_cycle.py`):

- the return map F takes a batch of section states (K, n) to their next crossing of the
  section, (K, n): every perturbed state is integrated in one batched call;
- the section {g(z) = 0} removes one dimension: perturbations are taken in its tangent
  space (an orthonormal basis of the null space of the gradient of g), and the Poincare map's
  Jacobian is that (n-1) x (n-1) matrix. Without a section (a stroboscopic map of a
  periodically forced system) it is n x n;
- the Jacobian is a least-squares fit to central differences along random directions of one
  length `h` (in scaled coordinates) rather than one difference per axis. A hybrid system
  integrated at a fixed step (contact events land on the step grid) has a return map that
  jumps by O(dt) as an event moves from one step to the next; one difference per axis of a
  small `h` reads those jumps as huge slopes. Many random directions of a moderate `h`
  average them out, and resampling the directions (bootstrap) gives the interval that says
  how well they did.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


def crossing(g: np.ndarray, start: int = 0, stop: int | None = None) -> tuple[int, float] | None:
    """The last downward crossing of zero by samples `g` in [start, stop): (i, a) with the
    crossing at sample i + a, a in [0, 1) by linear interpolation; None if there is none."""
    g = np.asarray(g[start:stop], dtype=float)
    hit = np.flatnonzero((g[:-1] >= 0.0) & (g[1:] < 0.0))
    if not len(hit):
        return None
    i = int(hit[-1])
    return start + i, float(g[i] / (g[i] - g[i + 1]))


def tangent_basis(grad: np.ndarray | None, n: int) -> np.ndarray:
    """(n, n-1) orthonormal basis of the plane normal to `grad`; (n, n) identity if None."""
    if grad is None:
        return np.eye(n)
    g = np.asarray(grad, dtype=float).reshape(1, n)
    _, _, vt = np.linalg.svd(g)
    return vt[1:].T


@dataclass(frozen=True)
class Multipliers:
    """The Poincare map's Jacobian (scaled coordinates) and its eigenvalues."""

    jacobian: np.ndarray  # (m, m), in the tangent basis of the section
    multipliers: np.ndarray  # (m,) complex, sorted by |mu|, largest first
    max_abs: float  # largest |mu|
    max_abs_ci: tuple[float, float]  # bootstrap interval of max |mu| over the directions
    h: float  # perturbation length, scaled coordinates
    n_pairs: int  # +/- direction pairs fitted


def sorted_eigenvalues(a: np.ndarray) -> np.ndarray:
    """Eigenvalues of `a`, largest modulus first (conjugate pairs together)."""
    mu = np.linalg.eigvals(a)
    return mu[np.lexsort((-mu.imag, -np.round(np.abs(mu), 12)))]


def fit_multipliers(
    F: Callable[[np.ndarray], np.ndarray],
    z0: np.ndarray,
    scale: np.ndarray,
    *,
    grad: np.ndarray | None = None,
    h: float = 1e-2,
    n_pairs: int | None = None,
    seed: int = 0,
    n_boot: int = 400,
    level: float = 0.95,
) -> Multipliers:
    """Floquet multipliers at the fixed point `z0` (n,) of the return map `F`.

    `scale` (n,): the unit of each coordinate (its range over the orbit); perturbations and
    the Jacobian live in z / scale. `grad` (n,): the gradient of the section function g in
    the original coordinates, or None for a map without a section. `h`: the length of each
    perturbation in scaled coordinates; `n_pairs`: random +/- pairs (default 3 per
    dimension); `seed` fixes the directions.
    """
    z0 = np.asarray(z0, dtype=float)
    scale = np.asarray(scale, dtype=float)
    n = len(z0)
    b = tangent_basis(None if grad is None else np.asarray(grad) * scale, n)
    m = b.shape[1]
    k = n_pairs or 3 * m
    rng = np.random.default_rng(seed)
    xi = rng.standard_normal((m, k))
    xi /= np.linalg.norm(xi, axis=0)  # unit directions in the tangent plane
    dz = (b @ xi) * h * scale[:, None]  # (n, k) in original units
    out = F(np.concatenate([z0 + dz.T, z0 - dz.T]))
    dy = ((out[:k] - out[k:]) / scale) @ b  # (k, m): tangent components of F(+) - F(-)
    dy = dy.T / (2.0 * h)  # (m, k)

    def fit(cols: np.ndarray) -> np.ndarray:
        return dy[:, cols] @ np.linalg.pinv(xi[:, cols])

    jac = fit(np.arange(k))
    mu = sorted_eigenvalues(jac)
    boot = np.array(
        [np.abs(sorted_eigenvalues(fit(rng.integers(0, k, k)))[0]) for _ in range(n_boot)]
    )
    lo, hi = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2]) if n_boot else (np.nan,) * 2
    return Multipliers(jac, mu, float(np.abs(mu[0])), (float(lo), float(hi)), h, k)
