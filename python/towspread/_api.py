"""`run`, `sweep` and `fit`: the command line's `towspread run` and
`towspread fit`, with the results in memory."""

from __future__ import annotations

import csv
import io
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

from . import _progress
from ._results import EnsembleResult, FitResult, RunResult, SweepResult
from ._towspread import Case, RunError, _fit, _run

PathLike = Union[str, "os.PathLike[str]"]
CaseLike = Union[Case, PathLike, None]
Progress = Union[bool, str, None]


def _case(case: CaseLike) -> Case:
    """A Case, a case file's path, or None for the built-in default."""
    if case is None:
        return Case.default()
    if isinstance(case, Case):
        return case
    if isinstance(case, (str, os.PathLike)):
        return Case.from_file(os.fspath(case))
    raise TypeError(f"case: a towspread.Case, a case file's path or None, not {type(case).__name__}")


def _with_seeds(case: Case, seeds: Optional[int]) -> Case:
    """`--seeds N` as the command line takes it: `ensemble.seeds = N`
    after the case's own overrides."""
    if seeds is None:
        return case
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 0:
        raise ValueError(f"seeds = {seeds!r}: a whole number of seeds")
    return case.copy().set("ensemble.seeds", seeds)


def _folder(out: Optional[PathLike], what: str) -> Tuple[Path, Any]:
    """The folder to run into and what keeps it: `out`, or a temporary
    folder removed with the result."""
    if out is not None:
        return Path(out), None
    keep = tempfile.TemporaryDirectory(prefix=f"towspread-{what}-")
    return Path(keep.name), keep


def _interrupted(keep: Any) -> KeyboardInterrupt:
    keep.cleanup()
    return KeyboardInterrupt("towspread: interrupted (no out= folder was given, so nothing was kept)")


def _said_protocol_warnings(raw: Mapping[str, Any]) -> None:
    """The relaxer's warning (an explicit FIRE on a cohesive or frictional
    tow), once per call, as the command line says it once."""
    said = set()
    for run in raw["runs"].values():
        w = ((run.get("protocol") or {}).get("choice") or {}).get("warning")
        if w and w not in said:
            said.add(w)
            warnings.warn(w, _progress.RunWarning, stacklevel=3)


def _members(raw: Mapping[str, Any], prefix: str, case: Case, out: Path, keep: Any) -> List[RunResult]:
    """The finished members under `prefix` (`seed=<s>` labels), by seed."""
    found = []
    for label, run in raw["runs"].items():
        rest = label[len(prefix) :] if label.startswith(prefix) else None
        if rest is not None and rest.startswith("seed=") and "/" not in rest:
            found.append((int(rest[5:]), label, run))
    found.sort()
    return [RunResult(run, case, out / label, keep, label) for _, label, run in found if run["error"] is None]


def _result(raw: Mapping[str, Any], case: Case, out: Path, keep: Any) -> Union[RunResult, EnsembleResult, SweepResult]:
    kind = raw["kind"]
    if kind == "case":
        return RunResult(raw["runs"][""], case, out, keep)
    if kind == "ensemble":
        return EnsembleResult(
            raw["statistics"],
            _members(raw, "", case, out, keep),
            case,
            out,
            keep,
            raw["seeds"],
            raw["comparison"],
            raw["failures"],
        )
    runs: Dict[str, Union[RunResult, EnsembleResult]] = {}
    ensembles = dict(raw["ensembles"])
    for label, value in raw["variants"]:
        if value in ensembles:
            members = _members(raw, label + "/", case, out, keep)
            seeds = [int(m.label.rsplit("seed=", 1)[1]) for m in members]
            runs[value] = EnsembleResult(
                ensembles[value], members, case, out / label, keep, seeds, None, (), label
            )
        elif label in raw["runs"] and raw["runs"][label]["error"] is None and value in raw["rows"]:
            runs[value] = RunResult(raw["runs"][label], case, out / label, keep, label)
    return SweepResult(
        raw["key"],
        [v for _, v in raw["variants"]],
        runs,
        case,
        out,
        keep,
        raw["failures"],
        raw["relaxer"],
    )


