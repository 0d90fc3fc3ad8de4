"""A small exact Gaussian process (numpy only) for the model-based learner.

Isotropic Matérn-5/2 kernel k(r) = σ_f²·(1 + √5·r/ℓ + 5r²/(3ℓ²))·exp(−√5·r/ℓ) with σ_f = 1 on
standardised targets, plus Gaussian observation noise σ_n². ℓ and σ_n² are chosen by the
largest log marginal likelihood over a fixed grid (no random restarts: the fit is a
deterministic function of the data). Inputs are the learner's box coordinates z ∈ [−1, 1]^d;
targets are whatever the caller models (a transformed score, or a ±1 success indicator).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_SQRT5 = np.sqrt(5.0)
_JITTER = 1e-9


def matern52(a: np.ndarray, b: np.ndarray, lengthscale: float) -> np.ndarray:
    """(n, m) kernel matrix between rows of a (n, d) and b (m, d)."""
    d2 = (np.sum(a * a, axis=1)[:, None] + np.sum(b * b, axis=1)[None, :] - 2.0 * a @ b.T)
    r = np.sqrt(np.maximum(d2, 0.0)) / lengthscale
    return (1.0 + _SQRT5 * r + 5.0 / 3.0 * r * r) * np.exp(-_SQRT5 * r)


@dataclass
class GaussianProcess:
    """Posterior of a zero-mean GP on standardised targets; ``offset`` and ``scale`` map them
    back (y = offset + scale·f)."""

    x: np.ndarray
    alpha: np.ndarray
    chol: np.ndarray
    lengthscale: float
    noise: float
    offset: float
    scale: float
    log_likelihood: float

    @classmethod
    def fit(cls, x: np.ndarray, y: np.ndarray, lengthscales: np.ndarray, noises: np.ndarray,
            standardise: bool = True) -> GaussianProcess:
        """The grid point (ℓ, σ_n²) of largest marginal likelihood for data x (n, d), y (n,).

        standardise: subtract the mean and divide by the standard deviation of y (else the
        prior mean is 0 and the scale 1, as for a ±1 indicator).
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float).reshape(-1)
        if x.ndim != 2 or x.shape[0] != y.size or y.size == 0:
            raise ValueError(f"GP data: x {x.shape} and y {y.shape} do not match")
        offset, scale = (float(y.mean()), float(max(y.std(), 1e-9))) if standardise else (0., 1.)
        f = (y - offset) / scale
        best: GaussianProcess | None = None
        for ell in lengthscales:
            k = matern52(x, x, float(ell))
            for noise in noises:
                chol = np.linalg.cholesky(k + (float(noise) + _JITTER) * np.eye(y.size))
                alpha = np.linalg.solve(chol.T, np.linalg.solve(chol, f))
                ll = float(-0.5 * f @ alpha - np.log(np.diag(chol)).sum()
                           - 0.5 * y.size * np.log(2.0 * np.pi))
                if best is None or ll > best.log_likelihood:
                    best = cls(x, alpha, chol, float(ell), float(noise), offset, scale, ll)
        assert best is not None
        return best

    def predict(self, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mean (m,), variance (m,)) of the latent function at xs (m, d), in target units."""
        ks = matern52(self.x, np.asarray(xs, dtype=float), self.lengthscale)
        v = np.linalg.solve(self.chol, ks)
        mean = ks.T @ self.alpha
        var = np.maximum(1.0 - np.sum(v * v, axis=0), 1e-12)
        return self.offset + self.scale * mean, self.scale ** 2 * var

    def sample(self, xs: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, m) joint posterior draws of the latent function at xs (m, d)."""
        xs = np.asarray(xs, dtype=float)
        ks = matern52(self.x, xs, self.lengthscale)
        v = np.linalg.solve(self.chol, ks)
        mean = ks.T @ self.alpha
        cov = matern52(xs, xs, self.lengthscale) - v.T @ v
        cov = 0.5 * (cov + cov.T) + 1e-6 * np.eye(xs.shape[0])
        try:
            root = np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:  # numerically indefinite: use the eigen-decomposition
            w, q = np.linalg.eigh(cov)
            root = q * np.sqrt(np.maximum(w, 0.0))
        draws = mean[None, :] + (root @ rng.standard_normal((xs.shape[0], n))).T
        return self.offset + self.scale * draws
