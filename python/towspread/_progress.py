"""What a run shows while it runs: a tqdm bar when tqdm is installed,
otherwise plain lines on standard error; the library's warnings as Python
warnings either way."""

from __future__ import annotations

import sys
import time
import warnings
from typing import Any, List, Tuple, Union


class RunWarning(UserWarning):
    """Something a run says that does not stop it (a height that did not
    converge, an explicit FIRE on a cohesive tow, a file not written after
    a failed height)."""


def _warn(messages: List[str]) -> None:
    for m in messages:
        warnings.warn(m, RunWarning, stacklevel=4)


class Silent:
    """No progress: warnings only."""

    #: Whether the native side should follow the solver and say each stage.
    follow = False

    def __call__(
        self, done: int, total: int, status: str, lines: List[Tuple[int, str]], warnings: List[str]
    ) -> None:
        _warn(warnings)

    def close(self) -> None:
        pass


class Text:
    """Plain text on standard error: one line per finished stage, and the
    running stage's state at most every `every` seconds."""

    follow = True

    def __init__(self, what: str, stream: Any = None, every: float = 5.0) -> None:
        self.what = what
        self.stream = stream if stream is not None else sys.stderr
        self.every = every
        self.last = time.monotonic()
        self.said_status = ""

    def __call__(
        self, done: int, total: int, status: str, lines: List[Tuple[int, str]], warnings: List[str]
    ) -> None:
        _warn(warnings)
        for at, line in lines:
            print(f"{self.what} {self._count(at, total)} {line}", file=self.stream, flush=True)
            self.last = time.monotonic()
        now = time.monotonic()
        count = self._count(done, total)
        if status and status != self.said_status and now - self.last >= self.every:
            print(f"{self.what} {count} … {status}", file=self.stream, flush=True)
            self.said_status = status
            self.last = now

    @staticmethod
    def _count(done: int, total: int) -> str:
        return f"[{done}/{total}]" if total else f"[{done}]"

    def close(self) -> None:
        pass


class Bar:
    """A tqdm bar over the stages (or a fit's evaluations), the running
    stage's state as its postfix, each finished stage's line above it."""

    follow = True

    def __init__(self, what: str, unit: str) -> None:
        from tqdm.auto import tqdm

        self.tqdm = tqdm
        self.what = what
        self.unit = unit
        self.bar: Any = None

    def __call__(
        self, done: int, total: int, status: str, lines: List[Tuple[int, str]], warnings: List[str]
    ) -> None:
        _warn(warnings)
        if self.bar is None:
            # Made at the first news, when the number of stages is known.
            self.bar = self.tqdm(
                total=total or None, desc=self.what, unit=self.unit, file=sys.stderr, dynamic_ncols=True
            )
        for _, line in lines:
            self.bar.write(line, file=sys.stderr)
        if done > self.bar.n:
            self.bar.update(done - self.bar.n)
        self.bar.set_postfix_str(status, refresh=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def make(progress: Union[bool, str, None], what: str, unit: str = "stage") -> Any:
    """The progress display `progress` asks for: True (tqdm when installed,
    else text), "tqdm", "text", or False/None (nothing but warnings)."""
    if progress is None or progress is False:
        return Silent()
    if progress == "text":
        return Text(what)
    if progress is True or progress == "tqdm":
        try:
            return Bar(what, unit)
        except ImportError:
            if progress == "tqdm":
                raise
            return Text(what)
    raise ValueError(f"progress = {progress!r}: True, False, 'tqdm' or 'text'")

