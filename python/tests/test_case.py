"""towspread.Case: loaded, overridden and refused as the command line does."""

import copy

import numpy as np
import pytest

import towspread

from conftest import run_cli


def cli_error(cli, *args):
    """The message `towspread check …` refuses with (its `error: ` line)."""
    p = run_cli(cli, "check", *args, check=False)
    assert p.returncode == 2, p
    assert p.stderr.startswith("error: ")
    return p.stderr[len("error: ") :].rstrip("\n")


@pytest.mark.parametrize(
    "key, value, text",
    [
        ("model.partcles", 5, "5"),  # an unknown key
        ("model.particles", -5, "-5"),  # a value of the wrong type
        ("setup.weight_g", -1, "-1"),  # out of range
        ("setup.weight_g", -1.5, "-1.5"),
        ("solver.method", "bogus", "bogus"),  # not one of the allowed
        ("setup.heights_mm", [10, 5], "[10, 5]"),  # not increasing
        ("setup.heights_mm", "[5, 10", "[5, 10"),  # a str is taken as the shell passes it
        ("model", 5, "5"),  # not a table
    ],
)
def test_a_bad_value_raises_the_command_lines_message(cli, key, value, text):
    case = towspread.Case.default()
    with pytest.raises(towspread.CaseError) as e:
        case.set(key, value)
    assert str(e.value) == cli_error(cli, "--set", f"{key}={text}")
    # The message names the key (or the table it is in) and what is allowed.
    assert key.split(".")[-1] in str(e.value) or key in str(e.value)
    # A CaseError is a ValueError; the case is as it was.
    assert isinstance(e.value, ValueError) and isinstance(e.value, towspread.InputError)
    assert case == towspread.Case.default() and case.sets == []


def test_a_case_file_and_its_errors(cli, root, tmp_path):
    case = towspread.Case.from_file(root / "cases" / "fig4_22_twist.toml")
    assert case.origin.endswith("fig4_22_twist.toml") and case.sets == []
    assert case.name == case.get("name")
    bad = tmp_path / "bad.toml"
    bad.write_text('[setup]\nclamp_distance_mm = 96.2\nbar_radius_mm = 100\nweight_g = 200\nheights_mm = [5]\n')
    with pytest.raises(towspread.CaseError) as e:
        towspread.Case.from_file(bad)
    assert str(e.value) == cli_error(cli, bad)
    missing = tmp_path / "missing.toml"
    with pytest.raises(towspread.CaseError) as e:
        towspread.Case.from_file(missing)
    assert str(e.value) == cli_error(cli, missing)


def test_set_takes_python_values_and_command_line_text():
    case = towspread.Case.default()
    same = case.set("model.particles", 100)
    assert same is case and case.particles == 100
    case.set("setup.heights_mm", [5, 12.5]).set("solver.method", "damped")
    assert case.heights_mm == [5.0, 12.5] and case.get("solver.method") == "damped"
    case.set("setup.heights_mm", "[6, 7]")  # as --set setup.heights_mm=[6, 7]
    assert case.heights_mm == [6.0, 7.0]
    case.set("setup.heights_mm", np.array([5.0, 10.0]))
    case.set("model.seed", np.int64(7))
    case.set("output.plots", False)
    assert case.get("model.seed") == 7 and case.get("output.plots") is False
    assert case.sets == [
        "model.particles=100",
        "setup.heights_mm=[5, 12.5]",
        "solver.method=damped",
        "setup.heights_mm=[6, 7]",
        "setup.heights_mm=[5.0, 10.0]",
        "model.seed=7",
        "output.plots=false",
    ]
    # The same case as the command line's arguments build.
    assert case == towspread.Case.default(case.sets)
    with pytest.raises(TypeError):
        case.set("model.seed", object())
    with pytest.raises(KeyError):
        case.get("model.nothing")


def test_copies_and_text():
    case = towspread.Case.default()
    other = case.copy().set("model.particles", 80)
    assert case.particles == 500 and other.particles == 80
    assert copy.deepcopy(other) == other and copy.copy(other) is not other
    assert "particles = 80" in other.to_toml()
    again = towspread.Case.from_toml(other.to_toml(), "copy")
    assert again == other and again.origin == "copy"
    assert other.to_dict()["model"]["particles"] == 80
    assert towspread.Case.from_toml(towspread.DEFAULT_CASE) == case
    assert "built-in default case" in repr(case)


def test_a_case_pickles():
    import pickle

    case = towspread.Case.default(["model.particles=70"]).set("setup.heights_mm", [5])
    again = pickle.loads(pickle.dumps(case))
    assert again == case and again.sets == case.sets and again.origin == case.origin
    assert type(again).__module__ == "towspread" and isinstance(again, towspread.Case)
