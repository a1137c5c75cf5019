"""
The methods run on each section VI trajectory, with the paper's settings.

2-link: k_p = 0.1, θ̇_max = 0.02 (so λ_max = 25 by eq. 10). PUMA: k_p = 0.5, λ_max = 0.08
(so θ̇_max = 1/(2·0.08) = 6.25 rad/m), α = 0.01. "faithful" rows follow the text; the
"variant" rows are ours and say what they change.
"""

from dataclasses import dataclass, replace

from singular_filter.core.solver import SolverConfig


@dataclass(frozen=True)
class Method:
    """A labelled solver configuration; `faithful` is False for our variants."""

    label: str
    config: SolverConfig
    faithful: bool = True
    note: str = ''


PLANAR_KP = 0.1
PLANAR_QDOT_MAX = 0.02
PUMA_KP = 0.5
PUMA_LAMBDA_MAX = 0.08
PUMA_ALPHA = 0.01


def planar_methods():
    """Constant, variable, filtered as in the text, plus the command-aware α variant."""
    base = {'qdot_max': PLANAR_QDOT_MAX}
    return [
        Method('constant', SolverConfig(formulation='constant', **base)),
        Method('variable', SolverConfig(formulation='variable', **base)),
        Method(
            'filtered',
            SolverConfig(formulation='filtered', **base),
            note='α from eq. 14 at σ̂_min, λ from eq. 14 at σ_eff',
        ),
        Method(
            'filtered, α per command',
            SolverConfig(formulation='filtered', alpha_law='command', **base),
            faithful=False,
            note='α from eq. 14 with bound θ̇_max‖ẋ‖/‖ẋ_s‖',
        ),
        _corrected(SolverConfig(formulation='filtered', alpha_law='command', **base)),
    ]


def _corrected(config: SolverConfig) -> Method:
    """The node's default: the command-aware α plus the same-cycle correction."""
    return Method(
        'filtered, α per command + same-cycle correction',
        replace(config, same_cycle_correction=True),
        faithful=False,
        note="re-factor when this cycle's σ̂ needs more damping than the last one's",
    )


def puma_methods():
    """Constant, variable, filtered (α = 0.01) as in the text, plus two α variants."""
    base = {'qdot_max': 1.0 / (2.0 * PUMA_LAMBDA_MAX), 'lambda_max': PUMA_LAMBDA_MAX}
    return [
        Method('constant', SolverConfig(formulation='constant', **base)),
        Method('variable', SolverConfig(formulation='variable', **base)),
        Method(
            'filtered',
            SolverConfig(
                formulation='filtered', alpha_law='constant', alpha_max=PUMA_ALPHA, **base
            ),
            note='α = 0.01 constant',
        ),
        Method(
            'filtered, α eq. 14',
            SolverConfig(formulation='filtered', **base),
            faithful=False,
            note='α from eq. 14 at σ̂_min capped at λ_max (the 2-link rule)',
        ),
        Method(
            'filtered, α per command',
            SolverConfig(formulation='filtered', alpha_law='command', **base),
            faithful=False,
            note='α from eq. 14 with bound θ̇_max‖ẋ‖/‖ẋ_s‖',
        ),
        _corrected(SolverConfig(formulation='filtered', alpha_law='command', **base)),
    ]
