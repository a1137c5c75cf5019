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

The estimator pieces the solver composes keep their state in one `Estimate`. Per cycle,
`begin` starts it from an exact SVD when there is none yet, and `update`, after the
factorisation of A has solved [z, W] = A⁻¹[ẋ, Û], takes the new Û and σ̂ from W
(`RitzEstimator`: Rayleigh-Ritz, any k; `NormEstimator`: the paper's eq. 25 and 26 for k = 1,
or its Rayleigh-quotient variant) and σ_o of the complement from z_o, the part of z not due
to the estimated components s = Ûᵀẋ (eq. 32-34, `Estimate.update_sigma_o`).

The exact-SVD twin of these pieces, the reference of tests and benchmarks, lives in
`singular_filter.core.exact`.
"""

import math

import numpy as np
from scipy.linalg.lapack import dsygv

# Below this fraction of ‖ẋ‖ a component of the command is treated as absent: it keeps
# round-off in û ûᵀẋ from being read as a (tiny but singular) command component.
NEGLIGIBLE = 1e-12


def norm(v: np.ndarray) -> float:
    """
    Euclidean norm of a 1-D vector.

    np.linalg.norm costs ~1.5 µs of dispatch per call, and the ``@`` operator (a gufunc in
    numpy 2) about twice what the ``dot`` method costs on vectors this small; the hot path
    uses ``dot`` for that reason.
    """
    return math.sqrt(v.dot(v))


class Estimate:
    """
    What the solver carries from one cycle to the next (eq. 26: Û follows the arm).

    U: Û, m×k with orthonormal columns, smallest σ̂ first (None before the first step);
    sig: σ̂ (k,) ascending; sigma_o: σ_o of eq. 34, the gain of the complement of Û;
    v1, sigma1: power-iteration vector and value for σ₁ (the condition law only).
    """

    __slots__ = ('U', 'sig', 'sigma_o', 'v1', 'sigma1')

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        """Forget everything: the next step starts again from an exact SVD."""
        self.U = None
        self.sig = None
        self.sigma_o = math.inf
        self.v1 = None
        self.sigma1 = math.nan

    def init_from_svd(self, svd, xdot: np.ndarray, k: int) -> None:
        """Set Û, σ̂ to the exact k smallest singular pairs, σ₁ and σ_o from the same SVD."""
        U, s, _ = svd
        k = min(k, len(s))
        self.U = U[:, ::-1][:, :k].copy()
        self.sig = s[::-1][:k].astype(float)
        self.v1, self.sigma1 = U[:, 0].copy(), float(s[0])
        self.sigma_o = exact_sigma_o(svd, xdot, k)

    def update_sigma1(self, JJt: np.ndarray) -> None:
        """One power-iteration step per cycle for σ₁ = √λ_max(J Jᵀ) (the condition law)."""
        w = JJt @ self.v1
        size = norm(w)
        if size > 0.0:
            self.v1 = w / size
            self.sigma1 = math.sqrt(float(self.v1 @ JJt @ self.v1))

    def update_sigma_o(self, x_norm, xo_norm, zo, lam) -> None:
        """
        Eq. 33-34: σ_o² = ‖ẋ_o‖/‖z_o‖ − λ², floored at the largest σ̂.

        z_o = A⁻¹ẋ_o is the part of z due to the complement ẋ_o = ẋ − Û s of the command;
        along the complement A acts as J Jᵀ + λ²I, so ‖z_o‖ = ‖ẋ_o‖/(σ_o² + λ²) (eq. 33).
        σ_o lives in the complement of the estimated directions, so it is at least the
        largest σ̂; the floor also absorbs a negative σ_o² from the model of eq. 33. A zero
        command, or one with no complement, tells nothing about σ_o: the last value stays.
        """
        if x_norm == 0.0 or xo_norm <= NEGLIGIBLE * x_norm:
            return
        zo_norm = norm(zo)
        if zo_norm == 0.0:
            self.sigma_o = math.inf
            return
        sigma_o_sq = xo_norm / zo_norm - lam * lam
        self.sigma_o = max(math.sqrt(max(sigma_o_sq, 0.0)), float(self.sig[-1]))


def exact_sigma_o(svd, xdot, k=1) -> float:
    """σ_o of the exact SVD: ‖ẋ_o‖/‖J⁺ẋ_o‖ over all but the k smallest directions."""
    U, s, _ = svd
    if len(s) <= k:
        return math.inf
    comps = U[:, :-k].T @ xdot
    xo_norm = norm(comps)
    if xo_norm == 0.0:
        return math.inf
    if np.any(s[:-k] == 0.0):
        return 0.0
    return xo_norm / norm(comps / s[:-k])


class _IterativeEstimator:
    """
    What the iterative estimators share: the start from an exact SVD and the diagnostics.

    The first step (or the first after a reset) takes an exact SVD of J and starts Û, σ̂,
    σ_o and σ₁ from it (the paper: "setting û_m exactly to u_m before starting the
    trajectory"); afterwards no SVD is taken unless `reference` asks for the diagnostics
    σ_min and ‖Ûᵀu_m‖ every step.
    """

    __slots__ = ('_k', '_reference')
    refines = True  # this cycle's update changes Û, σ̂: a re-choice of damping can differ

    def __init__(self, k: int, reference: bool) -> None:
        self._k, self._reference = k, reference

    @property
    def reference(self) -> bool:
        """Return True when an SVD is taken every step for the diagnostics."""
        return self._reference

    def begin(self, est: Estimate, J, xdot):
        """Return the SVD of J if one is taken this step (first step, or `reference`)."""
        if est.U is not None and not self._reference:
            return None
        svd = np.linalg.svd(J, full_matrices=False)
        if est.U is None:
            est.init_from_svd(svd, xdot, self._k)
        return svd

    @staticmethod
    def report(result, est: Estimate, svd) -> None:
        """Fill the exact σ_min and the alignment of Û when an SVD was taken."""
        if svd is not None:
            U, s, _ = svd
            result.sigma_min_exact = float(s[-1])
            result.alignment = subspace_alignment(est.U, U[:, -1])


class RitzEstimator(_IterativeEstimator):
    """
    Subspace inverse iteration with a Rayleigh-Ritz step, any k (the default estimator).

    Û ← orthonormal Ritz vectors of J Jᵀ over span W, σ̂ᵢ² their Ritz values (`ritz_update`,
    module docstring). z_o = z − W s exactly: W = A⁻¹Û was solved anyway, so the part of z
    due to the estimated components Û s is W s, with no model of A (eq. 32 needs one).
    """

    __slots__ = ()

    def update(self, est: Estimate, JJt, W, lam, alphas, z, s, x_norm, xo_norm) -> None:
        """Replace Û, σ̂ by the Ritz pairs of span W, then σ_o from z_o = z − W s."""
        est.U, est.sig = ritz_update(JJt, W)
        if x_norm == 0.0 or xo_norm <= NEGLIGIBLE * x_norm:
            return  # skip z_o: `update_sigma_o` would not read it
        est.update_sigma_o(x_norm, xo_norm, z - W.dot(s), lam)


class NormEstimator(_IterativeEstimator):
    """
    The paper's estimate of one direction (k = 1), eq. 24-26 and 32.

    û' = A⁻¹û (eq. 22, the extra right-hand side); σ̂² = μ − α² − λ² with μ = 1/‖û'‖
    (eq. 25), or with the Rayleigh quotient μ = ûᵀû'/‖û'‖² (``rayleigh=True``, never above
    eq. 25's by Cauchy-Schwarz); û ← û'/‖û'‖ (eq. 26). z_o = z − û s ‖û'‖ (eq. 32):
    1/(σ_m² + α² + λ²) is what eq. 25 measured, ‖û'‖.
    """

    __slots__ = ('_rayleigh',)

    def __init__(self, reference: bool, rayleigh: bool = False) -> None:
        super().__init__(1, reference)
        self._rayleigh = rayleigh

    def update(self, est: Estimate, JJt, W, lam, alphas, z, s, x_norm, xo_norm) -> None:
        """Eq. 25 (or its Rayleigh quotient) for σ̂, eq. 26 for û, eq. 32-34 for σ_o."""
        u_used = est.U[:, 0]
        u_prime = W[:, 0]
        size = norm(u_prime)
        if self._rayleigh:
            mu = float(u_used @ u_prime) / (size * size)
        else:
            mu = 1.0 / size
        alpha = float(alphas[0])
        # σ̂² can come out slightly negative from round-off or a poor û; σ ≥ 0 by definition.
        est.sig = np.array([math.sqrt(max(mu - alpha * alpha - lam * lam, 0.0))])
        est.U = (u_prime / size)[:, None]
        if x_norm == 0.0 or xo_norm <= NEGLIGIBLE * x_norm:
            return
        est.update_sigma_o(x_norm, xo_norm, z - u_used * (float(s[0]) * size), lam)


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
    Wt = W.T
    (g11, g12), (_, g22) = Wt.dot(W).tolist()
    (h11, h12), (h21, h22) = Wt.dot(JJt.dot(W)).tolist()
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
    return W.dot(T), sig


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
