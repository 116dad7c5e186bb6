"""One Kalman filter of the wave forecast's decimation phases (:mod:`.wave_forecast`): the
state x (m, the AR(p) companion state) and its covariance P (m^2), advanced one coarse step
per measurement of the probe elevation (m)."""

from __future__ import annotations

import numpy as np


def companion_congruence(F2: np.ndarray, P: np.ndarray) -> np.ndarray:
    """F P F' for a companion F = [a'; I 0] (p >= 2) from its first two rows F2 (C-ordered):
    P shifted down a row and right a column, row 0 a' P and column 0 (F P) a from BLAS
    products on two rows, the numbers of the full products (see :class:`PhaseFilter`)."""
    FP = np.empty_like(P)
    FP[1:] = P[:-1]
    FP[0] = np.dot(F2, P)[0]
    FPF = np.empty_like(P)
    FPF[:, 1:] = FP[:, :-1]
    FPF[:, 0] = np.dot(FP, F2.T)[:, 0]
    return FPF


class Covariance:
    """A posterior covariance P (m^2), shared by the filters that hold equal ones, with the
    step computed from it: (F, Q, H, R, gain K, next Covariance).

    P, K and the next P depend on F, Q, H, R and P only, never on the measurement, so
    filters that hold the same P under the same matrices compute one step for all."""

    __slots__ = ("P", "next")

    def __init__(self, P: np.ndarray):
        self.P = P
        self.next: tuple | None = None


