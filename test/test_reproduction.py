"""The section VI reproduction runs end to end and its figures obey the method's guarantees."""

import json
import math

import numpy as np
import pytest
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.solver import Solver, SolverConfig
from singular_filter.tools.reproduction import cli
from singular_filter.tools.reproduction.cases import PLANAR_QDOT_MAX
from singular_filter.tools.reproduction.metrics import summarise
from singular_filter.tools.reproduction.simulate import run
from singular_filter.tools.reproduction.trajectories import (
    L1_CM,
    L2_CM,
    planar_square,
    puma_a,
    puma_b,
    puma_c,
    puma_c_modified,
)


@pytest.fixture(scope='module')
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp('paper')
    return cli.run_all(out, make_figures=True), out


def test_every_case_and_method_reports_finite_figures(summary):
    """Each case has each method with finite peak error, integral and joint-speed figures."""
    result, _ = summary
    assert set(result['cases']) == {
        '2link_square',
        'puma_A',
        'puma_B',
        'puma_C',
        'puma_C_modified',
    }
    for entry in result['cases'].values():
        assert len(entry['methods']) >= 4
        for m in entry['methods'].values():
            for key in ('peak_error_pct', 'error_integral', 'max_qdot_norm', 'max_qdot_bound'):
                assert math.isfinite(m[key])


def test_constant_and_variable_damping_respect_the_joint_speed_bound(summary):
    """Eq. 10 and 14 bound ‖θ̇‖/‖ẋ_c‖ by θ̇_max on every interval of every case."""
    result, _ = summary
    for entry in result['cases'].values():
        for label in ('constant', 'variable'):
            m = entry['methods'][label]
            assert m['max_qdot_per_command'] <= m['qdot_max'] * (1 + 1e-6)


def test_corrected_filter_respects_the_bound_where_the_paper_scheme_does_not(summary):
    """With the same-cycle correction the filtered solver keeps the bound in every case."""
    result, _ = summary
    label = 'filtered, α per command + same-cycle correction'
    for entry in result['cases'].values():
        m = entry['methods'][label]
        assert m['bound_exceeded_intervals'] == 0


def test_defaults_keep_the_bound_on_every_interval_of_every_case(summary):
    """The library defaults and their k = 1, 2, 3 rows never exceed θ̇_max‖ẋ_c‖."""
    result, _ = summary
    for case, entry in result['cases'].items():
        for label in ('default', 'default, k = 1', 'default, k = 2', 'default, k = 3'):
            m = entry['methods'][label]
            assert m['bound_exceeded_intervals'] == 0, (case, label)
            assert m['max_qdot_per_command'] <= m['qdot_max'] * (1 + 1e-9)


def test_defaults_meet_the_issue_targets(summary):
    """2-link peak ≤ 2 % and integral ≤ 0.1 cm; modified C keeps ‖Ûᵀu_m‖ ≥ 0.99 to the end."""
    result, _ = summary
    planar = result['cases']['2link_square']['methods']['default']
    assert planar['peak_error_pct'] <= 2.0 and planar['error_integral'] <= 0.1
    mod_c = result['cases']['puma_C_modified']['methods']['default']
    assert mod_c['alignment_min_last_quarter'] >= 0.99
    # and the paper's scheme, run faithfully, does lose the estimate there
    paper = result['cases']['puma_C_modified']['methods']['filtered']
    assert paper['alignment_min_last_quarter'] < 0.9


def test_defaults_take_about_one_factorisation_per_cycle(summary):
    """The steady state is one factorisation; the guard re-factors in few cycles, at most 3."""
    result, _ = summary
    for entry in result['cases'].values():
        m = entry['methods']['default']
        assert m['factorisations_per_cycle_max'] <= 3
        assert m['factorisations_per_cycle_mean'] <= 1.25


def test_figures_are_written(summary):
    """Figures 3, 6-10 exist as non-empty PNG files."""
    _, out = summary
    for name in (
        'fig3_2link.png',
        'fig6_puma_A.png',
        'fig7_puma_B.png',
        'fig8_puma_C.png',
        'fig9_sv_C.png',
        'fig10_estimate_C_mod.png',
        'fig10_estimate_C_mod_default.png',
    ):
        data = (out / name).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 5000


def test_json_output_is_one_object(summary, capsys, monkeypatch):
    """--json prints a single JSON object with the per-method figures and the bound."""
    monkeypatch.setattr(cli, 'run_all', lambda *args, **kwargs: summary[0])  # computed once
    assert cli.main(['--json', '--no-figures']) == 0
    obj = json.loads(capsys.readouterr().out)
    keys = {
        'peak_error_pct',
        'error_integral',
        'bound_exceeded_intervals',
        'max_qdot_per_command',
        'qdot_max',
        'alignment_mean_last_quarter',
        'alignment_min_last_quarter',
    }
    for entry in obj['cases'].values():
        for label in ('filtered', 'default', 'default, k = 2', 'default, k = 3'):
            assert keys <= set(entry['methods'][label])


def test_square_geometry_matches_figure_2():
    """B and C lie 22.6 cm beyond reach, BC's midpoint exactly at reach, DA's at l1 − l2."""
    traj = planar_square()
    p = traj.positions
    reach = L1_CM + L2_CM
    assert np.linalg.norm(p[200, :2]) - reach == pytest.approx(22.6, abs=0.05)
    assert np.linalg.norm(p[300, :2]) == pytest.approx(reach)
    assert np.linalg.norm(p[700, :2]) == pytest.approx(L1_CM - L2_CM)
    assert np.allclose(np.diff(p, axis=0).__abs__().sum(axis=1), 1.0)  # 1 cm per interval


def test_puma_paths_have_the_paper_speeds_and_singular_midpoints():
    """A and B peak at 1.571 mm/interval, C at √2 mm; the midpoints are the singular poses."""
    kin = ArmKinematics.from_builtin('puma560')
    for make, speed in (
        (puma_a, 2 * math.pi * 0.05 / 200),
        (puma_b, math.pi * 0.1 / 200),
        (puma_c, math.sqrt(2) * 1e-3),
    ):
        traj = make(kin)
        steps = np.linalg.norm(np.diff(traj.positions, axis=0), axis=1)
        assert steps.max() == pytest.approx(speed, rel=1e-3)
        R, p = kin.forward(traj.q0)
        assert np.allclose(p, traj.positions[0], atol=1e-9)  # the arm starts on the path
    mod = puma_c_modified(kin)
    assert np.allclose(mod.positions[101:], mod.positions[100])


@pytest.mark.parametrize(
    'elbow_sign,kp,phase', [(-1.0, 0.1, 0.0), (1.0, 0.05, 0.5), (1.0, 0.2, 0.25)]
)
def test_two_link_default_is_robust_to_branch_gain_and_sampling(elbow_sign, kp, phase):
    """Other elbow branch, k_p 0.05-0.2, samples shifted: the bound holds, peak ≤ 3 %, ∫ ≤ 0.15."""
    config = SolverConfig(qdot_max=PLANAR_QDOT_MAX)
    traj = planar_square(elbow_sign=elbow_sign, phase=phase)
    sim = run(ArmKinematics.from_builtin('planar_2link'), traj, Solver(config), kp)
    m = summarise(sim, config.qdot_max)
    assert m['bound_exceeded_intervals'] == 0
    assert m['peak_error_pct'] <= 3.0 and m['error_integral'] <= 0.15  # the targets × 1.5
