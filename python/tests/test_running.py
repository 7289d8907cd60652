"""How a run runs from Python: the GIL released, Ctrl-C, the progress."""

import _thread
import subprocess
import sys
import threading
import time

import pytest

import towspread



def test_the_gil_is_released_while_the_engine_runs():
    counted = [0]
    done = threading.Event()

    def count():
        while not done.is_set():
            counted[0] += 1

    spinner = threading.Thread(target=count)
    spinner.start()
    try:
        before = counted[0]
        t0 = time.monotonic()
        towspread.run(towspread.Case.default(["setup.heights_mm=[5]"]), progress=False)
        elapsed = time.monotonic() - t0
        during = counted[0] - before
    finally:
        done.set()
        spinner.join()
    # Holding the GIL, the run would leave the counter where it was.
    assert elapsed > 0.1 and during > 1000, (elapsed, during)


def test_ctrl_c_stops_the_run_cleanly_and_says_how_to_continue(tmp_path):
    case = towspread.Case.default(["model.particles=1000"])  # several seconds
    out = tmp_path / "run"
    timer = threading.Timer(1.0, _thread.interrupt_main)
    t0 = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as e:
            towspread.run(case, progress=False, out=out)
    finally:
        timer.cancel()
    elapsed = time.monotonic() - t0
    # Stopped at the solver's next check, not at the end of the run.
    assert elapsed < 4.0, elapsed
    message = str(e.value)
    assert message.startswith("interrupted during") and f"towspread run --resume {out}" in message
    assert (out / "case.toml").is_file()
    # The process goes on: another run works.
    assert towspread.run(towspread.Case.default(["model.particles=40", "setup.heights_mm=[5]"]), progress=False)


def test_ctrl_c_without_an_output_folder_keeps_nothing():
    case = towspread.Case.default(["model.particles=1000"])
    timer = threading.Timer(0.5, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt, match="nothing was kept"):
            towspread.run(case, progress=False)
    finally:
        timer.cancel()


def test_ctrl_c_stops_a_fit():
    case = towspread.Case.default(["model.particles=1000", "setup.heights_mm=[10]"])
    timer = threading.Timer(0.5, _thread.interrupt_main)
    t0 = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            towspread.fit(case, [(10, 1.7)], "setup.weight_g", (100, 400), progress=False)
    finally:
        timer.cancel()
    assert time.monotonic() - t0 < 8.0


def test_text_progress_on_standard_error(small, capsys):
    towspread.run(small, progress="text")
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("towspread [1/3] settled at h = 1 mm: spread ")
    assert err[1].startswith("towspread [2/3] h = 5 mm: spread ")
    assert err[2].startswith("towspread [3/3] h = 20 mm: spread ")


def test_no_progress_says_nothing(small, capsys):
    towspread.run(small, progress=False)
    assert capsys.readouterr().err == ""


def test_a_tqdm_bar_when_tqdm_is_installed(small, capsys):
    pytest.importorskip("tqdm")
    towspread.run(small, progress=True)
    err = capsys.readouterr().err
    assert "3/3" in err and "stage" in err and "h = 20 mm: spread" in err


def test_plain_text_without_tqdm(small, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "tqdm", None)
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)
    towspread.run(small, progress=True)
    assert capsys.readouterr().err.startswith("towspread [1/3] settled")
    with pytest.raises(ImportError):
        towspread.run(small, progress="tqdm")
    with pytest.raises(ValueError):
        towspread.run(small, progress="loud")


def test_the_example_draws_the_picture(root, tmp_path):
    picture = tmp_path / "spread_vs_h.png"
    p = subprocess.run(
        [sys.executable, str(root / "examples" / "spread_vs_height.py"), "--heights", "5", "10",
         "--set", "model.particles=100", "--out", str(picture), "--quiet"],
        capture_output=True, text=True, cwd=tmp_path,
    )
    assert p.returncode == 0, p.stderr
    assert "Wilson mm" in p.stdout and len(p.stdout.splitlines()) >= 3
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert "matplotlib is not installed" in p.stderr
    else:
        assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
