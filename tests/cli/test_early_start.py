"""`exocal solve CAPTURE` starts decoding its frames before the heavy imports (exocal.cli.early_start)."""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from exocal.cli import early_start
from exocal.cli.app import load_command
from exocal.files import frame_prefetch


@pytest.fixture(autouse=True)
def _no_prefetch_left() -> Iterator[None]:
    yield
    frame_prefetch.stop()


def test_the_option_tables_match_the_solve_command() -> None:
    cmd = load_command("solve")
    values, flags = set(), set()
    for p in cmd.params:
        names = [*p.opts, *p.secondary_opts]
        if getattr(p, "is_flag", False) or getattr(p, "count", False):
            flags.update(n for n in names if n.startswith("--"))
        elif p.param_type_name == "option":
            values.update(n for n in names if n.startswith("--"))
    assert values == early_start.SOLVE_VALUE_OPTIONS
    assert flags - {"--sim", "--help"} == early_start.SOLVE_FLAGS


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["solve", "cap", "--out", "o"], (Path("cap"), 0)),
        (["solve", "--out=o", "--holdout", "2", "cap", "--force"], (Path("cap"), 0)),
        (["solve", "cap", "--out", "o", "--workers", "1"], (Path("cap"), 1)),
        (["solve", "cap", "--workers=3", "--rigid-robot"], (Path("cap"), 3)),
        (["solve", "--sim", "--out", "o"], None),
        (["solve", "cap", "--help"], None),
        (["solve", "cap", "--bogus"], None),
        (["solve", "cap", "other"], None),
        (["solve", "cap", "--workers", "x"], None),
        (["solve", "cap", "--workers", "-1"], None),
        (["solve", "cap", "--out"], None),
        (["solve", "--out", "o"], None),
        (["verify", "cap"], None),
        ([], None),
    ],
)
def test_the_capture_folder_and_workers_are_read_as_the_command_reads_them(
    args: list[str], expected: tuple[Path, int] | None
) -> None:
    assert early_start.solve_capture_and_workers(args) == expected


def _capture(tmp_path: Path) -> Path:
    cap = tmp_path / "cap"
    (cap / "frames").mkdir(parents=True)
    (cap / "capture.json").write_text(
        json.dumps({"frames": [{"image": "frames/000.png"}, {"image": "frames/001.png"}]})
    )
    return cap


def test_a_threaded_solve_prefetches_the_frames_capture_json_lists(tmp_path: Path) -> None:
    cap = _capture(tmp_path)
    assert early_start.capture_frame_paths(cap) == [cap / "frames/000.png", cap / "frames/001.png"]
    started = early_start.prefetch_for_argv(["solve", str(cap), "--out", str(tmp_path / "o"), "--workers", "1"])
    assert started == (threading.active_count() == 1)  # it forks only while no other thread runs
    assert (frame_prefetch._active is not None) == started


@pytest.mark.parametrize("extra", [["--workers", "2"], ["--sim"]])
def test_nothing_starts_for_worker_processes_or_a_sim(tmp_path: Path, extra: list[str]) -> None:
    assert not early_start.prefetch_for_argv(["solve", str(_capture(tmp_path)), *extra])
    assert frame_prefetch._active is None


def test_an_unreadable_capture_json_starts_nothing(tmp_path: Path) -> None:
    (tmp_path / "capture.json").write_text("{not json")
    assert early_start.capture_frame_paths(tmp_path) is None
    assert not early_start.prefetch_for_argv(["solve", str(tmp_path)])
    assert not early_start.prefetch_for_argv(["solve", str(tmp_path / "missing")])


def test_single_threaded_blas_asks_for_one_thread_unless_the_user_gave_a_count() -> None:
    env: dict[str, str] = {}
    assert early_start.single_threaded_blas(env) is True
    assert env == {"OPENBLAS_NUM_THREADS": "1"}
    for name in early_start.BLAS_THREAD_VARIABLES:
        user = {name: "4"}
        assert early_start.single_threaded_blas(user) is False
        assert user == {name: "4"}  # kept as given


def test_the_entry_module_sets_the_blas_threads_before_numpy_loads() -> None:
    import os
    import subprocess
    import sys

    probe = (
        "import sys; import exocal.cli.app; import os; "
        "print(os.environ.get('OPENBLAS_NUM_THREADS'), 'numpy' in sys.modules)"
    )
    env = {k: v for k, v in os.environ.items() if k not in early_start.BLAS_THREAD_VARIABLES}
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["1", "False"]  # set, and numpy (which reads it as it loads) not yet imported
    env["OMP_NUM_THREADS"] = "3"
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["None", "False"]  # the user's count is OpenBLAS's to read


def test_python_dash_m_exocal_is_the_exocal_command() -> None:
    """``python -m exocal`` runs the same entry point (it failed: no ``exocal.__main__``), through the entry module
    that sets the BLAS threads first."""
    import os
    import subprocess
    import sys

    from exocal import __version__

    env = {k: v for k, v in os.environ.items() if k not in early_start.BLAS_THREAD_VARIABLES}
    out = subprocess.run([sys.executable, "-m", "exocal", "--version"], env=env, capture_output=True, text=True)
    assert out.returncode == 0 and __version__ in out.stdout, out.stderr


def test_keep_freed_memory_leaves_a_users_malloc_settings_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in early_start.MALLOC_VARIABLES:
        assert early_start.keep_freed_memory({name: "x"}) is False
    monkeypatch.setattr(early_start.sys, "platform", "darwin")
    assert early_start.keep_freed_memory({}) is False  # glibc's mallopt only


def test_keep_freed_memory_sets_the_glibc_thresholds_in_the_entry_module() -> None:
    """Run in a child (mallopt changes the process): glibc reports the thresholds it was given."""
    import os
    import subprocess
    import sys

    probe = (
        "import exocal.cli.app, ctypes; libc = ctypes.CDLL(None);"
        "libc.malloc.restype = ctypes.c_void_p; libc.free.argtypes = [ctypes.c_void_p];"
        # glibc reports no thresholds, so check the behaviour: a freed 8 MB block is handed out again
        "a = libc.malloc(8 << 20); libc.free(a); b = libc.malloc(8 << 20); print(a == b)"
    )
    env = {k: v for k, v in os.environ.items() if k not in early_start.MALLOC_VARIABLES}
    libc_ok = sys.platform.startswith("linux") and os.confstr("CS_GNU_LIBC_VERSION") is not None
    if not libc_ok:
        pytest.skip("glibc only")
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True"]  # from the heap again: the mmap threshold is above 8 MB
    env["GLIBC_TUNABLES"] = "glibc.malloc.check=0"  # a user's own malloc settings: nothing changed
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False"]  # glibc's default: mapped anew (a fresh address) each time
