"""The default case from Python gives the command line's numbers bit for
bit, and writes the same files."""

import json
import math

import numpy as np
import pytest

import towspread

from conftest import run_cli

# What differs between two runs of one case: the wall times.
TIMES = {"seconds", "timing"}


def _without_times(v):
    if isinstance(v, dict):
        return {k: _without_times(x) for k, x in v.items() if k not in TIMES}
    if isinstance(v, list):
        return [_without_times(x) for x in v]
    return v


@pytest.fixture(scope="module")
def both(cli, tmp_path_factory):
    """The built-in default case run by the command line and by Python."""
    base = tmp_path_factory.mktemp("parity")
    run_cli(cli, "run", "--out", base / "cli", "--quiet")
    result = towspread.run(towspread.Case.default(), progress=False, out=base / "py")
    with open(base / "cli" / "summary.json", encoding="utf-8") as f:
        summary = json.load(f)
    return base, summary, result


def test_the_spreads_are_the_command_lines_bit_for_bit(both):
    _, summary, result = both
    cli = summary["results"]
    assert len(cli) == len(result) == 4
    for name in ("h_mm", "spread_mm", "spread95_mm", "spread99_mm", "thickness_mm", "wilson_mm", "max_residual"):
        expected = np.array([r[name] for r in cli])
        got = result.table()[name]
        assert got.dtype == np.float64
        # Exactly equal: the same library code, the same bits.
        assert got.tolist() == expected.tolist(), name
    assert result.table()["iterations"].tolist() == [r["iterations"] for r in cli]
    assert [h.spread_mm for h in result] == [r["spread_mm"] for r in cli]


def test_every_height_result_and_the_protocol_are_the_same(both):
    _, summary, result = both
    assert [_without_times(h.result) for h in result] == _without_times(summary["results"])
    assert _without_times(result.settled) == _without_times(summary["settled"])
    assert result.protocol == summary["protocol"]
    assert result.summary()["case"] == summary["case"]
    assert _without_times(result.summary()) == _without_times(summary)


def test_the_files_are_the_same(both):
    base, _, result = both
    cli, py = base / "cli", base / "py"
    names = sorted(p.relative_to(cli).as_posix() for p in cli.rglob("*") if p.is_file())
    assert names == sorted(p.relative_to(py).as_posix() for p in py.rglob("*") if p.is_file())
    # The tables of the equilibria are the same bytes (spread.csv, the
    # pictures and the checkpoint hold wall times).
    for name in names:
        if name.endswith(("particles.csv", "fields.csv", "cg.csv", "history.csv")) or name == "case.toml":
            assert (cli / name).read_bytes() == (py / name).read_bytes(), name


def test_save_writes_the_same_files(both, tmp_path):
    base, _, result = both
    temporary = towspread.run(towspread.Case.default(["setup.heights_mm=[5]"]), progress=False)
    saved = temporary.save(tmp_path / "saved")
    assert (saved / "summary.json").is_file() and (saved / "h_5mm" / "particles.csv").is_file()
    listed = lambda d: sorted(p.relative_to(d).as_posix() for p in d.rglob("*") if p.is_file())  # noqa: E731
    assert listed(saved) == listed(temporary.out)
    expected = {"case.toml", "checkpoint.bin", "spread.csv", "summary.json", "tow.pvd", "spread_vs_h.svg", "spread_vs_h.png"}
    assert expected <= set(listed(saved))
    # The temporary folder goes with the result.
    out = temporary.out
    del temporary
    import gc

    gc.collect()
    assert not out.exists()


def test_wilson_width_is_the_command_lines(cli):
    p = run_cli(cli, "wilson", "--area-mm2", "0.108", "--height-mm", "10")
    w = float(p.stdout.split("\n")[1].split()[1])
    assert round(towspread.wilson_width(0.108, 10.0), 4) == w
    assert math.isclose(towspread.wilson_width(0.108, 10.0), (12 * 0.108 * 10) ** (1 / 3), rel_tol=1e-12)
    with pytest.raises(towspread.InputError, match="area-mm2"):
        towspread.wilson_width(-1.0, 10.0)
