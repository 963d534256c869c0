"""`exocal preview`: bounded runs on a folder camera, bad input, and the page in a real headless browser."""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from board_images import board_pose, synthetic_image, write_intrinsics
from typer.testing import CliRunner

from exocal import boards
from exocal.cli.app import app

runner = CliRunner()
BOARD = "coarse-3x3-arm1"


def board_folder(path: Path, n: int = 4) -> Path:
    spec = boards.load_board(BOARD)
    rng = np.random.default_rng(11)
    path.mkdir()
    for i in range(n):
        img = synthetic_image([(spec, board_pose(-0.06 + 0.04 * i, 0.5 - 0.3 * i))], rng)
        cv2.imwrite(str(path / f"f{i:02d}.png"), img)
    (path / "joints.json").write_text(json.dumps([[0.0] * 7] * n))
    return path


@pytest.mark.slow
def test_preview_folder_shows_each_image_once_and_reports_coverage(tmp_path: Path) -> None:
    """A folder is previewed to its end (each image once, no joints.json needed), like a video file."""
    folder = board_folder(tmp_path / "imgs")
    (folder / "joints.json").unlink()
    intr = write_intrinsics(tmp_path / "intr.json")
    r = runner.invoke(
        app, ["preview", f"folder:{folder}", "--board", BOARD, "--port", "0", "--frames", "6", "--fps", "100",
              "--intrinsics", str(intr)],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "http://127.0.0.1:" in r.output
    m = re.search(r"done: 4 frames .* coverage (\d+)/48 image cells, (\d+) tilt bins", r.output)
    assert m and int(m.group(1)) > 4 and int(m.group(2)) >= 3, r.output


def test_preview_without_intrinsics_warns(tmp_path: Path) -> None:
    folder = board_folder(tmp_path / "imgs", 1)
    r = runner.invoke(app, ["preview", f"folder:{folder}", "--board", BOARD, "--port", "0", "--frames", "1"])
    assert r.exit_code == 0, r.output
    assert "guessed focal length" in r.output


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["nocam:1"], "unknown camera 'nocam:1'"),
        (["opencv:0", "--poses", "x.json"], "--poses drives the simulated arm"),
        (["sim", "--frames", "0"], "--frames: expected a count >= 1"),
        (["sim", "--max-seconds", "-1"], "--max-seconds: expected a finite number > 0"),
        (["sim", "--port", "70000"], "--port: expected 0..65535"),
    ],
)
def test_bad_input_is_one_line(args: list[str], message: str) -> None:
    r = runner.invoke(app, ["preview", *args])
    assert r.exit_code == 1
    assert message in " ".join(r.output.split())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _browser() -> object:
    chromium = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    driver = shutil.which("chromedriver")
    if chromium is None or driver is None:
        pytest.skip("no headless browser: install Debian's chromium and chromium-driver (make sysdeps)")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.skip("selenium is not installed: pip install -e '.[dev]'")
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for a in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu"):
        opts.add_argument(a)
    try:
        return webdriver.Chrome(service=Service(driver), options=opts)
    except Exception as exc:  # selenium's own errors: the browser cannot start here
        pytest.skip(f"chromium did not start: {str(exc).splitlines()[0]}")


@pytest.mark.slow
def test_page_updates_in_headless_chromium_against_the_sim_camera() -> None:
    browser = _browser()
    port = _free_port()
    env = dict(os.environ, MUJOCO_GL="egl", PYOPENGL_PLATFORM="egl")
    proc = subprocess.Popen(
        [sys.executable, "-c", "from exocal.cli.app import main; main()", "preview", "sim:0.4", "--port", str(port),
         "--max-seconds", "90", "--fps", "5"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
    )  # fmt: skip
    try:
        from selenium.webdriver.common.by import By
        from selenium.webdriver.support.ui import WebDriverWait

        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert f"127.0.0.1:{port}" in line, line
        b = browser
        b.get(f"http://127.0.0.1:{port}/")  # type: ignore[attr-defined]
        wait = WebDriverWait(b, 60, poll_frequency=0.2)

        def text(id_: str) -> str:
            return str(b.find_element(By.ID, id_).text)  # type: ignore[attr-defined]

        wait.until(lambda _: text("n").isdigit())
        first_n, first_src = int(text("n")), b.find_element(By.ID, "frame").get_attribute("src")  # type: ignore[attr-defined]
        wait.until(lambda _: text("n").isdigit() and int(text("n")) >= first_n + 2)
        # the counter and the image are read at different moments: wait for the image to follow the counter
        wait.until(lambda _: b.find_element(By.ID, "frame").get_attribute("src") != first_src)  # type: ignore[attr-defined]
        # the frame decoded in the browser at the sim:0.4 size, the numbers filled in
        wait.until(lambda _: b.execute_script("return document.getElementById('frame').naturalWidth") == 768)  # type: ignore[attr-defined]
        wait.until(lambda _: text("distance_m") != "-" and int(text("markers")) > 0)
        assert 0.2 < float(text("distance_m")) < 3.0
        assert float(text("residual_px")) < 2.0
        assert float(text("marker_px")) > 5
        assert "image cells" in text("coverage") and text("intrinsics") == "known"
        # the coverage map's src changes with each frame; between loads its naturalWidth reads 0: wait for one
        wait.until(lambda _: b.execute_script("return document.getElementById('coverage_map').naturalWidth") > 100)  # type: ignore[attr-defined]
    finally:
        b.quit()  # type: ignore[attr-defined]
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        time.sleep(0)


def test_preview_of_a_video_file_ends_with_its_summary_not_an_error(tmp_path: Path) -> None:
    folder = board_folder(tmp_path / "imgs", 3)
    video = tmp_path / "v.avi"
    first = cv2.imread(str(folder / "f00.png"))
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 5, (first.shape[1], first.shape[0]))
    for p in sorted(folder.glob("*.png")):
        w.write(cv2.imread(str(p)))
    w.release()
    r = runner.invoke(app, ["preview", f"opencv:{video}", "--board", BOARD, "--port", "0", "--fps", "100"])
    assert r.exit_code == 0, r.output
    assert re.search(r"done: 3 frames", r.output) and "error" not in r.output, r.output
