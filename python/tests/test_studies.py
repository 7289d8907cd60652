"""Ensembles, sweeps and fits: the command line's numbers, and their
statistics."""

import json

import numpy as np
import pytest

import towspread

from conftest import SMALL, run_cli


def test_an_ensemble_has_the_mean_and_sd_of_its_members(cli, small, tmp_path):
    e = towspread.run(small, seeds=3, progress=False, out=tmp_path / "py")
    assert isinstance(e, towspread.EnsembleResult)
    assert e.seeds == [1, 2, 3]  # model.seed = 1 and the ones after it
    assert [m.label for m in e] == [f"seed={s}" for s in e.seeds]
    spreads = np.array([m.spread_mm for m in e])  # members × heights
    assert spreads.shape == (3, 2)
    assert np.allclose(e.spread_mean_mm, spreads.mean(axis=0), rtol=1e-14)
    assert np.allclose(e.spread_sd_mm, spreads.std(axis=0, ddof=1), rtol=1e-12)
    assert (e.spread_sd_mm > 0).any()
    t = e.table()
    assert tuple(t) == towspread.ENSEMBLE_COLUMNS
    assert t["members"].tolist() == [3, 3] and t["members"].dtype == np.int64
    assert np.allclose(t["spread_min_mm"], spreads.min(axis=0)) and np.allclose(t["spread_max_mm"], spreads.max(axis=0))
    # The command line's ensemble: the same statistics, bit for bit.
    args = [f"--set={s}" for s in SMALL]
    run_cli(cli, "run", "--out", tmp_path / "cli", "--seeds", 3, "--quiet", *args)
    with open(tmp_path / "cli" / "summary.json", encoding="utf-8") as f:
        cli_summary = json.load(f)
    assert e.statistics == cli_summary["heights"]
    assert e.summary()["heights"] == cli_summary["heights"]
    assert (tmp_path / "py" / "ensemble.csv").read_bytes() == (tmp_path / "cli" / "ensemble.csv").read_bytes()
    for m in e:
        assert (m.out / "summary.json").is_file()


def test_one_seed_is_a_plain_run(small):
    r = towspread.run(small, seeds=1, progress=False)
    assert isinstance(r, towspread.RunResult)


def test_a_sweep_gives_each_values_own_run(small):
    s = towspread.sweep(small, {"model.particles": [40, 60]}, progress=False)
    assert isinstance(s, towspread.SweepResult)
    assert s.key == "model.particles" and s.values == ["40", "60"] and list(s) == ["40", "60"]
    # Each value's run is the run of the case with that value, bit for bit.
    alone = towspread.run(small.copy().set("model.particles", 40), progress=False)
    assert s["40"].spread_mm.tolist() == alone.spread_mm.tolist()
    assert s[40].label == "model.particles=40" and s[40].out == s.out / "model.particles=40"
    assert s[60].at(5)._raw["particles"]["x_mm"].shape == (60,)
    t = s.table()
    assert t["model.particles"].tolist() == ["40", "40", "60", "60"]
    assert t["spread_mm"].tolist() == s["40"].spread_mm.tolist() + s["60"].spread_mm.tolist()
    assert (s.out / "sweep.csv").is_file()
    with pytest.raises(KeyError):
        s[50]


def test_a_sweep_of_ensembles(small):
    s = towspread.sweep(small, {"setup.weight_g": [100, 300]}, seeds=2, progress=False)
    e = s[100]
    assert isinstance(e, towspread.EnsembleResult) and len(e) == 2
    assert e.out == s.out / "setup.weight_g=100" and (e.out / "ensemble.csv").is_file()
    t = s.table()
    assert t["setup.weight_g"].tolist() == ["100", "100", "300", "300"]
    assert t["members"].tolist() == [2, 2, 2, 2]


def test_a_sweep_refuses_what_the_case_file_would(small):
    with pytest.raises(towspread.CaseError, match="exactly one swept key"):
        towspread.sweep(small, {"model.particles": [40], "setup.weight_g": [100]}, progress=False)
    with pytest.raises(towspread.CaseError, match=r"sweep model.particles=-3"):
        towspread.sweep(small, {"model.particles": [40, -3]}, progress=False)


