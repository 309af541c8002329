"""The meshcat HTML recording is self-contained, moves its rods and strings, and renders in a headless browser."""

import base64
import os
import re
import shutil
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


def _screenshot(html_path, png_path):
    # Headless chromium now and then writes its screenshot and then fails to exit (seen once under load,
    # 120 s): a written screenshot counts, and a hung run is retried once.
    for attempt in range(2):
        with tempfile.TemporaryDirectory() as profile:
            try:
                subprocess.run(
                    [
                        _chromium(),
                        "--headless",
                        "--no-sandbox",
                        "--disable-gpu",
                        "--no-first-run",
                        "--disable-background-networking",
                        "--disable-component-update",
                        "--disable-sync",
                        f"--user-data-dir={profile}",
                        "--enable-unsafe-swiftshader",
                        "--use-angle=swiftshader",
                        "--window-size=800,600",
                        "--virtual-time-budget=5000",
                        f"--screenshot={png_path}",
                        f"file://{html_path}",
                    ],
                    check=True,
                    capture_output=True,
                    timeout=90,
                )
                break
            except subprocess.TimeoutExpired:
                if os.path.exists(png_path) and os.path.getsize(png_path) > 0:
                    break
                if attempt == 1:
                    raise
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
