"""Hypothesis strategies for Jacobians built as U diag(σ) Vᵀ with known singular structure."""

from hypothesis import strategies as st
import numpy as np


def orthogonal(rng: np.random.Generator, k: int) -> np.ndarray:
    """Return a random k×k orthogonal matrix (QR of a Gaussian matrix, signs fixed)."""
    q, r = np.linalg.qr(rng.normal(size=(k, k)))
    return q * np.sign(np.diag(r))


class Built:
    """J = U Σ Vᵀ with its factors kept, so tests can compare against the exact SVD."""

    def __init__(self, U, s, V, n):
        self.U, self.s, self.V = U, s, V
        m = len(s)
        S = np.zeros((m, n))
        S[np.arange(m), np.arange(m)] = s
        self.J = U @ S @ V.T

    @property
    def m(self):
        return self.J.shape[0]

    @property
    def n(self):
        return self.J.shape[1]


@st.composite
def jacobians(draw, min_m=1, max_m=6, max_extra=2, allow_singular=True, max_zeros=2):
    """
    Draw m, n = m + extra, singular values spread over six decades, some exactly zero.

    Non-zero singular values are kept 5 % apart, so the minimum singular vector is unique
    and a test can compare against U[:, -1]; `max_zeros` zeros make J exactly singular.
    """
    m = draw(st.integers(min_m, max_m))
    n = m + draw(st.integers(0, max_extra))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    exps = draw(st.lists(st.floats(-4.0, 1.5), min_size=m, max_size=m))
    s = np.sort(10.0 ** np.array(exps))[::-1]
    for i in range(1, m):
        s[i] = min(s[i], s[i - 1] / 1.05)
    if allow_singular and m > 1:
        zeros = draw(st.integers(0, min(max_zeros, m - 1)))
        if zeros:
            s[-zeros:] = 0.0
    return Built(orthogonal(rng, m), s, orthogonal(rng, n), n)


@st.composite
def unit_vectors(draw, m):
    """Draw a unit vector in R^m (a command direction)."""
    v = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=m, max_size=m)))
    norm = np.linalg.norm(v)
    if norm < 1e-3:
        v = np.zeros(m)
        v[draw(st.integers(0, m - 1))] = 1.0
        return v
    return v / norm
