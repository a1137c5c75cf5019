"""
How much damping this cycle: the pieces that turn the estimate into λ and the gains αᵢ.

The solver factors A = J Jᵀ + Σᵢ αᵢ² ûᵢûᵢᵀ + λ²I (eq. 27, one α per estimated direction).
Each piece here answers, from the estimate of the previous cycle (the paper's resolution of
its "circular dilemma", section IV) and the command split into its estimated components
s = Ûᵀẋ and the rest ẋ_o = ẋ − Û s, with one `choose(est, x_norm, s, xo_norm)` call:

- `ConstantDamping`: λ = λ_max, α = 0 (eq. 19-21);
- `VariableDamping`: λ from a damping law at σ̂_min, α = 0 (eq. 14, 16 or 18 in eq. 19);
- `PaperGains`: αᵢ from an α law at σ̂ᵢ, λ from the damping law at σ_eff of eq. 35
  (section V, generalised to k directions);
- `BudgetGains`: α and λ water-filled from the joint speed the filtered solution really
  produces (beyond the paper; derived in docs/reproduction.md, "The joint speed the filter
  really produces").

A λ law (`lambda_law`) is the scalar law of `singular_filter.core.damping` with the
settings bound once, when the configuration is set. The choice comes back as a `Damping`.
"""

import math

import numpy as np
from singular_filter.core.damping import (
    budget_damping,
    condition_lambda,
    joint_speed_lambda,
    residual_lambda,
    speed_gain,
)
from singular_filter.core.subspace import NEGLIGIBLE

# Share of the bound the budget law plans to use: the rest absorbs one cycle of estimate lag.
# On the paper's PUMA A, 100 % re-factored in 19 % of cycles, 99 % in 1.5 %, at one point of
# peak error (docs/reproduction.md).
BUDGET_SHARE = 0.99


class Damping:
    """
    λ, the gains αᵢ (k,) and the σ the λ law was evaluated at (nan where none applies).

    filtered: some αᵢ is non-zero (the Σ αᵢ² ûᵢûᵢᵀ term of eq. 27 is needed), known by the
    piece that chose the gains without another pass over them.
    """

    __slots__ = ('lam', 'alphas', 'sigma_law', 'filtered')

    def __init__(self, lam: float, alphas: np.ndarray, sigma_law: float, filtered: bool) -> None:
        self.lam = lam
        self.alphas = alphas
        self.sigma_law = sigma_law
        self.filtered = filtered


class JointSpeedLaw:
    """Eq. 14 with the eq. 10 cap: the smallest λ keeping ‖θ̇‖ ≤ θ̇_max along gain σ."""

    __slots__ = ('qdot_max', 'cap')

    def __init__(self, qdot_max: float, cap: float) -> None:
        self.qdot_max, self.cap = qdot_max, cap

    def __call__(self, sigma: float, est) -> float:
        return joint_speed_lambda(sigma, self.qdot_max, self.cap)


class ResidualLaw:
    """Eq. 16: the largest λ whose added relative tracking error stays ≤ ΔR_max."""

    __slots__ = ('residual_max', 'cap')

    def __init__(self, residual_max: float, cap: float) -> None:
        self.residual_max, self.cap = residual_max, cap

    def __call__(self, sigma: float, est) -> float:
        return residual_lambda(sigma, self.residual_max, self.cap)


class ConditionLaw:
    """Eq. 18: the smallest λ with (σ₁² + λ²)/(σ² + λ²) ≤ κ_max, σ₁ from the estimate."""

    __slots__ = ('kappa_max', 'cap')

    def __init__(self, kappa_max: float, cap: float) -> None:
        self.kappa_max, self.cap = kappa_max, cap

    def __call__(self, sigma: float, est) -> float:
        return condition_lambda(sigma, est.sigma1, self.kappa_max, self.cap)


def lambda_law(config):
    """Return the λ law `config.damping_law` names, with its settings bound."""
    cap = config.lambda_cap
    if config.damping_law == 'joint_speed':
        return JointSpeedLaw(float(config.qdot_max), cap)
    if config.damping_law == 'residual':
        return ResidualLaw(config.residual_max, cap)
    return ConditionLaw(config.kappa_max, cap)


