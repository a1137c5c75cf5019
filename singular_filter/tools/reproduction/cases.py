"""
The methods run on each section VI trajectory, with the paper's settings.

2-link: k_p = 0.1, θ̇_max = 0.02 (so λ_max = 25 by eq. 10). PUMA: k_p = 0.5, λ_max = 0.08
(so θ̇_max = 1/(2·0.08) = 6.25 rad/m), α = 0.01. "faithful" rows follow the text, through
`SolverConfig.paper` (the scheme as written: eq. 25, one direction, eq. 35, no bound guard);
the "variant" rows are ours and say what they change. ``default`` is the library's
`SolverConfig()` with only the case's bound set, and ``default, k = N`` the same with N
estimated directions.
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
    """Constant, variable, filtered as in the text, our earlier variants, and the defaults."""
    base = {'qdot_max': PLANAR_QDOT_MAX}
    paper = SolverConfig.paper
    return [
        Method('constant', paper(formulation='constant', **base)),
        Method('variable', paper(formulation='variable', **base)),
        Method(
            'filtered',
            paper(**base),
            note='α from eq. 14 at σ̂_min, λ from eq. 14 at σ_eff',
        ),
        Method(
            'filtered, α per command',
            paper(alpha_law='command', **base),
            faithful=False,
            note='α from eq. 14 with bound θ̇_max‖ẋ‖/‖ẋ_s‖',
        ),
        _corrected(paper(alpha_law='command', **base)),
    ] + default_methods(base)


def default_methods(base: dict) -> list:
    """Return the library defaults (`SolverConfig()` with the case's bound), and k = 1, 2, 3."""
    default = SolverConfig(**base)
    rows = [
        Method(
            'default',
            default,
            faithful=False,
            note=f'SolverConfig() defaults: budget laws, k = {default.directions}, bound guard',
        )
    ]
    for k in (1, 2, 3):
        rows.append(
            Method(
                f'default, k = {k}',
                replace(default, directions=k),
                faithful=False,
                note=f'the defaults with {k} estimated direction(s)',
            )
        )
    return rows


def _corrected(config: SolverConfig) -> Method:
    """Return our earlier node default: the command-aware α plus the same-cycle correction."""
    return Method(
        'filtered, α per command + same-cycle correction',
        replace(config, same_cycle_correction=True),
        faithful=False,
        note="re-factor when this cycle's σ̂ needs more damping than the last one's",
    )


def puma_methods():
    """Constant, variable, filtered (α = 0.01) as in the text, plus two α variants."""
    base = {'qdot_max': 1.0 / (2.0 * PUMA_LAMBDA_MAX), 'lambda_max': PUMA_LAMBDA_MAX}
    paper = SolverConfig.paper
    return [
        Method('constant', paper(formulation='constant', **base)),
        Method('variable', paper(formulation='variable', **base)),
        Method(
            'filtered',
            paper(alpha_law='constant', alpha_max=PUMA_ALPHA, **base),
            note='α = 0.01 constant',
        ),
        Method(
            'filtered, α eq. 14',
            paper(**base),
            faithful=False,
            note='α from eq. 14 at σ̂_min capped at λ_max (the 2-link rule)',
        ),
        Method(
            'filtered, α per command',
            paper(alpha_law='command', **base),
            faithful=False,
            note='α from eq. 14 with bound θ̇_max‖ẋ‖/‖ẋ_s‖',
        ),
        _corrected(paper(alpha_law='command', **base)),
    ] + default_methods(base)
