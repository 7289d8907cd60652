"""The results of `run`, `sweep` and `fit`: the numbers of the command
line's tables and files, held in memory, with the run's folder beside them."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from ._towspread import Case

#: The columns of `spread.csv` (the command line's summary table has h,
#: β, spread, spread95, Wilson, thickness, iterations, conv, max resid and
#: time of them), one value per height.
TABLE_COLUMNS = (
    "h_mm",
    "beta_deg",
    "spread_mm",
    "spread95_mm",
    "spread99_mm",
    "thickness_mm",
    "layers",
    "wilson_mm",
    "contacts",
    "iterations",
    "converged",
    "max_residual",
    "max_overlap",
    "seconds",
)

#: The columns of `ensemble.csv`, one value per height.
ENSEMBLE_COLUMNS = (
    "h_mm",
    "members",
    "converged",
    "spread_mean_mm",
    "spread_sd_mm",
    "spread_min_mm",
    "spread_max_mm",
    "spread95_mean_mm",
    "spread95_sd_mm",
    "thickness_mean_mm",
    "thickness_sd_mm",
    "wilson_mm",
)

_INTEGER = {"contacts", "iterations", "members"}
_BOOLEAN = {"converged"}

Frame = Any  # a pandas.DataFrame, where pandas is installed


def _pandas() -> Any:
    try:
        import pandas
    except ImportError as e:
        raise ImportError("this needs pandas: pip install pandas") from e
    return pandas


def _has_pandas() -> bool:
    try:
        import pandas  # noqa: F401
    except ImportError:
        return False
    return True


def _columns(raw: Mapping[str, Any], frame: Optional[bool]) -> Union[Dict[str, np.ndarray], Frame]:
    """Named columns as a dict of arrays, or a DataFrame (frame=True; None:
    when pandas is installed)."""
    columns = {k: v if isinstance(v, np.ndarray) else np.asarray(v, dtype=str) for k, v in raw.items()}
    if frame is None:
        frame = _has_pandas()
    if frame:
        return _pandas().DataFrame(columns)
    return columns


def _number(v: Any) -> float:
    """A JSON number (None where the library wrote null: not finite)."""
    return math.nan if v is None else float(v)


def _column(name: str, values: Sequence[Any]) -> np.ndarray:
    if name in _BOOLEAN:
        return np.asarray(values, dtype=bool)
    if name in _INTEGER:
        return np.asarray(values, dtype=np.int64)
    return np.asarray([_number(v) for v in values], dtype=np.float64)


def _copy_tree(source: Path, target: Union[str, "Path"]) -> Path:
    target = Path(target)
    if target.exists() and not target.is_dir():
        raise FileExistsError(f"{target} exists and is not a folder")
    if target.resolve() != source.resolve():
        shutil.copytree(source, target, dirs_exist_ok=True)
    return target


class Height:
    """One finished height of one run: its result (the object of
    `summary.json`'s `results[]`), its particles, relaxation history and
    continuum fields. Lengths in mm (x_mm, y_mm), radii in µm, forces and
    tensions in N, stresses and pressures in MPa, as in the CSV files of
    the same names (docs/outputs.md, docs/fields.md)."""

    def __init__(self, raw: Mapping[str, Any]) -> None:
        self._raw = raw
        #: Everything `summary.json` has for this height.
        self.result: Dict[str, Any] = raw["result"]

    # The numbers of the summary table.
    @property
    def h_mm(self) -> float:
        """Height h, mm."""
        return float(self.result["h_mm"])

    @property
    def beta_deg(self) -> float:
        """Half wrap angle β, degrees."""
        return _number(self.result["beta_deg"])

    @property
    def spread_mm(self) -> float:
        """Spread w = max(x + a) − min(x − a), mm."""
        return _number(self.result["spread_mm"])

    @property
    def spread95_mm(self) -> float:
        """Narrowest width holding 95 % of the particles' disks, mm."""
        return _number(self.result["spread95_mm"])

    @property
    def spread99_mm(self) -> float:
        """Narrowest width holding 99 % of the particles' disks, mm."""
        return _number(self.result["spread99_mm"])

    @property
    def thickness_mm(self) -> float:
        """Thickness max(y + a), mm."""
        return _number(self.result["thickness_mm"])

    @property
    def wilson_mm(self) -> float:
        """Wilson's width (12 A h)^(1/3), mm."""
        return _number(self.result["wilson_mm"])

    @property
    def iterations(self) -> int:
        """Relaxer iterations of the height."""
        return int(self.result["iterations"])

    @property
    def converged(self) -> bool:
        """Whether the relaxer met its tolerance within solver.max_steps."""
        return bool(self.result["converged"])

    @property
    def max_residual(self) -> float:
        """Largest static residual force over the mean external load per particle."""
        return _number(self.result["max_residual"])

    @property
    def seconds(self) -> float:
        """Wall time of the height, s."""
        return _number(self.result["seconds"])

    def particles(self, frame: Optional[bool] = None) -> Union[Dict[str, np.ndarray], Frame]:
        """The particles at equilibrium, in filament order (`particles.csv`
        at full precision): x_mm, y_mm (centre, mm; y above the bar
        surface), radius_um (µm), fx_n, fy_n (net static force, N),
        tension_n (N) as float64, contacts (particle and bar contacts) as
        int64; each of shape (particles,). A DataFrame when pandas is
        installed (or frame=True), else a dict of NumPy arrays."""
        return _columns(self._raw["particles"], frame)

    def history(self, frame: Optional[bool] = None) -> Union[Dict[str, np.ndarray], Frame]:
        """The relaxation's history (`history.csv`): iteration (int64),
        spread_mm, energy_ratio (NaN for FIRE), residual (float64)."""
        return _columns(self._raw["history"], frame)

    def fields(self, frame: Optional[bool] = None) -> Union[None, Dict[str, np.ndarray], Frame]:
        """The Voronoi fields per particle (`fields.csv`, docs/fields.md):
        id, contacts (int64), on_bar (bool), cell (str: ok, unbounded,
        open), x_mm, y_mm, radius_um, tension_n, cell_area_um2, nu,
        sxx_mpa, syy_mpa, txy_mpa, s1_mpa, s2_mpa, angle_deg, p_mpa,
        dev_xx_mpa, dev_yy_mpa (float64, NaN where the cell is left out);
        None when the case has `output.fields = false`."""
        raw = self._raw["fields"]
        return None if raw is None else _columns(raw, frame)

    def coarse(self, frame: Optional[bool] = None) -> Union[None, Dict[str, np.ndarray], Frame]:
        """The coarse-grained fields on the grid (`cg.csv`): x_mm, y_mm,
        nu, sxx_mpa, syy_mpa, txy_mpa, s1_mpa, s2_mpa, p_mpa, one value
        per grid point, x fastest (reshape to `coarse_shape`); None
        without fields."""
        raw = self._raw["coarse"]
        return None if raw is None else _columns(raw, frame)

    @property
    def coarse_shape(self) -> Optional[Tuple[int, int]]:
        """(ny, nx) of the coarse-graining grid (None without fields)."""
        s = self._raw["coarse_shape"]
        return None if s is None else (int(s[0]), int(s[1]))

    def __repr__(self) -> str:
        return (
            f"Height(h_mm={self.h_mm}, spread_mm={self.spread_mm:.4f}, "
            f"spread95_mm={self.spread95_mm:.4f}, thickness_mm={self.thickness_mm:.4f}, "
            f"iterations={self.iterations}, converged={self.converged})"
        )


class _Folder:
    """A result whose files lie in a folder (a temporary one, removed with
    the result, unless the run was given `out`)."""

    out: Path
    _keep: Any

    def save(self, target: Union[str, Path]) -> Path:
        """Copy the run's files (exactly what `towspread run` writes) into
        `target` (created; files there of the same names are replaced);
        returns it."""
        return _copy_tree(self.out, target)

    def summary(self) -> Dict[str, Any]:
        """`summary.json` as written."""
        with open(self.out / "summary.json", encoding="utf-8") as f:
            summary: Dict[str, Any] = json.load(f)
        return summary


class RunResult(_Folder):
    """One run of a case: every height in order, the settling stage, the
    protocol (`summary.json`'s) and the run's folder."""

    def __init__(self, raw: Mapping[str, Any], case: Case, out: Path, keep: Any, label: str = "") -> None:
        #: The case given to the run (for an ensemble's member or a sweep's
        #: value, the ensemble's or the sweep's case).
        self.case = case
        #: The run's folder.
        self.out = out
        #: "" for a case's own run, `seed=<s>` for an ensemble's member,
        #: `key=value` (`/seed=<s>`) for a sweep's.
        self.label = label
        #: `summary.json`'s `protocol` (relaxer, numerics, parameters).
        self.protocol: Dict[str, Any] = raw["protocol"] or {}
        #: The settling stage's result (as a height's `result`).
        self.settled: Optional[Dict[str, Any]] = raw["settled"]
        #: The finished heights, in order.
        self.heights: List[Height] = [Height(h) for h in raw["heights"]]
        #: Why the run failed (a member of an ensemble or sweep), or None.
        self.error: Optional[str] = raw["error"]
        self._keep = keep

    @property
    def solver(self) -> str:
        """The protocol that made these numbers: fire, damped or damped_then_fire."""
        return str(self.protocol.get("solver", ""))

    @property
    def comparison(self) -> Optional[Dict[str, Any]]:
        """The comparison with the measurements given to the run
        (`summary.json`'s `measurements`: source, rows with the deviation
        per measured height, mean absolute % error), or None."""
        c: Optional[Dict[str, Any]] = self.summary().get("measurements")
        return c

    def __len__(self) -> int:
        return len(self.heights)

    def __iter__(self) -> Iterator[Height]:
        return iter(self.heights)

    def __getitem__(self, k: int) -> Height:
        return self.heights[k]

    def at(self, h_mm: float) -> Height:
        """The height h (mm) of the case."""
        for h in self.heights:
            if abs(h.h_mm - h_mm) <= 1e-9 * max(1.0, abs(h_mm)):
                return h
        raise KeyError(f"no height h = {h_mm} mm (the run has {[h.h_mm for h in self.heights]})")

    def table(self) -> Dict[str, np.ndarray]:
        """The summary table, one row per height (the columns of
        `spread.csv`, `TABLE_COLUMNS`): float64 but contacts and
        iterations (int64) and converged (bool)."""
        return {c: _column(c, [h.result[c] for h in self.heights]) for c in TABLE_COLUMNS}

    def to_dataframe(self) -> Frame:
        """The summary table as a pandas DataFrame."""
        return _pandas().DataFrame(self.table())

    # The table's columns, as arrays over the heights.
    @property
    def h_mm(self) -> np.ndarray:
        """Heights, mm."""
        return self.table()["h_mm"]

    @property
    def spread_mm(self) -> np.ndarray:
        """Spread per height, mm."""
        return self.table()["spread_mm"]

    @property
    def spread95_mm(self) -> np.ndarray:
        """95 % width per height, mm."""
        return self.table()["spread95_mm"]

    @property
    def thickness_mm(self) -> np.ndarray:
        """Thickness per height, mm."""
        return self.table()["thickness_mm"]

    @property
    def wilson_mm(self) -> np.ndarray:
        """Wilson's width per height, mm."""
        return self.table()["wilson_mm"]

    @property
    def iterations(self) -> np.ndarray:
        """Relaxer iterations per height."""
        return self.table()["iterations"]

    def __repr__(self) -> str:
        label = f" {self.label}" if self.label else ""
        spreads = ", ".join(f"{h.h_mm:g} mm: {h.spread_mm:.4f}" for h in self.heights)
        return f"RunResult({self.case.name!r}{label}, solver {self.solver}, spread mm {{{spreads}}})"


class EnsembleResult(_Folder):
    """An ensemble: the case with several seeds, its statistics per height
    over the members (mean, sd with n − 1, min, max of spread, 95 % width
    and thickness) and each member's run."""

    def __init__(
        self,
        statistics: List[Dict[str, Any]],
        members: List[RunResult],
        case: Case,
        out: Path,
        keep: Any,
        seeds: Sequence[int],
        comparison: Optional[Dict[str, Any]] = None,
        failures: Sequence[str] = (),
        label: str = "",
    ) -> None:
        #: The case run (its `ensemble.seeds` > 1).
        self.case = case
        #: The ensemble's folder.
        self.out = out
        #: The seeds (model.seed and the ones after it).
        self.seeds: List[int] = list(seeds)
        #: The finished members, in seed order.
        self.members: List[RunResult] = members
        #: Per height: h_mm, members, converged, and spread_mm,
        #: spread95_mm, thickness_mm each a dict of mean, sd, min, max (as
        #: `summary.json`'s `heights`), wilson_mm.
        self.statistics: List[Dict[str, Any]] = statistics
        self._comparison = comparison
        #: "seed=<s>: why" of each member that failed.
        self.failures: List[str] = list(failures)
        #: `key=value` of a sweep's value ("" otherwise).
        self.label = label
        self._keep = keep

    @property
    def comparison(self) -> Optional[Dict[str, Any]]:
        """The mean's comparison with the measurements given (each row with
        the seeds' sd, `model_sd_mm`), or None."""
        if self._comparison is not None:
            return self._comparison
        c: Optional[Dict[str, Any]] = self.summary().get("measurements")
        return c

    def table(self) -> Dict[str, np.ndarray]:
        """The statistics per height (the columns of `ensemble.csv`,
        `ENSEMBLE_COLUMNS`): float64 but members and converged (int64)."""
        rows = []
        for s in self.statistics:
            rows.append(
                {
                    "h_mm": s["h_mm"],
                    "members": s["members"],
                    "converged": s["converged"],
                    "spread_mean_mm": s["spread_mm"]["mean"],
                    "spread_sd_mm": s["spread_mm"]["sd"],
                    "spread_min_mm": s["spread_mm"]["min"],
                    "spread_max_mm": s["spread_mm"]["max"],
                    "spread95_mean_mm": s["spread95_mm"]["mean"],
                    "spread95_sd_mm": s["spread95_mm"]["sd"],
                    "thickness_mean_mm": s["thickness_mm"]["mean"],
                    "thickness_sd_mm": s["thickness_mm"]["sd"],
                    "wilson_mm": s["wilson_mm"],
                }
            )
        out = {}
        for c in ENSEMBLE_COLUMNS:
            values = [r[c] for r in rows]
            if c in ("members", "converged"):
                out[c] = np.asarray(values, dtype=np.int64)
            else:
                out[c] = np.asarray([_number(v) for v in values], dtype=np.float64)
        return out

    def to_dataframe(self) -> Frame:
        """The statistics per height as a pandas DataFrame."""
        return _pandas().DataFrame(self.table())

    @property
    def h_mm(self) -> np.ndarray:
        """Heights, mm."""
        return self.table()["h_mm"]

    @property
    def spread_mean_mm(self) -> np.ndarray:
        """Mean spread over the members per height, mm."""
        return self.table()["spread_mean_mm"]

    @property
    def spread_sd_mm(self) -> np.ndarray:
        """Sample standard deviation (n − 1) of the spread per height, mm."""
        return self.table()["spread_sd_mm"]

    @property
    def spread95_mean_mm(self) -> np.ndarray:
        """Mean 95 % width per height, mm."""
        return self.table()["spread95_mean_mm"]

    @property
    def spread95_sd_mm(self) -> np.ndarray:
        """Standard deviation of the 95 % width per height, mm."""
        return self.table()["spread95_sd_mm"]

    @property
    def thickness_mean_mm(self) -> np.ndarray:
        """Mean thickness per height, mm."""
        return self.table()["thickness_mean_mm"]

    @property
    def thickness_sd_mm(self) -> np.ndarray:
        """Standard deviation of the thickness per height, mm."""
        return self.table()["thickness_sd_mm"]

    def __len__(self) -> int:
        return len(self.members)

    def __iter__(self) -> Iterator[RunResult]:
        return iter(self.members)

    def __getitem__(self, k: int) -> RunResult:
        return self.members[k]

    def __repr__(self) -> str:
        rows = ", ".join(
            f"{s['h_mm']:g} mm: {s['spread_mm']['mean']:.4f} ± {s['spread_mm']['sd']:.4f}" for s in self.statistics
        )
        return f"EnsembleResult({self.case.name!r}, {len(self.seeds)} seeds, spread mm {{{rows}}})"


class SweepResult(_Folder):
    """A sweep: one key of the case over a list of values, each value a
    run (or an ensemble) in its folder `out/<key=value>/`."""

    def __init__(
        self,
        key: str,
        values: List[str],
        runs: Dict[str, Union[RunResult, EnsembleResult]],
        case: Case,
        out: Path,
        keep: Any,
        failures: Sequence[str] = (),
        relaxer: Optional[str] = None,
    ) -> None:
        #: The dotted key swept.
        self.key = key
        #: Every value of the sweep as text (its folder is `key=value`).
        self.values = values
        #: The finished values' results, by value (as text).
        self.runs = runs
        #: The case with its sweep.
        self.case = case
        #: The sweep's folder.
        self.out = out
        #: "label: why" of each run that failed.
        self.failures: List[str] = list(failures)
        #: Why the whole sweep runs with damped dynamics, where auto would
        #: have picked different relaxers for different values (or None).
        self.relaxer = relaxer
        self._keep = keep

    def __getitem__(self, value: Any) -> Union[RunResult, EnsembleResult]:
        """The result of one value, given as text (`"0.5"`) or as the value."""
        for v in (value, str(value), str(value).lower(), json.dumps(value)):
            if isinstance(v, str) and v in self.runs:
                return self.runs[v]
        raise KeyError(f"{self.key} = {value!r} is not a finished value of the sweep ({list(self.runs)})")

    def __len__(self) -> int:
        return len(self.runs)

    def __iter__(self) -> Iterator[str]:
        return iter(v for v in self.values if v in self.runs)

    def table(self) -> Dict[str, np.ndarray]:
        """One row per value and height (as `sweep.csv`): the key's column
        (the value as text), then the columns of a run's table (or of an
        ensemble's)."""
        parts: Dict[str, List[Any]] = {self.key: []}
        for v in self:
            t = self.runs[v].table()
            n = len(next(iter(t.values()))) if t else 0
            parts[self.key].extend([v] * n)
            for c, column in t.items():
                parts.setdefault(c, []).extend(column.tolist())
        out: Dict[str, np.ndarray] = {self.key: np.asarray(parts.pop(self.key), dtype=str)}
        ensemble = any(isinstance(r, EnsembleResult) for r in self.runs.values())
        for c, values in parts.items():
            if c in ("members",) or (c == "converged" and ensemble):
                out[c] = np.asarray(values, dtype=np.int64)
            else:
                out[c] = _column(c, values)
        return out

    def to_dataframe(self) -> Frame:
        """The sweep's table as a pandas DataFrame."""
        return _pandas().DataFrame(self.table())

    def summary(self) -> Dict[str, Any]:
        """The sweep has no `summary.json` of its own: each value's, by value."""
        return {v: self.runs[v].summary() for v in self}

    def __repr__(self) -> str:
        return f"SweepResult({self.key} over {self.values}, {len(self.runs)} finished)"


class FitResult(_Folder):
    """A fit of one key to measured spreads (`towspread fit`): the value,
    its uncertainty from the ensemble's scatter, the residuals and every
    evaluation, with `fit.csv`, `fit.json`, the objective's picture and
    one folder per evaluation in `out`."""

    def __init__(self, raw: Mapping[str, Any], case: Case, out: Path, keep: Any) -> None:
        #: The case fitted (its heights replaced by the measured ones).
        self.case = case
        #: The fit's folder.
        self.out = out
        #: The fitted key.
        self.key: str = raw["key"]
        #: The fitted value.
        self.value: float = float(raw["value"])
        #: Its standard uncertainty (None without an ensemble, or where the
        #: spreads do not move with the key).
        self.uncertainty: Optional[float] = None if raw["uncertainty"] is None else float(raw["uncertainty"])
        #: Σ (w − w_measured)² at the value, mm².
        self.objective: float = _number(raw["objective"])
        #: Per measured height: h_mm, measured_mm, model_mm, residual_mm.
        self.residuals: List[Dict[str, float]] = raw["residuals"]
        #: Every evaluation in the order made: value, objective,
        #: spreads_mm, standard_errors_mm, dir.
        self.evaluations: List[Dict[str, Any]] = raw["evaluations"]
        #: Why the search stopped.
        self.stopped: str = raw["stopped"]
        self._keep = keep

    def table(self) -> Dict[str, np.ndarray]:
        """Every evaluation (as `fit.csv`): the key's value, objective_mm2
        and the spread at each measured height (`spread_mm_h<h>`)."""
        out = {
            self.key: np.asarray([e["value"] for e in self.evaluations], dtype=np.float64),
            "objective_mm2": np.asarray([_number(e["objective"]) for e in self.evaluations], dtype=np.float64),
        }
        for k, r in enumerate(self.residuals):
            name = f"spread_mm_h{r['h_mm']:g}"
            out[name] = np.asarray([_number(e["spreads_mm"][k]) for e in self.evaluations], dtype=np.float64)
        return out

    def to_dataframe(self) -> Frame:
        """The evaluations as a pandas DataFrame."""
        return _pandas().DataFrame(self.table())

    def summary(self) -> Dict[str, Any]:
        """`fit.json` as written."""
        with open(self.out / "fit.json", encoding="utf-8") as f:
            summary: Dict[str, Any] = json.load(f)
        return summary

    def __repr__(self) -> str:
        u = "" if self.uncertainty is None else f" ± {self.uncertainty:.3g}"
        return f"FitResult({self.key} = {self.value:.6g}{u}, objective {self.objective:.3e} mm², {len(self.evaluations)} evaluations)"
