r"""``h_turn``: the worst separation when both aircraft turn at the same constant rate.

The evading manoeuvre is ``gamma_turn = [sigma v, omega, 0, v, omega, 0]`` with the authors'
choice ``v = v_min + m (v_max - v_min)``, ``omega = (1 - m) omega_max`` (margin ``m``), and the
safety function is ``rho_turn = sqrt(d_12 - 2 delta + delta sin(theta_1) - delta cos(theta_1)) - D_s``
(paper eq. rho_adjusted_sqrt). Along gamma_turn the quantity under the square root is a
constant ``A`` plus one sinusoid of amplitude ``M = |X + iY|``, so (closed form, MATH.md)

.. math::

    r = v/\omega,\quad db = (p_{1x} - \sigma r s_1) - (p_{2x} - r s_2),\quad
    dc = (p_{1y} + \sigma r c_1) - (p_{2y} + r c_2),\quad dz = p_{1z} - p_{2z}

    A = db^2 + dc^2 + dz^2 + (1+\sigma^2) r^2 - 2\sigma r^2 \cos(\theta_1-\theta_2) - 2\delta

    X = 2r[db(\sigma s_1 - s_2) + dc(c_2 - \sigma c_1)] + \delta(s_1 - c_1)

    Y = 2r[db(c_2 - \sigma c_1) + dc(s_2 - \sigma s_1)] - \delta(s_1 + c_1)

    h_{turn} = \sqrt{A - M} - D_s,\qquad M = \sqrt{X^2 + Y^2 + \varepsilon^2}

``eps = 0`` is the paper's barrier. ``eps > 0`` (m^2) replaces the amplitude by a smooth,
larger one: ``h_eps <= h_turn`` (so it is still safe), it is still constant along gamma_turn
(so the same shared manoeuvre keeps every decentralised QP feasible), and it removes the kink
of ``sqrt(X^2 + Y^2)`` at ``X = Y = 0`` that near-parallel pairs sit on (see docs/discrete-time.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import _validate
from ..dynamics import FixedWingLimits
from ..errors import ParameterError, SensingRangeError
from .base import PairBarrier, evading_speed

# Floor under M in the gradient (M = 0 only with eps = 0 at the kink itself).
_TINY = 1e-12
# Floor under A - M in the gradient, m^2. A - M <= 0 happens in states already deep inside the
# unsafe set: with eps = 0 only below a separation of about sqrt(2 delta); with eps > 0 for
# near-parallel pairs closer than about sqrt(eps). h is clamped to -D_s there and the gradient
# keeps the direction of increasing A - M with a bounded magnitude.
_GAP_FLOOR = 1e-6


@dataclass(frozen=True)
class TurnBarrier(PairBarrier):
    """Closed-form ``h_turn`` of the composition paper, with an optional smoothing ``eps``.

    Parameters
    ----------
    limits : FixedWingLimits
        Actuator limits; the evading manoeuvre is built from them.
    d_safe : float
        Safe distance D_s, m.
    delta : float
        The paper's delta, m^2 (> 0): smooths rho_turn; the phase follows vehicle 1.
    margin : float
        m in ``v = v_min + m (v_max - v_min)``, ``omega = (1 - m) omega_max``; in [0, 1).
    sigma : float
        Speed ratio of vehicle 1's turn, in (0, 1]. The decentralised filter needs 1.
    eps : float
        Amplitude smoothing, m^2 (>= 0); 0 is the paper's barrier.
    direction : int
        +1: the evading turn is to the left (omega > 0, the paper's); -1: to the right.
    buffer_m : float
        Robustness buffer, m (>= 0): the barrier certifies ``d_safe + buffer_m``
        (:attr:`~safewing.barriers.base.PairBarrier.certified_distance`), D_s stays what the
        metrics measure.
    """

    limits: FixedWingLimits
    d_safe: float = 5.0
    delta: float = 0.01
    margin: float = 0.1
    sigma: float = 1.0
    eps: float = 0.0
    direction: int = 1
    buffer_m: float = 0.0
    speed: float = field(init=False)
    turn_rate: float = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.limits, FixedWingLimits):
            raise ParameterError(f"limits: expected FixedWingLimits, got {type(self.limits).__name__}")
        object.__setattr__(self, "d_safe", _validate.positive("d_safe", self.d_safe))
        object.__setattr__(self, "delta", _validate.positive("delta", self.delta))
        margin = _validate.finite("margin", self.margin)
        if not 0.0 <= margin < 1.0:
            raise ParameterError(f"margin: expected a number in [0, 1), got {margin!r}")
        object.__setattr__(self, "margin", margin)
        sigma = _validate.finite("sigma", self.sigma)
        if not 0.0 < sigma <= 1.0:
            raise ParameterError(f"sigma: expected a number in (0, 1], got {sigma!r}")
        object.__setattr__(self, "sigma", sigma)
        object.__setattr__(self, "eps", _validate.nonnegative("eps", self.eps))
        object.__setattr__(self, "buffer_m", _validate.nonnegative("buffer_m", self.buffer_m))
        if self.direction not in (1, -1) or isinstance(self.direction, bool):
            raise ParameterError(f"direction: expected +1 (left turn) or -1 (right turn), got {self.direction!r}")
        lim = self.limits
        object.__setattr__(self, "speed", evading_speed(lim, margin))
        object.__setattr__(self, "turn_rate", self.direction * (1.0 - margin) * lim.omega_max)

    @property
    def radius(self) -> float:
        """Signed turn radius r = v / omega of vehicle 2 (vehicle 1 turns on sigma r), m.

        Negative for a right turn; the closed form holds with the signed radius.
        """
        return self.speed / self.turn_rate

    def evading_inputs(self, x1, x2):
        shape = np.broadcast_shapes(np.shape(x1), np.shape(x2))[:-1]
        g1 = np.broadcast_to(np.array([self.sigma * self.speed, self.turn_rate, 0.0]), shape + (3,))
        g2 = np.broadcast_to(np.array([self.speed, self.turn_rate, 0.0]), shape + (3,))
        return g1, g2

    def derived(self) -> dict[str, float]:
        """``d_safe_m``, ``eps_m2``, ``turn_radius_m``, ``evading_speed_mps``, ``min_sensing_range_m``."""
        return {
            **super().derived(),
            "eps_m2": float(self.eps),
            "turn_radius_m": abs(self.radius),
            "evading_speed_mps": float(self.speed),
            "min_sensing_range_m": self.min_sensing_range(),
        }

    def min_sensing_range(self) -> float:
        """R_min (paper eq. R_min_sensing): h~ exists for every range strictly above it, m.

        ``R_min = 2 r_1 + 2 r_2 + sqrt(D_s^2 + 4 delta + eps)``; 318.4168 m for the paper's
        aircraft (the authors' scripts print 318.4088 from a sign slip, ``D_s^2 - 4 delta``).
        D_s is the certified distance ``d_safe + buffer_m``.
        """
        r = abs(self.radius)
        return 2.0 * (self.sigma * r + r) + math.sqrt(self.certified_distance**2 + 4.0 * self.delta + self.eps)

    def xi_for_range(self, sensing_range: float) -> float:
        """xi of paper eq. xi_min_sensing, ``sqrt((R - 2r_1 - 2r_2)^2 - 4 delta - eps) - D_s``.

        Raises
        ------
        SensingRangeError
            When ``sensing_range <= R_min`` (xi would not be positive).
        """
        sensing_range = _validate.positive("sensing_range", sensing_range)
        minimum = self.min_sensing_range()
        if sensing_range <= minimum:
            raise SensingRangeError(
                f"sensing_range: expected a range above the minimum sensing range "
                f"R_min = {minimum:.4f} m for this turn barrier, got {sensing_range!r}",
                sensing_range,
                minimum,
            )
        r = abs(self.radius)
        reach = sensing_range - 2.0 * (self.sigma * r + r)
        return math.sqrt(reach**2 - 4.0 * self.delta - self.eps) - self.certified_distance

    def sinusoid(self, x1, x2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, X, Y)``: along gamma_turn the squared separation term is ``A`` plus a sinusoid of
        amplitude ``|X + iY|`` (before the smoothing ``eps``). Shapes (...); for diagnosis."""
        from .base import pair_states

        geometry = self._geometry(*pair_states(x1, x2))
        return geometry["A"], geometry["X"], geometry["Y"]

    def _geometry(self, x1, x2) -> dict:
        r, sigma, delta = self.radius, self.sigma, self.delta
        s1, c1 = np.sin(x1[..., 2]), np.cos(x1[..., 2])
        s2, c2 = np.sin(x2[..., 2]), np.cos(x2[..., 2])
        db = (x1[..., 0] - sigma * r * s1) - (x2[..., 0] - r * s2)
        dc = (x1[..., 1] + sigma * r * c1) - (x2[..., 1] + r * c2)
        dz = x1[..., 3] - x2[..., 3]
        dtheta = x1[..., 2] - x2[..., 2]
        p = sigma * s1 - s2
        q = c2 - sigma * c1
        big_a = db**2 + dc**2 + dz**2 + (1.0 + sigma**2) * r**2 - 2.0 * sigma * r**2 * np.cos(dtheta) - 2.0 * delta
        big_x = 2.0 * r * (db * p + dc * q) + delta * (s1 - c1)
        big_y = 2.0 * r * (db * q - dc * p) - delta * (s1 + c1)
        return dict(s1=s1, c1=c1, s2=s2, c2=c2, db=db, dc=dc, dz=dz, dtheta=dtheta, p=p, q=q, A=big_a, X=big_x, Y=big_y)

    def _value_and_grad(self, x1, x2):
        r, sigma, delta = self.radius, self.sigma, self.delta
        g = self._geometry(x1, x2)
        s1, c1, s2, c2 = g["s1"], g["c1"], g["s2"], g["c2"]
        db, dc, dz, dtheta, p, q = g["db"], g["dc"], g["dz"], g["dtheta"], g["p"], g["q"]
        big_a, big_x, big_y = g["A"], g["X"], g["Y"]
        amplitude = np.sqrt(big_x**2 + big_y**2 + self.eps**2)
        gap = big_a - amplitude
        h = np.sqrt(np.maximum(gap, 0.0)) - self.certified_distance

        # Partial derivatives of db, dc with respect to theta_1 and theta_2 (positions: +-1).
        db_t1, db_t2 = -sigma * r * c1, r * c2
        dc_t1, dc_t2 = -sigma * r * s1, r * s2
        p_t1, p_t2 = sigma * c1, -c2
        q_t1, q_t2 = sigma * s1, -s2
        sin_dtheta = 2.0 * sigma * r**2 * np.sin(dtheta)

        grad_a = np.zeros(h.shape + (8,))
        grad_x = np.zeros_like(grad_a)
        grad_y = np.zeros_like(grad_a)
        # vehicle 1 / vehicle 2 positions
        for col, sign in ((0, 1.0), (4, -1.0)):
            grad_a[..., col] = sign * 2.0 * db
            grad_a[..., col + 1] = sign * 2.0 * dc
            grad_a[..., col + 3] = sign * 2.0 * dz
            grad_x[..., col] = sign * 2.0 * r * p
            grad_x[..., col + 1] = sign * 2.0 * r * q
            grad_y[..., col] = sign * 2.0 * r * q
            grad_y[..., col + 1] = -sign * 2.0 * r * p
        grad_a[..., 2] = 2.0 * db * db_t1 + 2.0 * dc * dc_t1 + sin_dtheta
        grad_a[..., 6] = 2.0 * db * db_t2 + 2.0 * dc * dc_t2 - sin_dtheta
        grad_x[..., 2] = 2.0 * r * (db_t1 * p + db * p_t1 + dc_t1 * q + dc * q_t1) + delta * (c1 + s1)
        grad_x[..., 6] = 2.0 * r * (db_t2 * p + db * p_t2 + dc_t2 * q + dc * q_t2)
        grad_y[..., 2] = 2.0 * r * (db_t1 * q + db * q_t1 - dc_t1 * p - dc * p_t1) - delta * (c1 - s1)
        grad_y[..., 6] = 2.0 * r * (db_t2 * q + db * q_t2 - dc_t2 * p - dc * p_t2)

        safe_amplitude = np.maximum(amplitude, _TINY)[..., None]
        grad_gap = grad_a - (big_x[..., None] * grad_x + big_y[..., None] * grad_y) / safe_amplitude
        grad = grad_gap / (2.0 * np.sqrt(np.maximum(gap, _GAP_FLOOR)))[..., None]
        return h, grad


#: Multiplier of the eps rule, fitted on the stress suite (docs/discrete-time.md).
EPS_RULE_FACTOR = 50.0


def recommended_eps(barrier: TurnBarrier, dt: float, sensing_range: float = math.inf) -> float:
    """safewing's default amplitude smoothing for a step ``dt``, m^2.

    ``eps = 50 * 4 |r| * D_s * omega_max * dt``: a multiple of how much the amplitude ``|X + iY|``
    of a near-parallel pair changes in one step when one aircraft turns at full rate (about
    ``4 r D_s omega_max dt``). For a sensor-compatible barrier it is capped at half of the
    largest admissible value, ``((R - 4r)^2 - 4 delta - D^2) / 2`` with ``D`` the distance the
    barrier certifies (D_s, plus its robustness buffer), so xi stays positive and the minimum
    sensing range is that of the unsmoothed barrier whatever dt is.

    Parameters
    ----------
    barrier : TurnBarrier
        The turn barrier to smooth (its radius, ``D_s``, buffer, ``delta`` and ``omega_max``).
    dt : float
        The control step, s (the command is held over it).
    sensing_range : float
        Metres (default unlimited: no cap).

    Returns
    -------
    float
        ``eps``, m^2 (88.9 m^2 for the paper's aircraft at dt = 0.005 s, R = 350 m).
    """
    dt = _validate.positive("dt", dt)
    eps = EPS_RULE_FACTOR * 4.0 * abs(barrier.radius) * barrier.d_safe * barrier.limits.omega_max * dt
    if math.isfinite(sensing_range):
        reach = sensing_range - 2.0 * (barrier.sigma + 1.0) * abs(barrier.radius)
        bound = reach**2 - 4.0 * barrier.delta - barrier.certified_distance**2 if reach > 0 else 0.0
        eps = min(eps, max(bound, 0.0) / 2.0)
    return eps
