"""Regression bases for the value function: values ``phi(x)`` (M, k) and gradients (M, k, n).

The LSMC scheme (eq. 190) needs ``grad phi`` in closed form. Presets by name: ``"poly"``
(monomials up to total ``degree``; ``[1, x, x^2]`` for degree 2 in 1-D, the report's choice) and
``"rbf"`` (a constant plus Gaussian bumps on ``centers`` with width ``width``; the centres must
cover the region the paths visit with a margin, or the gradients outside it drive the explicit
scheme unstable).

    >>> b = make_basis("poly", n=1, degree=2)
    >>> b.values(np.array([[2.0]])).tolist(), b.gradients(np.array([[2.0]]))[0, :, 0].tolist()
    ([[1.0, 2.0, 4.0]], [0.0, 1.0, 4.0])
    >>> make_basis("legendre", n=1)
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: unknown basis 'legendre'; choose one of poly, rbf
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from zenswarm.core.errors import ZenswarmError

KINDS = ("poly", "rbf")


@dataclass(frozen=True)
class PolynomialBasis:
    exponents: tuple[tuple[int, ...], ...]  # one tuple of per-coordinate powers per function

    @property
    def size(self) -> int:
        return len(self.exponents)

    def values(self, x: np.ndarray) -> np.ndarray:
        E = np.array(self.exponents)  # (k, n)
        return np.prod(x[:, None, :] ** E[None], axis=2)

    def gradients(self, x: np.ndarray) -> np.ndarray:
        E = np.array(self.exponents)
        M, n = x.shape
        out = np.empty((M, len(E), n))
        for j in range(n):
            lowered = E.copy()
            lowered[:, j] = np.maximum(E[:, j] - 1, 0)
            out[:, :, j] = E[None, :, j] * np.prod(x[:, None, :] ** lowered[None], axis=2)
        return out

    def labels(self) -> list[str]:
        def term(e):
            name = (lambda j: "x") if len(e) == 1 else (lambda j: f"x{j}")
            parts = [f"{name(j)}^{p}" if p > 1 else name(j) for j, p in enumerate(e) if p]
            return "*".join(parts) or "1"
        return [term(e) for e in self.exponents]


@dataclass(frozen=True)
class RBFBasis:
    centers: np.ndarray  # (c, n)
    width: float

    @property
    def size(self) -> int:
        return 1 + len(self.centers)

    def values(self, x: np.ndarray) -> np.ndarray:
        d2 = ((x[:, None, :] - self.centers[None]) ** 2).sum(-1)
        return np.concatenate([np.ones((len(x), 1)), np.exp(-0.5 * d2 / self.width**2)], axis=1)

    def gradients(self, x: np.ndarray) -> np.ndarray:
        diff = x[:, None, :] - self.centers[None]
        bump = np.exp(-0.5 * (diff**2).sum(-1) / self.width**2)
        grad = -(diff / self.width**2) * bump[..., None]
        return np.concatenate([np.zeros((len(x), 1, x.shape[1])), grad], axis=1)

    def labels(self) -> list[str]:
        return ["1"] + [f"rbf({c.tolist()})" for c in self.centers]


def make_basis(kind: str, n: int = 1, degree: int = 2, centers=None, width: float = 0.5):
    if kind == "poly":
        if degree < 0:
            raise ZenswarmError(f"basis degree must be >= 0, got {degree}")
        exps = [e for total in range(degree + 1) for e in itertools.product(range(total + 1), repeat=n)
                if sum(e) == total]
        return PolynomialBasis(tuple(sorted(set(exps), key=lambda e: (sum(e), tuple(-p for p in e)))))
    if kind == "rbf":
        if centers is None:
            raise ZenswarmError("the rbf basis needs centers")
        if not width > 0:
            raise ZenswarmError(f"rbf width must be > 0, got {width}")
        return RBFBasis(np.asarray(centers, dtype=float).reshape(-1, n), float(width))
    raise ZenswarmError(f"unknown basis {kind!r}; choose one of {', '.join(KINDS)}")