class ConstantDamping:
    """Eq. 19-21: λ = λ_max whatever the pose, no filter gains."""

    __slots__ = ('_lam',)

    def __init__(self, lam: float) -> None:
        self._lam = lam

    def choose(self, est, x_norm, s, xo_norm) -> Damping:
        return Damping(self._lam, np.zeros(len(s)), math.nan, False)


class VariableDamping:
    """λ = law(σ̂_min) (eq. 14, 16 or 18 at the estimate of eq. 25), no filter gains."""

    __slots__ = ('_law',)

    def __init__(self, law) -> None:
        self._law = law

    def choose(self, est, x_norm, s, xo_norm) -> Damping:
        sigma = float(est.sig[0])
        return Damping(self._law(sigma, est), np.zeros(len(s)), sigma, False)


class PaperGains:
    """
    Section V generalised to k directions: αᵢ from an α law, λ from the law at σ_eff.

    α laws: "joint_speed", αᵢ = eq. 14 at σ̂ᵢ with the bound θ̇_max (the paper's 2-link rule);
    "constant", αᵢ = α_max (its PUMA runs); "command" (beyond the paper), eq. 14 at σ̂ᵢ with
    the bound θ̇_max‖ẋ‖/|sᵢ|, the whole budget of the command given to its singular part.
    λ = law(σ_eff), with eq. 29, 30 and 35 for k directions:
    (‖ẋ‖/σ_eff)² = Σᵢ (sᵢ/σ̂ᵢ)² + (‖ẋ_o‖/σ_o)², parts below `NEGLIGIBLE`·‖ẋ‖ left out.
    """

    __slots__ = ('_law', '_alpha_law', '_qdot_max', '_alpha_cap')

    def __init__(self, law, alpha_law: str, qdot_max: float, alpha_cap: float) -> None:
        self._law, self._alpha_law = law, alpha_law
        self._qdot_max, self._alpha_cap = qdot_max, alpha_cap

    def choose(self, est, x_norm, s, xo_norm) -> Damping:
        sig = est.sig.tolist()
        comps = s.tolist()
        law, cap, bound = self._alpha_law, self._alpha_cap, self._qdot_max
        if law == 'constant':
            gains = [cap] * len(sig)
        elif law == 'command':
            gains = [
                joint_speed_lambda(sg, singular_budget(x_norm, abs(si), bound), cap)
                for sg, si in zip(sig, comps)
            ]
        else:
            gains = [joint_speed_lambda(sg, bound, cap) for sg in sig]
        sigma_eff = effective_sigma(x_norm, s, comps, sig, est.sigma_o)
        # a != 0 as numpy's any() reads it: a NaN gain counts as filtering
        filtered = any(a != 0.0 for a in gains)
        return Damping(self._law(sigma_eff, est), np.array(gains), sigma_eff, filtered)


