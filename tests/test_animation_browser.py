"""The replay HTML in a real browser: headless Chromium renders it, offline.

How Chromium is driven: one headless process per page (``--screenshot`` or
``--dump-dom``) on a copy of the generated HTML with a few lines of script
appended:

- *screenshots at two replay times*: the script waits for the whole scene to be
  loaded (``scene_loaded``), pauses the animation and seeks it
  (``viewer.animator.seek(t)``, the viewer's own time scrubber), so that the
  picture does not depend on how fast the page loaded; ``--virtual-time-budget``
  lets the page settle before the shot;
- *real-time autoplay*: the script reads the animation clock twice, 1 s apart
  (``performance.now``), and writes what it measured into the DOM, which
  ``--dump-dom`` prints.

WebGL is SwiftShader's (``--use-angle=swiftshader --enable-unsafe-swiftshader``).
Every network access is made to fail (``--proxy-server`` to a closed loopback
port, ``--host-resolver-rules``): a page that needed anything from the network
would render blank.

Skipped when Chromium is not installed, except with ``CI=true`` (CI installs it).
"""

from __future__ import annotations

import html as html_lib
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from viz_helpers import html_commands, synthetic_result

from ttcaf_pin.recording import record_animation

pytestmark = pytest.mark.browser

WINDOW = (960, 640)


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    return "/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None


@pytest.fixture(scope="module")
def chromium():
    path = _chromium()
    if path is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("CI=true but Chromium is not installed (apt-get install chromium)")
        pytest.skip("headless Chromium not installed")
    return path


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    out = tmp_path_factory.mktemp("browser")
    run = synthetic_result(duration=12.0)
    html = record_animation(run, out / "animation.html", fps=30.0)
    return out, html


def _run(chromium: str, tmp: Path, url: str, *action: str, budget_ms: int = 4000) -> str:
    cmd = [
        chromium,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--disable-quic",
        "--disable-dev-shm-usage",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--proxy-server=127.0.0.1:9",
        "--host-resolver-rules=MAP * ~NOTFOUND",
        "--hide-scrollbars",
        "--force-device-scale-factor=1",
        "--user-data-dir=PROFILE",
        f"--window-size={WINDOW[0]},{WINDOW[1]}",
        f"--virtual-time-budget={budget_ms}",
        *action,
        url,
    ]
    # A headless Chromium started while the other xdist worker loads both cores can
    # stall before it renders (seen once in a full-suite run): one retry, with a
    # fresh profile (a killed browser leaves its profile locked) and more time.
    for attempt in (1, 2):
        profile = f"--user-data-dir={tmp / f'profile{attempt}'}"
        try:
            proc = subprocess.run(
                [profile if a == "--user-data-dir=PROFILE" else a for a in cmd],
                capture_output=True,
                text=True,
                timeout=90 * attempt,
            )
            break
        except subprocess.TimeoutExpired:
            if attempt == 2:
                raise
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def _with_script(html: str, script: str, path: Path) -> str:
    i = html.rfind("</body>")
    path.write_text(html[:i] + f"<script>\n{script}\n</script>\n" + html[i:], encoding="utf-8")
    return path.as_uri()


_SEEK = """
(function () {
  // The legend's colour swatches would count as arrow pixels: hide it.
  document.getElementById("ttcaf-overlay").style.display = "none";
  // Once every command of the scene is applied (scene_loaded, the page's own promise):
  // seeking as soon as the animation is there let the static transforms applied after
  // it put back the static pose over the seeked one (the player paused, for good).
  scene_loaded.then(function () {
    var a = viewer.animator;
    a.pause();
    a.seek(%(t)r);
    a.display_progress(%(t)r);
  });
})();
"""

_CLOCK = """
(function () {
  function report(obj) {
    var el = document.createElement("pre");
    el.id = "probe";
    el.textContent = JSON.stringify(obj);
    document.body.appendChild(el);
  }
  // The commands in the order the page applies them (it applies them after this
  // script has run: once they are all decoded).
  var applied = [], handle = viewer.handle_command.bind(viewer);
  viewer.handle_command = function (cmd) {
    applied.push([cmd.type, cmd.path || ""]);
    return handle(cmd);
  };
  var start = performance.now();
  function first() {
    var a = viewer.animator;
    if (!(a && a.actions.length > 0)) {
      if (performance.now() - start > 20000) { report({error: "no animation"}); return; }
      setTimeout(first, 20);
      return;
    }
    var playing = a.playing;
    a.update();
    var t1 = a.actions[0].time, p1 = performance.now();
    setTimeout(function () {
      a.update();
      var t2 = a.actions[0].time, p2 = performance.now();
      report({playing: playing, duration: a.duration, t1: t1, t2: t2,
              rate: (t2 - t1) / ((p2 - p1) / 1000), applied: applied});
    }, 1000);
  }
  first();
})();
"""


