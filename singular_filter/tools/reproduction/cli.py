"""
``reproduce_paper``: run section VI, print the table, write the figures.

    reproduce_paper [--output results/paper] [--json] [--no-figures]

With --json, stdout is one JSON object: {case: {"description", "window", "methods":
{method: {peak_error_pct, error_integral, max_qdot_norm, max_qdot_bound, ...}}}, plus the
paper's own figures under "paper" for comparison.
"""

import argparse
import json
from pathlib import Path
import sys

from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.solver import Solver
from singular_filter.tools.reproduction import figures
from singular_filter.tools.reproduction.cases import (
    PLANAR_KP,
    planar_methods,
    PUMA_KP,
    puma_methods,
)
from singular_filter.tools.reproduction.metrics import summarise
from singular_filter.tools.reproduction.simulate import run
from singular_filter.tools.reproduction.trajectories import (
    planar_square,
    puma_a,
    puma_b,
    puma_c,
    puma_c_modified,
)

PAPER = {
    '2link_square': 'variable: peak 22 %, integral 9.94 cm; filtered: peak < 4 %, integral 0.25 '
    '(internal singularity between D and A); joint speed within 0.05 rad',
    'puma_A': 'constant: nominal error 15 % along the whole path; filtered: near zero '
    'outside the singular region',
    'puma_B': 'constant: nominal error with a notched peak at the shoulder singularity',
    'puma_C': 'constant: notched peak at the triple singularity, broader for filtered',
    'puma_C_modified': 'estimate averages σ5, σ6 while they cross, then re-locks (Figure 10)',
}


def run_all(output: Path = None, make_figures: bool = True) -> dict:
    """Simulate every case and method; return the summary dict (and write PNGs to output)."""
    planar = ArmKinematics.from_builtin('planar_2link')
    puma = ArmKinematics.from_builtin('puma560')
    results, sims_by_case = {}, {}
    cases = [(planar_square(), planar, PLANAR_KP, planar_methods())]
    cases += [
        (mk(puma), puma, PUMA_KP, puma_methods())
        for mk in (puma_a, puma_b, puma_c, puma_c_modified)
    ]
    for traj, kin, kp, methods in cases:
        sims = []
        entry = {
            'description': traj.description,
            'window': list(traj.singular_window),
            'kp': kp,
            'methods': {},
        }
        for method in methods:
            sim = run(kin, traj, Solver(method.config), kp, method.label)
            sims.append(sim)
            summary = summarise(sim, method.config.qdot_max)
            summary.update(faithful=method.faithful, note=method.note)
            entry['methods'][method.label] = summary
        results[traj.name] = entry
        sims_by_case[traj.name] = (sims, kin)
    if make_figures and output is not None:
        _write_figures(sims_by_case, output)
    return {'cases': results, 'paper': PAPER}


def _write_figures(sims_by_case, output: Path) -> None:
    output.mkdir(parents=True, exist_ok=True)
    sims, _ = sims_by_case['2link_square']
    figures.planar_figure(sims, output / 'fig3_2link.png')
    for name, number in (('puma_A', 6), ('puma_B', 7), ('puma_C', 8)):
        sims, kin = sims_by_case[name]
        figures.puma_figure(sims, kin, output / f'fig{number}_{name}.png')
    sims, _ = sims_by_case['puma_C']
    figures.singular_values_figure(_by_label(sims, 'filtered'), output / 'fig9_sv_C.png')
    sims, _ = sims_by_case['puma_C_modified']
    figures.estimate_figure(_by_label(sims, 'filtered'), output / 'fig10_estimate_C_mod.png')
    figures.estimate_figure(
        _by_label(sims, 'default'), output / 'fig10_estimate_C_mod_default.png'
    )


def _by_label(sims, label):
    return next(s for s in sims if s.method == label)


def format_table(summary: dict) -> str:
    """Markdown table of every case and method."""
    rows = [
        '| case | method | window peak err % | window ∫err | path median err % | '
        'max ‖θ̇‖ | bound θ̇max·max‖ẋc‖ | max ‖θ̇‖/‖ẋc‖ (θ̇max) |',
        '|---|---|---|---|---|---|---|---|',
    ]
    for case, entry in summary['cases'].items():
        for label, m in entry['methods'].items():
            tag = '' if m['faithful'] else ' *'
            rows.append(
                f'| {case} | {label}{tag} | {m["peak_error_pct"]:.1f} | '
                f'{m["error_integral"]:.4g} | {m["path_median_error_pct"]:.1f} | '
                f'{m["max_qdot_norm"]:.4g} | {m["max_qdot_bound"]:.4g} | '
                f'{m["max_qdot_per_command"]:.4g} ({m["qdot_max"]:.4g}) |'
            )
    rows.append('')
    rows.append(
        "`*` = our variant, not the paper's text. Windows: "
        + '; '.join(
            f'{c}: {e["description"].split("window: ")[-1]}' for c, e in summary['cases'].items()
        )
    )
    return '\n'.join(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='reproduce_paper', description=__doc__.split('\n')[0])
    parser.add_argument(
        '--output',
        type=Path,
        default=Path('results/paper'),
        help='folder for the PNG figures (default: results/paper)',
    )
    parser.add_argument('--json', action='store_true', help='print one JSON object instead')
    parser.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    args = parser.parse_args(argv)
    summary = run_all(args.output, make_figures=not args.no_figures)
    if args.json:
        json.dump(summary, sys.stdout, indent=1)
        sys.stdout.write('\n')
    else:
        print(format_table(summary))
        print('\nThe paper reports:')
        for case, text in PAPER.items():
            print(f'  {case}: {text}')
        if not args.no_figures:
            print(f'\nFigures written to {args.output}/')
    return 0