def _study(
    case: Case,
    out: Optional[PathLike],
    progress: Progress,
    measurements: Optional[PathLike],
    initial: Optional[PathLike],
    report: bool,
) -> Union[RunResult, EnsembleResult, SweepResult]:
    folder, keep = _folder(out, "run")
    shown = _progress.make(progress, "towspread")
    try:
        raw = _run(
            case,
            os.fspath(folder),
            shown,
            measurements=None if measurements is None else os.fspath(measurements),
            initial=None if initial is None else os.fspath(initial),
            report=report,
            follow=shown.follow,
        )
    except KeyboardInterrupt:
        if keep is not None:
            raise _interrupted(keep) from None
        raise
    except BaseException:
        if keep is not None:
            keep.cleanup()
        raise
    finally:
        shown.close()
    _said_protocol_warnings(raw)
    result = _result(raw, case, folder, keep)
    if raw["error"]:
        error = RunError(raw["error"])
        error.result = result  # type: ignore[attr-defined]
        raise error
    return result


def run(
    case: CaseLike = None,
    seeds: Optional[int] = None,
    progress: Progress = True,
    out: Optional[PathLike] = None,
    *,
    measurements: Optional[PathLike] = None,
    initial: Optional[PathLike] = None,
    report: bool = False,
) -> Union[RunResult, EnsembleResult, SweepResult]:
    """Run a case as `towspread run CASE` does, through the same library
    code, so its numbers are the command line's bit for bit.

    case: a `Case`, a case file's path, or None for the built-in default.
    seeds: an ensemble of this many seeds (`--seeds N`: `ensemble.seeds`);
    the result is then an `EnsembleResult` with the mean and sd per
    height. A case with a `[sweep]` gives a `SweepResult`; otherwise a
    `RunResult`.
    progress: True (a tqdm bar when tqdm is installed, else lines on
    standard error), "tqdm", "text", or False.
    out: the folder to write (`--out`); None writes into a temporary
    folder that lives as long as the result (`result.save(dir)` copies
    it). The files are those of `towspread run` (docs/outputs.md).
    measurements: a CSV of measured spreads to compare with
    (`--measurements`); initial: a starting configuration
    (`--initial`); report: write `report.html` (`--report`).

    The engine runs with the GIL released. Ctrl-C (a notebook's
    interrupt) stops it at the solver's next check and raises
    KeyboardInterrupt; with `out` given, the finished heights stay there
    and `towspread run --resume OUT` continues them.

    Raises CaseError / InputError for bad input (nothing is run) and
    RunError for a run that failed (for an ensemble or sweep of which some
    runs failed, after the others finished: the error's `result` holds
    them).
    """
    return _study(_with_seeds(_case(case), seeds), out, progress, measurements, initial, report)


def sweep(
    case: CaseLike,
    values: Mapping[str, Sequence[Any]],
    seeds: Optional[int] = None,
    progress: Progress = True,
    out: Optional[PathLike] = None,
    *,
    measurements: Optional[PathLike] = None,
    report: bool = False,
) -> SweepResult:
    """Run every value of one key, as a case with `[sweep] "key" = [values]`
    runs under `towspread run`: each value the whole case (settling and
    every height) in its folder `out/<key=value>/`, the values in parallel;
    with `seeds`, each value an ensemble.

    values: {"model.cohesion": [0, 0.5, 1]} (one key; the library refuses
    more, as it refuses them in a case file).
    """
    swept = _with_seeds(_case(case), seeds).copy()
    if not values:
        raise ValueError("sweep: give one key with its values, e.g. {'model.cohesion': [0, 0.5, 1]}")
    for key, vals in values.items():
        if isinstance(vals, (str, bytes)) or not hasattr(vals, "__iter__"):
            raise ValueError(f"sweep {key}: a list of values, not {vals!r}")
        swept.set(f"sweep.{key}", list(vals))
    result = _study(swept, out, progress, measurements, None, report)
    assert isinstance(result, SweepResult)
    return result


