"""The meshcat HTML recording is self-contained, moves its rods and strings, and renders in a headless browser."""

import base64
import os
import re
import shutil
import signal
import subprocess
import tempfile

import numpy as np
import pytest

from workbench.errors import DimensionError
from workbench.marionette.system import Marionette
from workbench.plots.meshcat_marionette import record_marionette_html

P = np.array([0.18, 0.55, -0.18, 0.55, 0.10, 0.22, -0.10, 0.22])


def _under_ci():
    return os.environ.get("CI", "").strip().lower() in {"1", "true", "yes"}


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    message = "no headless chromium on PATH (Debian package 'chromium'); cannot render the HTML"
    if _under_ci():
        pytest.fail(message + " (CI=true, so this is a failure, not a skip)")
    pytest.skip(message)


def _kill_group(process):
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:  # the group has already gone
        pass
    process.wait()


def _screenshot(html_path, png_path, attempts=3, seconds=60):
    # Headless chromium with --virtual-time-budget now and then hangs: before its screenshot (seen in a clean-clone
    # run: 90 s twice, no file; about one render in ten by others' reports, html2image#97) or after writing it (seen
    # once under load).  A render takes 2-4 s here (40 in a row, the machine's two cores otherwise busy: at most
    # 4.2 s), so a run is given 60 s; a written screenshot counts, and a hung run's whole process group (the
    # browser's zygote, GPU and renderer children) is killed before the next attempt.
    command = [
        _chromium(),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader",
        "--window-size=800,600",
        "--virtual-time-budget=5000",
        f"--screenshot={png_path}",
    ]
    failures = []
    for _ in range(attempts):
        with tempfile.TemporaryDirectory() as profile, tempfile.TemporaryFile() as log:
            process = subprocess.Popen(
                [*command, f"--user-data-dir={profile}", f"file://{html_path}"],
                stdout=log,
                stderr=log,
                start_new_session=True,
            )
            try:
                code = process.wait(timeout=seconds)
            except subprocess.TimeoutExpired:
                code = None
            finally:
                _kill_group(process)
            if os.path.exists(png_path) and os.path.getsize(png_path) > 0:
                break
            log.seek(0)
            tail = log.read().decode(errors="replace").strip().splitlines()[-3:]
            failures.append(f"{'hung ' + str(seconds) + ' s' if code is None else 'exit ' + str(code)}: {tail}")
    else:
        pytest.fail(f"headless chromium wrote no screenshot of {html_path} in {attempts} attempts: {failures}")
    import matplotlib.image as mpimg

    return mpimg.imread(png_path)[..., :3]


@pytest.fixture(scope="module")
def system():
    return Marionette()


def _swing(n=12):
    times = np.linspace(0.0, 1.0, n)
    q = np.zeros((n, 11))
    q[:, 1] = -0.2
    q[:, 2] = 0.3 * np.sin(2 * np.pi * times)  # the whole figure swings about the pelvis
    p = np.tile(P, (n, 1))
    p[:, 0] += 0.05 * np.sin(2 * np.pi * times)
    return times, q, p


def test_html_is_self_contained_and_records_moving_rods_and_strings(tmp_path, system):
    times, q, p = _swing()
    reference = np.stack([system.points(qq) for qq in q]) + [0.0, 0.01]
    path = record_marionette_html(
        tmp_path / "m.html",
        times,
        q,
        p,
        reference_points=reference,
        caption="Thanks & <acknowledgements>",
        system=system,
    )
    text = path.read_text()
    assert "<html" in text.lower()
    # no script loaded from the network (meshcat's JavaScript is inlined)
    assert not re.search(r"<script[^>]+src\s*=\s*[\"']?(https?:)?//", text, flags=re.I)
    assert "Thanks &amp; &lt;acknowledgements&gt;" in text  # caption inserted, escaped
    # meshcat's commands are inlined as base64 msgpack; the animation must hold tracks for the rods
    # and strings (transforms, and the strings' changing length as a scale track)
    blobs = [base64.b64decode(b) for b in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", text)]
    animations = [b for b in blobs if b"set_animation" in b]
    assert len(animations) == 1
    for name in (
        b"/puppet/rod0",
        b"/puppet/rod8",
        b"/puppet/string0",
        b"/puppet/string3",
        b"/puppet/mass1",
        b"/reference/rod0",
        b"/bar/p1",
        b"scale",
        b"position",
        b"quaternion",
    ):
        assert name in animations[0], name


def test_bad_trajectory_shapes_are_refused(tmp_path, system):
    times, q, p = _swing()
    with pytest.raises(DimensionError, match="q_traj"):
        record_marionette_html(tmp_path / "m.html", times, q[:, :10], p, system=system)
    with pytest.raises(DimensionError, match="reference_points"):
        record_marionette_html(tmp_path / "m.html", times, q, p, reference_points=np.zeros((3, 10, 2)), system=system)


def test_headless_browser_renders_the_puppet_and_it_moves(tmp_path, system):
    times, q, p = _swing(2)
    q[1, 2] = 0.6  # second configuration: the figure tipped sideways
    images = []
    for i in range(2):
        html = record_marionette_html(
            tmp_path / f"frame{i}.html", times[i : i + 1], q[i : i + 1], p[i : i + 1], system=system
        )
        images.append(_screenshot(html, tmp_path / f"frame{i}.png"))
    for image in images:
        # meshcat's background is a smooth grey gradient; the puppet adds saturated colours
        saturation = image.max(axis=2) - image.min(axis=2)
        assert (saturation > 0.3).sum() > 200, "no coloured (puppet) pixels: blank scene"
    changed = np.abs(images[0] - images[1]).max(axis=2) > 0.2
    assert changed.sum() > 200, "the two configurations rendered the same picture"
