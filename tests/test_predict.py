"""Specification of ``pipeline predict`` (pipeline.predict)."""

import argparse
import csv
import json
import math

import numpy as np
import pytest

from pipeline import predict
from pipeline.model import crawling as cr


def run(argv, capsys):
    parser = argparse.ArgumentParser()
    predict.add_arguments(parser)
    code = predict.main(parser.parse_args(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_json_reports_the_solver_speed_traction_magnitude_and_work(capsys):
    code, out, _ = run(["--json", "--gamma", "0.05"], capsys)
    assert code == 0
    res = json.loads(out)
    w = cr.solve_traveling_wave(cr.CrawlingParameters(gamma=0.05))
    assert res["V"] == pytest.approx(w.V, abs=1e-14)  # same solver, same discretisation
    assert res["I"] == pytest.approx(w.I, rel=1e-12) and res["W"] == pytest.approx(w.W, rel=1e-12)


def test_gamma_inf_gives_the_limit(capsys):
    code, out, _ = run(["--json", "--gamma", "inf", "--epsilon", "1e3"], capsys)
    assert code == 0
    res = json.loads(out)
    assert res["gamma"] == "inf"
    assert res["V"] == pytest.approx(1.5 + 0.25, abs=1e-6)  # V -> Vm + dV/4 for large eps


def test_dimensional_parameters_are_converted_both_ways(capsys):
    code, out, _ = run(["--json", "--v-plus-um-per-s", "0.4", "--v-minus-um-per-s", "0.1"], capsys)
    assert code == 0
    res = json.loads(out)
    # Table 1 otherwise: velocity scale chi c0 L / (2 eta) = 0.25 um/s
    assert res["delta_v"] == pytest.approx(0.3 / 0.25) and res["vm"] == pytest.approx(0.25 / 0.25)
    assert res["V_um_per_s"] == pytest.approx(res["V"] * 0.25, rel=1e-12)


def test_mixing_dimensional_and_dimensionless_parameters_is_an_error(capsys):
    code, _, err = run(["--alpha", "0.2", "--xi-kpa-s-per-um", "5"], capsys)
    assert code == 2 and "not both" in err


def test_invalid_parameter_is_reported_by_name(capsys):
    code, _, err = run(["--epsilon", "-1"], capsys)
    assert code == 2 and "epsilon" in err


def test_scan_writes_a_csv_and_a_plot(tmp_path, capsys):
    code, _, _ = run(["--scan", "gamma=1e-3:1e-1:12", "--out", str(tmp_path)], capsys)
    assert code == 0
    rows = list(csv.DictReader(open(tmp_path / "scan_gamma.csv")))
    assert len(rows) == 12
    g = np.array([float(r["gamma"]) for r in rows])
    np.testing.assert_allclose(g, np.logspace(-3, -1, 12), rtol=1e-12)
    V = np.array([float(r["V"]) for r in rows])
    assert np.all(np.isfinite(V)) and np.all(np.abs(V - 1.5) < 0.1)
    assert (tmp_path / "scan_gamma.png").stat().st_size > 1000


def test_bad_scan_specification_is_an_error(capsys):
    code, _, err = run(["--scan", "stiffness=1:2:3"], capsys)
    assert code == 2 and "stiffness" in err
    code, _, err = run(["--scan", "gamma=1:2"], capsys)
    assert code == 2 and "NAME=START:STOP:NUM" in err


def test_profiles_include_the_displacement_off_the_cell(tmp_path, capsys):
    code, _, _ = run(["--out", str(tmp_path)], capsys)
    assert code == 0
    rows = list(csv.DictReader(open(tmp_path / "profiles.csv")))
    x = np.array([float(r["x"]) for r in rows])
    u = np.array([float(r["displacement_u"]) for r in rows])
    assert x.min() < -2 and x.max() > 2 and np.all(np.diff(x) > 0)
    assert np.all(np.isfinite(u))
    outside = np.abs(x) > 1
    f = np.array([float(r["traction_f"]) for r in rows])
    assert np.all(f[outside] == 0)


def test_exponential_kernel_option(capsys):
    code, out, _ = run(["--json", "--kernel", "exponential"], capsys)
    assert code == 0
    res = json.loads(out)
    assert res["kernel"] == "exponential" and math.isfinite(res["V"])


def test_branch_search_reports_motile_waves_of_a_symmetric_cell(capsys):
    code, out, _ = run(["--json", "--branch", "--vm", "0", "--scan", "gamma=5:20:3"], capsys)
    assert code == 0
    res = json.loads(out)
    # soft substrates: a motile wave with V > 0 coexists with the static one;
    # at gamma = 5 there are three (issue 13)
    assert all(len(v) >= 1 for v in res["V"])
    assert all(0 < max(v) < 1 for v in res["V"])
    assert len(res["V"][0]) == 3 and res["stability"] == "not computed"
    assert [round(f["gamma"], 2) for f in res["folds"]] == [2.08, 26.66]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--branch", "--vm", "1.5"], "Vm = 0"),
        (["--branch", "--gamma", "5"], "--scan gamma"),
        (["--branch", "--kernel", "exponential"], "elastic"),
        (["--scan", "gamma=1e-3:1:5", "--gamma", "0.1"], "both given"),
        (["--modes", "100000"], "between 2 and"),
        (["--scan", "gamma=1e-3:1:1000000"], "at most"),
        (["--tol", "0"], "--tol"),
        (["--kernel", "exponential", "--modes", "40"], "elastic kernel only"),
    ],
)
def test_every_option_is_used_or_refused_clearly(argv, message, capsys):
    code, _, err = run(argv, capsys)
    assert code == 2 and message in err


def test_trivial_answers_say_why(capsys):
    code, out, _ = run(["--json", "--delta-v", "0"], capsys)
    res = json.loads(out)
    assert code == 0 and res["V"] == 1.5 and res["I"] == 0 and res["W"] == 0
    assert "treadmilling" in res["trivial"]
    code, out, _ = run(["--delta-v", "0"], capsys)
    assert "I = W = 0" in out


def test_json_reports_the_error_estimate_and_si_units(capsys):
    code, out, _ = run(
        ["--json", "--xi-pa-s-per-m", "1e10", "--v-plus-um-per-s", "0.4", "--v-minus-um-per-s", "0.1"], capsys
    )
    assert code == 0
    res = json.loads(out)
    assert res["si"]["xi_pa_s_per_m"] == pytest.approx(1e10)  # 10 kPa s/um
    assert res["si"]["V_m_per_s"] == pytest.approx(res["V_um_per_s"] * 1e-6, rel=1e-12)
    assert 0 <= res["V_error"] < 1e-9 and res["tol"] == 1e-10


def test_out_refuses_a_users_non_empty_folder_and_leaves_it_as_it_was(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    code, _, err = run(["--out", str(tmp_path)], capsys)
    assert code == 2 and "not made by pipeline" in err and "--force" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
    code, _, _ = run(["--out", str(tmp_path), "--force"], capsys)
    assert code == 0 and (tmp_path / "profiles.csv").exists() and (tmp_path / "notes.txt").read_text() == "mine"