class BudgetGains:
    """
    λ and αᵢ from the joint speed of the filtered solution (alpha_law="budget", the default).

    The command splits into the estimated components sᵢ = ûᵢᵀẋ (gains σ̂ᵢ) and the
    complement ẋ_o (gain σ_o). A part of size p along gain σ damped by d moves the joints
    at p·σ/(σ² + d²) (eq. 28), and the parts are orthogonal, so the bound is
    Σ pⱼ² σⱼ²/(σⱼ² + dⱼ²)² ≤ B²‖ẋ‖², B = θ̇_max, of which `BUDGET_SHARE` is planned. The
    budget is water-filled: every part whose undamped speed pⱼ/σⱼ fits the common gain
    β = √(budget left / Σ p² of the rest) keeps d = 0 and pays pⱼ²/σⱼ²; the others get dⱼ
    from eq. 14 at their own σ with the bound β (`budget_damping`), which keeps their gain
    ≤ β. λ is the complement's d, αᵢ² = dᵢ² − λ² (αᵢ ≤ α_max). With exact σ this holds the
    bound (docs/reproduction.md); the guard covers the estimate's error. With a λ law other
    than eq. 14, λ comes from that law at σ_o and only the αᵢ fill what it leaves.
    """

    __slots__ = ('_other_law', '_qdot_max', '_alpha_cap', '_lambda_cap')

    def __init__(self, config, law) -> None:
        self._other_law = None if config.damping_law == 'joint_speed' else law
        self._qdot_max = float(config.qdot_max)
        self._alpha_cap, self._lambda_cap = config.alpha_cap, config.lambda_cap

    def choose(self, est, x_norm, s, xo_norm) -> Damping:
        k = len(s)
        if x_norm == 0.0:
            return Damping(0.0, np.zeros(k), math.inf, False)
        negligible = NEGLIGIBLE * x_norm
        sizes = [abs(v) for v in s.tolist()]
        sigmas = est.sig.tolist()
        sizes.append(xo_norm)
        sigmas.append(est.sigma_o)
        budget_sq = (BUDGET_SHARE * self._qdot_max * x_norm) ** 2
        law = self._other_law
        lam_law = None if law is None else law(sigmas[k], est)
        if lam_law is not None:
            budget_sq -= (xo_norm * speed_gain(sigmas[k], lam_law)) ** 2
            sizes[k] = 0.0
        open_ = [j for j in range(k + 1) if sizes[j] > negligible]
        beta = math.inf
        while open_:
            rest = 0.0
            for j in open_:
                rest += sizes[j] * sizes[j]
            beta = math.sqrt(max(budget_sq, 0.0) / rest)
            damped = []
            for j in open_:
                if beta * sigmas[j] >= 1.0:  # undamped speed p/σ within p·β: no damping needed
                    budget_sq -= (sizes[j] / sigmas[j]) ** 2
                else:
                    damped.append(j)
            if len(damped) == len(open_):
                break  # none fits: these keep the common gain β
            open_ = damped
        if not open_ and lam_law is None:
            return Damping(0.0, np.zeros(k), sigmas[k], False)  # every part fits undamped
        damp = [0.0] * (k + 1)
        alpha_cap, lambda_cap = self._alpha_cap, self._lambda_cap
        for j in open_:
            # an estimated direction may take α and λ, the complement λ only
            cap = lambda_cap if j == k else max(alpha_cap, lambda_cap)
            damp[j] = budget_damping(sigmas[j], beta, cap)
        lam = damp[k] if lam_law is None else lam_law
        lam_sq = lam * lam
        gains = [min(math.sqrt(max(damp[i] * damp[i] - lam_sq, 0.0)), alpha_cap) for i in range(k)]
        # a != 0 as numpy's any() reads it: a NaN gain counts as filtering
        return Damping(lam, np.array(gains), sigmas[k], any(a != 0.0 for a in gains))


def effective_sigma(x_norm, s, comps, sigmas, sigma_o) -> float:
    """
    Eq. 29, 30, 35 for k directions, inf for a zero command.

    (‖ẋ‖/σ_eff)² = Σᵢ (sᵢ/σ̂ᵢ)² + (‖ẋ_o‖/σ_o)², sᵢ = ûᵢᵀẋ, ‖ẋ_o‖² = ‖ẋ‖² − ‖s‖²; `s` is the
    array of the sᵢ, `comps` and `sigmas` the sᵢ and σ̂ᵢ as floats.
    """
    if x_norm == 0.0:
        return math.inf
    xs_sq = float(s.dot(s))
    xo_norm = math.sqrt(max(x_norm * x_norm - xs_sq, 0.0))
    negligible = NEGLIGIBLE * x_norm
    inv_sq = 0.0
    for part, sigma in zip([abs(c) for c in comps] + [xo_norm], sigmas + [sigma_o]):
        if part > negligible:
            if sigma == 0.0:
                return 0.0
            inv_sq += (part / sigma) ** 2
    return math.inf if inv_sq == 0.0 else x_norm / math.sqrt(inv_sq)


def singular_budget(x_norm, xs_norm, qdot_max) -> float:
    """
    θ̇_max·‖ẋ‖/‖ẋ_s‖: the joint-speed bound per unit of the singular component alone.

    Beyond the paper (alpha_law="command"): eq. 14 applied to the singular component with
    the whole budget of the command, so a command with a small singular part is damped less.
    """
    if xs_norm <= NEGLIGIBLE * x_norm:
        return math.inf
    # ‖ẋ‖/‖ẋ_s‖ ≥ 1 in exact arithmetic; the floor also covers a ‖ẋ‖² that underflowed to 0
    # for a command of ~1e-160, which must not turn into a zero budget (infinite damping).
    return qdot_max * max(x_norm / xs_norm, 1.0)
