"""A run's arrays: their shapes, dtypes and units, against the files and
the summary."""

import csv

import numpy as np
import pytest

import towspread


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    case = towspread.Case.default(["model.particles=60", "setup.heights_mm=[5, 20]"])
    return towspread.run(case, progress=False, out=tmp_path_factory.mktemp("small") / "run")


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: [r[k] for r in rows] for k in rows[0]}


def test_the_summary_table(result):
    t = result.table()
    assert tuple(t) == towspread.TABLE_COLUMNS
    for name, values in t.items():
        assert values.shape == (2,), name
    assert t["h_mm"].tolist() == [5.0, 20.0]
    assert t["iterations"].dtype == np.int64 and t["contacts"].dtype == np.int64
    assert t["converged"].dtype == np.bool_ and t["converged"].all()
    assert t["spread_mm"].dtype == np.float64
    assert (t["spread95_mm"] <= t["spread_mm"]).all()
    assert result.spread_mm.tolist() == t["spread_mm"].tolist()
    assert result.at(20).spread_mm == t["spread_mm"][1] == result[1].spread_mm
    with pytest.raises(KeyError):
        result.at(7)
    # spread.csv has the same rows.
    csv_rows = read_csv(result.out / "spread.csv")
    assert [float(v) for v in csv_rows["h_mm"]] == t["h_mm"].tolist()
    assert np.allclose([float(v) for v in csv_rows["spread_mm"]], t["spread_mm"], rtol=0, atol=1e-6)
    assert result.solver == "fire" and result.label == ""


def test_the_particles_in_their_units(result):
    for h in result:
        p = h.particles(frame=False)
        assert list(p) == ["x_mm", "y_mm", "radius_um", "fx_n", "fy_n", "tension_n", "contacts"]
        for name, values in p.items():
            assert values.shape == (60,), name
            assert values.dtype == (np.int64 if name == "contacts" else np.float64), name
        # mm and µm: the spread and the thickness from the particles.
        a_mm = p["radius_um"] * 1e-3
        assert np.isclose((p["x_mm"] + a_mm).max() - (p["x_mm"] - a_mm).min(), h.spread_mm, rtol=1e-12)
        assert np.isclose((p["y_mm"] + a_mm).max(), h.thickness_mm, rtol=1e-12)
        assert np.isclose(p["radius_um"].mean(), result.protocol["particle_radius_um"], rtol=1e-9)
        # N: every particle's tension is the case's (200 g per side, 60 particles).
        assert np.allclose(p["tension_n"], 0.2 * 9.81 / 60, rtol=1e-3)
        # At equilibrium: the residual forces are small against the tension.
        assert np.abs(p["fx_n"]).max() < 0.01 * p["tension_n"].max()
        # particles.csv holds the same numbers, rounded.
        f = read_csv(result.out / f"h_{h.h_mm:g}mm" / "particles.csv")
        for name in ("x_mm", "y_mm", "radius_um", "tension_n"):
            assert np.allclose([float(v) for v in f[name]], p[name], rtol=1e-6, atol=0), name
        assert [int(v) for v in f["contacts"]] == p["contacts"].tolist()


def test_the_fields_history_and_grid(result):
    h = result.at(5)
    f = h.fields(frame=False)
    assert f["id"].tolist() == list(range(60))
    assert f["cell"].dtype.kind == "U" and set(f["cell"]) <= {"ok", "unbounded", "open"}
    assert f["on_bar"].dtype == np.bool_ and f["on_bar"].any()
    ok = f["cell"] == "ok"
    assert ok.any() and np.isfinite(f["nu"][ok]).all() and np.isnan(f["nu"][~ok]).all()
    assert ((f["nu"][ok] > 0) & (f["nu"][ok] < 1)).all()
    assert np.array_equal(f["x_mm"], h.particles(frame=False)["x_mm"])
    # The summary's mean volume fraction is the mean over the "ok" cells.
    assert np.isclose(f["nu"][ok].mean(), h.result["fields"]["volume_fraction_mean"], rtol=1e-12)
    g = h.coarse(frame=False)
    ny, nx = h.coarse_shape
    assert all(v.shape == (ny * nx,) for v in g.values())
    assert np.all(np.diff(g["x_mm"].reshape(ny, nx), axis=1) > 0)
    hist = h.history(frame=False)
    assert hist["iteration"].dtype == np.int64 and np.all(np.diff(hist["iteration"]) > 0)
    assert np.isnan(hist["energy_ratio"]).all()  # FIRE has none
    assert np.isclose(hist["spread_mm"][-1], h.spread_mm, rtol=1e-3)


def test_without_fields():
    case = towspread.Case.default(["model.particles=40", "setup.heights_mm=[5]", "output.fields=false"])
    h = towspread.run(case, progress=False)[0]
    assert h.fields() is None and h.coarse() is None and h.coarse_shape is None


def test_dataframes(result):
    pd = pytest.importorskip("pandas")
    df = result.to_dataframe()
    assert isinstance(df, pd.DataFrame) and list(df.columns) == list(towspread.TABLE_COLUMNS)
    assert df["spread_mm"].tolist() == result.spread_mm.tolist()
    p = result[0].particles()  # a DataFrame when pandas is installed
    assert isinstance(p, pd.DataFrame) and p.shape == (60, 7)
    assert isinstance(result[0].fields(), pd.DataFrame)
    assert isinstance(result[0].particles(frame=False), dict)


def test_a_height_that_does_not_converge_warns():
    # 50 steps allowed: the height does not converge, a warning says so.
    case = towspread.Case.default(["model.particles=40", "setup.heights_mm=[5]", "solver.max_steps=50"])
    with pytest.warns(towspread.RunWarning, match="did not converge"):
        r = towspread.run(case, progress=False)
    assert not r[0].converged


def test_bad_input_to_run(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("")
    with pytest.raises(towspread.InputError, match="is not a directory"):
        towspread.run(towspread.Case.default(), out=f, progress=False)
    with pytest.raises(towspread.InputError, match="measurements"):
        towspread.run(towspread.Case.default(), measurements=tmp_path / "none.csv", progress=False)
    with pytest.raises(ValueError):
        towspread.run(towspread.Case.default(), seeds=-1, progress=False)


def test_a_run_that_cannot_write_raises_run_error(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("")
    case = towspread.Case.default(["model.particles=40", "setup.heights_mm=[5]"])
    with pytest.raises(towspread.RunError, match="cannot create output directory"):
        towspread.run(case, out=f / "below", progress=False)
