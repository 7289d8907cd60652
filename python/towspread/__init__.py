"""towspread: how a carbon-fibre tow spreads over a spreader bar, simulated
with the Discrete Element Method, from Python.

The package drives the towspread library (the Rust code behind the
`towspread` command line) through the same code paths, so a run from
Python gives the command line's numbers bit for bit and writes the same
files::

    import towspread
    case = towspread.Case.default().set("setup.heights_mm", [5, 10])
    result = towspread.run(case)
    print(result.to_dataframe())          # the summary table
    p = result.at(10).particles()          # x_mm, y_mm, radius_um, ...
    ens = towspread.run(case, seeds=4)     # mean and sd per height

Units follow the output files: lengths in mm, radii in µm, forces and
tensions in N, stresses in MPa (docs/python.md, docs/outputs.md).
"""

from ._progress import RunWarning
from ._results import (
    ENSEMBLE_COLUMNS,
    TABLE_COLUMNS,
    EnsembleResult,
    FitResult,
    Height,
    RunResult,
    SweepResult,
)
from ._towspread import DEFAULT_CASE, Case, CaseError, InputError, RunError, __version__, wilson_width
from ._api import fit, run, sweep

__all__ = [
    "Case",
    "CaseError",
    "DEFAULT_CASE",
    "ENSEMBLE_COLUMNS",
    "EnsembleResult",
    "FitResult",
    "Height",
    "InputError",
    "RunError",
    "RunResult",
    "RunWarning",
    "SweepResult",
    "TABLE_COLUMNS",
    "__version__",
    "fit",
    "run",
    "sweep",
    "wilson_width",
]