def test_a_fit_is_the_command_lines(cli, tmp_path):
    sets = ["model.particles=40"]
    measured = tmp_path / "m.csv"
    measured.write_text("h_mm,spread_mm,sd_mm\n10,1.6,0.05\n20,1.9,\n")
    case = towspread.Case.default(sets)
    f = towspread.fit(case, measured, "setup.weight_g", (100, 400), max_evaluations=4, progress=False, out=tmp_path / "py")
    run_cli(
        cli, "fit", "--measurements", measured, "--param", "setup.weight_g", "--range", 100, 400,
        "--max-evaluations", 4, "--out", tmp_path / "cli", *[f"--set={s}" for s in sets],
    )
    with open(tmp_path / "cli" / "fit.json", encoding="utf-8") as fh:
        expected = json.load(fh)
    assert f.value == expected["value"] and f.objective == expected["objective"]
    assert [e["spreads_mm"] for e in f.evaluations] == [e["spreads_mm"] for e in expected["evaluations"]]
    assert (tmp_path / "py" / "fit.csv").read_bytes() == (tmp_path / "cli" / "fit.csv").read_bytes()
    assert f.uncertainty is None  # a single run has no scatter
    assert [r["h_mm"] for r in f.residuals] == [10.0, 20.0]
    t = f.table()
    assert list(t) == ["setup.weight_g", "objective_mm2", "spread_mm_h10", "spread_mm_h20"]
    assert t["setup.weight_g"].shape == (len(f.evaluations),)
    # The measurements as rows give the same fit.
    rows = towspread.fit(case, [(10, 1.6, 0.05), (20, 1.9)], "setup.weight_g", (100, 400), max_evaluations=4, progress=False)
    assert rows.value == f.value and rows.summary()["value"] == f.value


def test_a_fit_with_seeds_has_an_uncertainty():
    case = towspread.Case.default(["model.particles=40"])
    f = towspread.fit(case, {"h_mm": [10, 20], "spread_mm": [1.6, 1.9]}, "setup.weight_g", (100, 400),
                      seeds=2, max_evaluations=3, progress=False)
    assert f.uncertainty is None or f.uncertainty >= 0
    assert all(len(e["standard_errors_mm"]) == 2 for e in f.evaluations)
    assert any(s > 0 for e in f.evaluations for s in e["standard_errors_mm"])
    with pytest.raises(towspread.InputError, match="LO < HI"):
        towspread.fit(case, [(10, 1.6)], "setup.weight_g", (400, 100), progress=False)
    with pytest.raises(towspread.InputError, match="spread_mm"):
        towspread.fit(case, [(10, -1.6)], "setup.weight_g", (100, 400), progress=False)


def test_a_case_with_its_own_sweep_runs_as_a_sweep():
    text = towspread.Case.default(SMALL).to_toml() + '\n[sweep]\n"model.particles" = [40, 50]\n'
    s = towspread.run(towspread.Case.from_toml(text, "swept"), progress=False)
    assert isinstance(s, towspread.SweepResult) and s.values == ["40", "50"]
    assert s[50][0].particles(frame=False)["x_mm"].shape == (50,)


def test_measurements_initial_state_and_report(root, small, tmp_path):
    measured = root / "data" / "thesis_desized_zc96.csv"
    case = small.copy().set("setup.heights_mm", [5, 10])
    r = towspread.run(case, progress=False, out=tmp_path / "first", measurements=measured, report=True)
    c = r.comparison
    assert c is not None and c["rows"][0]["h_mm"] == 10 and c["rows"][0]["model_mm"] == r.at(10).spread_mm
    assert (r.out / "report.html").is_file() and (r.out / "measurements.csv").is_file()
    # A run from the first one's equilibrium at 10 mm (`--initial`).
    start = r.out / "h_10mm" / "particles.csv"
    again = towspread.run(case, progress=False, initial=start)
    assert (again.out / "initial.csv").read_bytes() == start.read_bytes()
    assert again[0].particles(frame=False)["x_mm"].shape == (60,)
    assert towspread.run(small, progress=False).comparison is None
    # The ensemble's comparison comes with its result.
    e = towspread.run(case, seeds=2, progress=False, measurements=measured)
    assert e.comparison is not None and e.comparison["rows"][0]["model_sd_mm"] is not None


def test_a_sweep_of_ensembles_compares_each_value(root, small):
    measured = root / "data" / "thesis_desized_zc96.csv"
    case = small.copy().set("setup.heights_mm", [5, 10])
    s = towspread.sweep(case, {"setup.weight_g": [100, 300]}, seeds=2, progress=False, measurements=measured)
    for v in s:
        c = s[v].comparison
        assert c is not None and c["rows"][0]["model_mm"] == s[v].spread_mean_mm[1]