def _screenshot(chromium, tmp: Path, html: str, t: float) -> np.ndarray:
    from PIL import Image

    url = _with_script(html, _SEEK % {"t": t}, tmp / f"seek_{t:g}.html")
    png = tmp / f"replay_{t:g}.png"
    _run(chromium, tmp, url, f"--screenshot={png}")
    with Image.open(png) as im:
        return np.asarray(im.convert("RGB")).copy()


def _masks(img: np.ndarray) -> dict[str, np.ndarray]:
    """Pixels of the arrow colours (solid areas, not 1-px lines) and of the robot's orange."""
    from PIL import Image, ImageFilter

    hsv = np.asarray(Image.fromarray(img).convert("HSV")).astype(int)
    h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    vivid = (s > 110) & (v > 60)

    def hue(lo, hi):
        return vivid & (h >= lo) & (h <= hi) if lo <= hi else vivid & ((h >= lo) | (h <= hi))

    raw = {  # PIL hue 0..255: red 0, orange ~20, green ~85, blue ~145
        "red": hue(248, 6),
        "orange": hue(12, 30),
        "green": hue(70, 100),
        "blue": hue(135, 160),
    }
    solid = {}
    for k, m in raw.items():  # erode: keep pixels whose 3x3 neighbourhood is all that colour
        im = Image.fromarray((m * 255).astype(np.uint8)).filter(ImageFilter.MinFilter(3))
        solid[k] = np.asarray(im) > 0
    return solid


@pytest.fixture(scope="module")
def shots(chromium, page):
    out, html = page
    return _screenshot(chromium, out, html, 0.0), _screenshot(chromium, out, html, 10.0)


def test_scene_is_rendered(shots):
    for img in shots:
        assert img.shape[:2] == (WINDOW[1], WINDOW[0])
        colors, counts = np.unique(img.reshape(-1, 3), axis=0, return_counts=True)
        background = colors[np.argmax(counts)]
        assert np.all(background > 230)  # the light uniform background
        not_bg = np.any(np.abs(img.astype(int) - background) > 30, axis=2)
        assert not_bg.mean() > 0.02, "blank scene"
        assert img.std() > 10


def test_arrows_and_robot_visible(shots):
    for img in shots:
        m = _masks(img)
        for colour in ("red", "green", "blue"):  # f, f_d, f_hat arrows
            assert m[colour].sum() > 10, colour
        assert m["orange"].sum() > 30  # the joint spheres of the bundled arm


def test_robot_moved_between_replay_times(shots):
    a, b = shots
    diff = np.any(np.abs(a.astype(int) - b.astype(int)) > 40, axis=2)
    assert diff.mean() > 0.005
    # The tip goes down the wall (z from 1 to 0 at t = 10 s): the orange spheres
    # and the arrows move down the picture.
    for colour in ("orange", "red"):
        ya = np.nonzero(_masks(a)[colour])[0].mean()
        yb = np.nonzero(_masks(b)[colour])[0].mean()
        assert yb - ya > 40, (colour, ya, yb)


def test_plays_by_itself_in_real_time(chromium, page):
    out, html = page
    url = _with_script(html, _CLOCK, out / "clock.html")
    dom = _run(chromium, out, url, "--dump-dom", budget_ms=6000)
    m = re.search(r'<pre id="probe">(.*?)</pre>', dom)
    assert m, dom[-500:]
    probe = json.loads(html_lib.unescape(m.group(1)))
    assert "error" not in probe, probe
    assert probe["playing"] is True  # started without any interaction
    assert probe["duration"] == pytest.approx(12.0, abs=1 / 30)  # 12 s of simulation ...
    assert probe["rate"] == pytest.approx(1.0, abs=0.1)  # ... played at 1 s per s
    # Every command applied once, in the page's order (the animation last).
    assert probe["applied"] == [[c["type"], c.get("path", "")] for c in html_commands(html)]
