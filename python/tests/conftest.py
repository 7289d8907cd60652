"""Shared fixtures: the repository, the command line built by cargo, small cases."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

import towspread

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture(scope="session")
def cli():
    """The `towspread` binary of this checkout (TOWSPREAD_CLI, or
    target/release/towspread, built with cargo when missing)."""
    given = os.environ.get("TOWSPREAD_CLI")
    if given:
        return Path(given)
    binary = ROOT / "target" / "release" / "towspread"
    if not binary.exists():
        cargo = shutil.which("cargo")
        assert cargo, "the command line is not built and there is no cargo to build it"
        subprocess.run([cargo, "build", "--release", "--locked", "-p", "towspread-cli"], cwd=ROOT, check=True)
    return binary


def run_cli(cli, *args, cwd=None, check=True):
    """Run the command line; its completed process (text output)."""
    p = subprocess.run([str(cli), *map(str, args)], cwd=cwd, capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"towspread {' '.join(map(str, args))} failed ({p.returncode}):\n{p.stderr}")
    return p


SMALL = ["model.particles=60", "setup.heights_mm=[5, 20]"]


@pytest.fixture
def small():
    """A cheap case: 60 particles, two heights (a few hundredths of a second)."""
    return towspread.Case.default(SMALL)
