"""
Estimate of the k smallest singular directions of J by subspace inverse iteration.

Each control cycle the solver factors A = J Jᵀ + Û D Ûᵀ + λ²I once (eq. 27 with one α per
estimated direction) and solves its k columns Û as extra right-hand sides, W = A⁻¹Û
(eq. 22-26 generalised from one vector to k). Two facts make this a sound iteration:

- The filter term Û D Ûᵀ lies in span Û, so W spans the same subspace as (J Jᵀ + λ²I)⁻¹Û:
  by the push-through identity (J Jᵀ + λ²I)⁻¹Û = W (I − D ÛᵀW)⁻¹, a right factor that does
  not change the span. The filter gains therefore never push the iteration off the smallest
  directions (with k = 1 they do change σ̂ by eq. 25, which is why eq. 25 subtracts α²).
- One step shrinks the angle to the k smallest left singular vectors by the factor
  (σ_k² + λ²)/(σ_(k+1)² + λ²), the gap between the subspace and the rest, not between its
  members: two values that cross inside the subspace cost nothing.

`ritz_update` re-orthonormalises W and takes the Rayleigh-Ritz step on J Jᵀ itself: the k×k
projected matrix Qᵀ J Jᵀ Q gives σ̂_i² directly (no subtraction of α² + λ² as in eq. 25, so
no cancellation when σ ≪ λ) and its eigenvectors separate and order the directions.
"""

import math

import numpy as np
from scipy.linalg.lapack import dsygv


def ritz_update(JJt: np.ndarray, W: np.ndarray):
    """
    Return (Û, σ̂): orthonormal Ritz vectors of J Jᵀ over span W and their σ, ascending.

    W is m×k with k ≥ 1, the inverse-iteration images A⁻¹Û of the previous estimate.
    Û (m×k) has orthonormal columns, column i the direction of σ̂_i; σ̂ ≥ 0.
    """
    k = W.shape[1]
    if k == 1:
        w = W[:, 0]
        u = w / math.sqrt(float(w @ w))
        return u[:, None], np.array([math.sqrt(max(float(u @ JJt @ u), 0.0))])
    if k == 2:
        two = _ritz2(JJt, W)
        if two is not None:
            return two
    return _ritz_general(JJt, W)


def _ritz2(JJt: np.ndarray, W: np.ndarray):
    """
    Return k = 2 in closed form: Gram-Schmidt in scalars, a 2×2 Jacobi rotation, one product.

    The same Rayleigh-Ritz step as `_ritz_general` at a third of its Python overhead; None
    when the two columns are (numerically) parallel, which the general path handles.
    """
    (g11, g12), (_, g22) = (W.T @ W).tolist()
    (h11, h12), (h21, h22) = (W.T @ (JJt @ W)).tolist()
    if not g11 > 0.0:
        return None
    n1 = math.sqrt(g11)
    r = g12 / n1
    n2_sq = g22 - r * r
    if not n2_sq > 1e-10 * g22:
        return None
    n2 = math.sqrt(n2_sq)
    # Q = W R⁻¹ with R⁻¹ = [[a, b], [0, d]]; the projected matrix is R⁻ᵀ (Wᵀ JJᵀ W) R⁻¹.
    a, b, d = 1.0 / n1, -r / (n1 * n2), 1.0 / n2
    h = 0.5 * (h12 + h21)
    p11 = a * a * h11
    p12 = a * (b * h11 + d * h)
    p22 = b * b * h11 + 2.0 * b * d * h + d * d * h22
    mean, rad = 0.5 * (p11 + p22), math.hypot(0.5 * (p11 - p22), p12)
    theta = 0.5 * math.atan2(2.0 * p12, p11 - p22)  # (cos, sin): the larger eigenvector
    c, s = math.cos(theta), math.sin(theta)
    T = np.array([[b * c - a * s, a * c + b * s], [d * c, d * s]])
    sig = np.array([math.sqrt(max(mean - rad, 0.0)), math.sqrt(max(mean + rad, 0.0))])
    return W @ T, sig


def _ritz_general(JJt: np.ndarray, W: np.ndarray):
    """Return any k: Cholesky-QR and Rayleigh-Ritz in one LAPACK call (dsygv), QR fallback."""
    # Columns scaled to unit length first: inverse iteration stretches them by up to
    # (σ_k² + d²)/(σ_1² + d²), and the Gram matrix would square that spread.
    Wn = W / np.sqrt(np.einsum('ij,ij->j', W, W))
    gram = Wn.T @ Wn
    proj = Wn.T @ (JJt @ Wn)
    # Generalised symmetric eigenproblem Wᵀ JJᵀ W y = μ WᵀW y: the Cholesky-QR of W and the
    # Rayleigh-Ritz step in one LAPACK call; Û = W y comes out orthonormal.
    mu, y, info = dsygv(proj, gram, itype=1, jobz='V', uplo='L')
    if info != 0:  # columns (numerically) dependent: fall back to Householder QR
        Q, _ = np.linalg.qr(Wn)
        mu, y = np.linalg.eigh(Q.T @ JJt @ Q)
        return Q @ y, np.sqrt(np.maximum(mu, 0.0))
    U = Wn @ y
    return U, np.sqrt(np.maximum(mu, 0.0))


def subspace_alignment(U_hat: np.ndarray, u_min: np.ndarray) -> float:
    """‖Ûᵀu_m‖: the part of the exact minimum singular vector inside the estimated span."""
    c = U_hat.T @ u_min
    return min(math.sqrt(float(c @ c)), 1.0)
