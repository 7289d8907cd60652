"""Type hints of the native module `towspread._towspread` (Rust, PyO3)."""

import os
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

__version__: str
#: The built-in default case's TOML text (cases/default.toml).
DEFAULT_CASE: str

_Path = Union[str, "os.PathLike[str]"]
_Progress = Callable[[int, int, str, List[Tuple[int, str]], List[str]], None]

class InputError(ValueError):
    """Bad input (a case, a file given, an output folder): nothing was run."""

class CaseError(InputError):
    """A case that cannot be used, with the command line's message (the
    key, the value and what is allowed)."""

class RunError(RuntimeError):
    """A run that failed (diverged, or a file could not be written)."""

class Case:
    """A case: TOML text, where it came from, and the `--set` arguments
    applied to it in order, loaded and validated by the library exactly as
    `towspread run CASE --set …` loads it."""

    @staticmethod
    def from_file(path: _Path, sets: Optional[Sequence[str]] = None) -> "Case":
        """Read and validate a case file, with optional `--set` arguments."""
    @staticmethod
    def default(sets: Optional[Sequence[str]] = None) -> "Case":
        """The built-in default case, with optional `--set` arguments."""
    @staticmethod
    def from_toml(text: str, origin: str = "case text", sets: Optional[Sequence[str]] = None) -> "Case":
        """A case from TOML text; `origin` names it in error messages."""
    def set(self, key: str, value: Any) -> "Case":
        """Set one key as `--set key=value` does (a str as the shell passes
        it, anything else as its TOML literal); returns the case itself.
        Raises CaseError with the command line's message, leaving the case
        as it was."""
    def get(self, key: str) -> Any:
        """The value of a dotted key of the case as run (defaults filled in)."""
    def to_dict(self) -> Dict[str, Any]:
        """The case as run, as a dict of its tables."""
    def to_toml(self) -> str:
        """The case as run, as TOML (what a run saves as case.toml)."""
    def copy(self) -> "Case":
        """A copy."""
    def __copy__(self) -> "Case": ...
    def __deepcopy__(self, memo: Any) -> "Case": ...
    def __reduce__(self) -> Tuple[Callable[..., "Case"], Tuple[str, str, List[str]]]: ...
    @property
    def name(self) -> str:
        """The case's `name`."""
    @property
    def heights_mm(self) -> List[float]:
        """`setup.heights_mm`, mm."""
    @property
    def particles(self) -> int:
        """`model.particles`."""
    @property
    def origin(self) -> str:
        """Where the case came from."""
    @property
    def sets(self) -> List[str]:
        """The `--set` arguments applied, in order."""
    def __eq__(self, other: object) -> bool: ...

def wilson_width(area_mm2: float, h_mm: float) -> float:
    """Wilson's spread width w = (12 A h)^(1/3), mm (A in mm², h in mm)."""

def _run(
    case: Case,
    out: _Path,
    progress: _Progress,
    measurements: Optional[_Path] = None,
    initial: Optional[_Path] = None,
    report: bool = False,
    follow: bool = True,
) -> Dict[str, Any]:
    """Run a case's study into `out` (towspread.run wraps it)."""

def _fit(
    case: Case,
    key: str,
    lo: float,
    hi: float,
    out: _Path,
    progress: _Progress,
    path: Optional[_Path] = None,
    text: Optional[str] = None,
    origin: str = "measurements",
    tolerance: Optional[float] = None,
    max_evaluations: int = 30,
    follow: bool = True,
) -> Dict[str, Any]:
    """Fit one key to measured spreads into `out` (towspread.fit wraps it)."""