Measurements = Union[PathLike, Sequence[Sequence[Any]], Mapping[str, Sequence[Any]], Any]


def _measurement_rows(m: Any) -> str:
    """Rows (h_mm, spread_mm[, sd_mm[, label]]), a mapping of those
    columns, or a DataFrame with them, as measurements CSV text."""
    if hasattr(m, "columns") and hasattr(m, "to_dict"):
        m = {c: list(m[c]) for c in m.columns}
    if isinstance(m, Mapping):
        for need in ("h_mm", "spread_mm"):
            if need not in m:
                raise ValueError(f"measurements: missing column {need!r} (h_mm, spread_mm; sd_mm, label optional)")
        n = len(m["h_mm"])
        rows = [
            (
                m["h_mm"][k],
                m["spread_mm"][k],
                m["sd_mm"][k] if "sd_mm" in m else None,
                m["label"][k] if "label" in m else None,
            )
            for k in range(n)
        ]
    else:
        rows = []
        for r in m:
            r = tuple(r)
            if not 2 <= len(r) <= 4:
                raise ValueError(f"measurements: a row is (h_mm, spread_mm[, sd_mm[, label]]), not {r!r}")
            rows.append(r + (None,) * (4 - len(r)))
    def cell(v: Any) -> str:
        # repr: the shortest text that reads back as the same float.
        return "" if v is None or v != v else repr(float(v))

    text = io.StringIO()
    w = csv.writer(text, lineterminator="\n")
    w.writerow(["h_mm", "spread_mm", "sd_mm", "label"])
    for h, s, sd, label in rows:
        w.writerow([cell(h), cell(s), cell(sd), "" if label is None else str(label)])
    return text.getvalue()


def fit(
    case: CaseLike,
    measurements: Measurements,
    param: str,
    range: Tuple[float, float],
    *,
    tolerance: Optional[float] = None,
    max_evaluations: int = 30,
    seeds: Optional[int] = None,
    progress: Progress = True,
    out: Optional[PathLike] = None,
) -> FitResult:
    """Fit one key to measured spreads, as `towspread fit CASE
    --measurements M --param KEY --range LO HI` does: Brent's bounded
    search for the value with the least sum of squared differences at the
    measured heights (ensemble means with `seeds`), each evaluation a run
    into `out/eval_<k>/`.

    measurements: a CSV file's path, or rows (h_mm, spread_mm[, sd_mm[,
    label]]), or a mapping / DataFrame with those columns.
    tolerance: the search stops when the minimum is known to within this
    (the key's units; default 1 % of the range).
    Ctrl-C stops the search at the end of the stage running and raises
    KeyboardInterrupt.
    """
    the_case = _with_seeds(_case(case), seeds)
    lo, hi = (float(v) for v in range)
    if isinstance(measurements, (str, os.PathLike)):
        where: Dict[str, Any] = {"path": os.fspath(measurements)}
    else:
        where = {"text": _measurement_rows(measurements), "origin": "measurements given"}
    folder, keep = _folder(out, "fit")
    shown = _progress.make(progress, "towspread fit", unit="evaluation")
    try:
        raw = _fit(
            the_case,
            param,
            lo,
            hi,
            os.fspath(folder),
            shown,
            tolerance=tolerance,
            max_evaluations=int(max_evaluations),
            follow=shown.follow,
            **where,
        )
    except KeyboardInterrupt:
        if keep is not None:
            raise _interrupted(keep) from None
        raise
    except BaseException:
        if keep is not None:
            keep.cleanup()
        raise
    finally:
        shown.close()
    return FitResult(raw, the_case, folder, keep)