class PhaseFilter:
    """The Kalman filter of one decimation phase (state (p, 1), scalar measurement): the
    operations of ``filterpy.kalman.KalmanFilter.predict`` / ``update`` with the same
    numbers to the last bit, without its per-call copies (x_prior, P_post, ...).

    predict: x = F x, P = F P F' + Q;  update: y = z - H x, S = H P H' + R, K = P H' / S,
    x = x + K y, P = (I - K H) P (I - K H)' + K R K' (Joseph form).

    For the companion form of :func:`build_state_space` (F = [a'; I 0], H = e1') the full
    products are not needed: F P is P shifted down a row under the row a' P, (I - K H) P is
    P - K P[0] (row 0: (1 - K_0) P[0]), and the same for the right-hand factors; P H' is
    P's column 0, H P H' its [0, 0].  Each element of a matrix product is a sum over k in
    order; here all its terms but one or two are exact zeros, so the few left give the same
    rounding, and the rows a' P come from the same BLAS product, on two rows; so the numbers
    are those of the full products.

    :meth:`step` (predict, then update) shares P's step with the filters that hold the same
    :class:`Covariance` (:meth:`share_covariance`) and the same F, Q, H, R objects (set
    new matrices, never modify them in place).
    """

    __slots__ = ("x", "_cov", "Q", "_H", "R", "_I", "_F", "_F2", "_companion", "_e1")

    def __init__(self, dim_x: int):
        self.x = np.zeros((dim_x, 1))
        self._cov = Covariance(np.eye(dim_x))
        self.Q = np.eye(dim_x)
        self.H = np.zeros((1, dim_x))
        self.R = np.eye(1)
        self._I = np.eye(dim_x)
        self.F = np.eye(dim_x)

    @property
    def P(self) -> np.ndarray:
        return self._cov.P

    @P.setter
    def P(self, P) -> None:
        self._cov = Covariance(P)

    def share_covariance(self, other: PhaseFilter) -> None:
        """Hold ``other``'s covariance (equal P): :meth:`step` then computes P's step once."""
        self._cov = other._cov

    @property
    def F(self) -> np.ndarray:
        return self._F

    @F.setter
    def F(self, F) -> None:
        F = np.asarray(F, dtype=float)
        self._F = F
        p = F.shape[0]
        shift = np.zeros((p, p))
        shift[1:, :-1] = np.eye(p - 1)
        self._companion = p >= 2 and np.array_equal(F[1:], shift[1:])
        self._F2 = np.ascontiguousarray(F[:2])  # a' and the first shift row: a BLAS product
        self._set_e1()

    @property
    def H(self) -> np.ndarray:
        return self._H

    @H.setter
    def H(self, H) -> None:
        self._H = H
        self._set_e1()

    def _set_e1(self) -> None:
        H = getattr(self, "_H", None)
        self._e1 = bool(getattr(self, "_companion", False) and H is not None
                        and H.shape == (1, self.x.shape[0]) and H[0, 0] == 1.0
                        and not np.any(H[0, 1:]))

    def _predicted(self, P: np.ndarray) -> np.ndarray:
        """F P F' + Q."""
        F = self._F
        if not self._companion:
            return np.dot(np.dot(F, P), F.T) + self.Q
        FPF = companion_congruence(self._F2, P)
        FPF += self.Q
        return FPF

    def predict(self) -> None:
        self.x = np.dot(self._F, self.x)
        self.P = self._predicted(self.P)

    def update(self, z: float) -> None:
        H, R, P = self._H, self.R, self.P
        y = np.array([[z]], dtype=float) - np.dot(H, self.x)
        PHT = np.dot(P, H.T)
        S = np.dot(H, PHT) + R
        K = np.dot(PHT, 1.0 / S)  # inv of the 1 x 1 S: LAPACK's is 1 / S exactly
        self.x = self.x + np.dot(K, y)
        KRK = np.dot(np.dot(K, R), K.T)
        if not self._e1:
            I_KH = self._I - np.dot(K, H)
            self.P = np.dot(np.dot(I_KH, P), I_KH.T) + KRK
            return
        k = K[:, 0]
        k0 = 1.0 - k[0]  # (I - K H)[0, 0]; its column 0 is -K, the rest is I
        A = P - k[:, None] * P[0]
        A[0] = k0 * P[0]
        B = A - A[:, 0:1] * k[None, :]
        B[:, 0] = A[:, 0] * k0
        B += KRK
        self.P = B

    def _covariance_step(self) -> tuple[np.ndarray, np.ndarray]:
        """(K (p, 1), posterior P) of one predict + update from the held P (the operations of
        :meth:`predict` and :meth:`update`; for H = e1' and R 1 x 1, P H' = P[:, 0],
        H P H' = P[0, 0], K R = K r and K R K' = (K r) K', single products)."""
        P = self._predicted(self._cov.P)
        H, R = self._H, self.R
        if not (self._e1 and R.shape == (1, 1)):
            PHT = np.dot(P, H.T)
            K = np.dot(PHT, 1.0 / (np.dot(H, PHT) + R))
            I_KH = self._I - np.dot(K, H)
            return K, np.dot(np.dot(I_KH, P), I_KH.T) + np.dot(np.dot(K, R), K.T)
        r = R[0, 0]
        k = P[:, 0] * (1.0 / (P[0, 0] + r))
        KRK = np.multiply.outer(k * r, k)
        k0 = 1.0 - k[0]
        A = P - np.multiply.outer(k, P[0])
        A[0] = k0 * P[0]
        B = A - np.multiply.outer(A[:, 0], k)
        B[:, 0] = A[:, 0] * k0
        B += KRK
        return k[:, None], B

    def step(self, z: float) -> None:
        """:meth:`predict` then :meth:`update` (the same numbers), P's step shared."""
        F, Q, H, R = self._F, self.Q, self._H, self.R
        self.x = np.dot(F, self.x)
        cov = self._cov
        nxt = cov.next
        if (nxt is None or nxt[0] is not F or nxt[1] is not Q or nxt[2] is not H
                or nxt[3] is not R):
            K, P = self._covariance_step()
            cov.next = nxt = (F, Q, H, R, K, Covariance(P))
        K = nxt[4]
        self.x = self.x + np.dot(K, np.array([[z]], dtype=float) - np.dot(H, self.x))
        self._cov = nxt[5]
