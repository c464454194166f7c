"""The report in a real browser (headless Chromium): at a 1280 px window no table makes the page
wider than the window (a wide table scrolls inside its own container), every figure is there.
Skips, saying why, where no Chromium is installed (``.ci/run`` installs it where it can)."""

import html
import json
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from fomc.report.render import build

sys.path.insert(0, str(Path(__file__).parent))
import report_tables  # noqa: E402

CHROMIUM = next((shutil.which(name) for name in ("chromium", "chromium-browser", "google-chrome",
                                                 "google-chrome-stable") if shutil.which(name)),
                None)  # fmt: skip
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium here (chromium, chromium-browser or google-chrome): the "
    "browser check is skipped; `apt-get install chromium` enables it")  # fmt: skip
WIDTH = 1280
# run after layout; the page's widths are left in an attribute that --dump-dom prints
MEASURE = """<script>
const right = [...document.querySelectorAll('div.table')].map(d => d.getBoundingClientRect().right);
const tables = [...document.querySelectorAll('table')].map(t => t.scrollWidth);
document.body.setAttribute('data-layout', JSON.stringify({
  page: document.documentElement.scrollWidth, viewport: window.innerWidth, containers: right,
  tables: tables, images: document.images.length,
  loaded: [...document.images].filter(i => i.complete && i.naturalWidth > 0).length}));
</script>"""


def _browser(*arguments, timeout=180):
    command = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
               "--disable-dev-shm-usage", f"--window-size={WIDTH},2000", *arguments]  # fmt: skip
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def wide_report(tmp_path_factory):
    """A report with wide tables: three sweep axes with long names, three controllers, stopped
    runs, every sampled column in the worst cases."""
    sweep = {"uncertainty.disturbance.amplitude.high": [0.0, 0.2, 0.0, 0.2],
             "uncertainty.theta.relative": [0.05, 0.05, 0.1, 0.1],
             "controllers.adaptive.switching.delta": [0.05, 0.05, 0.05, 0.05]}  # fmt: skip
    frame = report_tables.table(cells=4, sweep=sweep, stopped=0.25,
                                controllers=("adaptive", "linear", "pyragas"))  # fmt: skip
    store = report_tables.store(tmp_path_factory.mktemp("browser") / "store", frame)
    build(store)
    return store


def test_no_table_is_wider_than_the_window(wide_report, tmp_path):
    page = (wide_report / "report.html").read_text()
    measured = tmp_path / "measured.html"
    measured.write_text(page.replace("</body>", MEASURE + "</body>"))
    result = _browser("--virtual-time-budget=5000", "--dump-dom", measured.as_uri())
    assert result.returncode == 0, result.stderr[-2000:]
    found = re.search(r'data-layout="([^"]*)"', result.stdout)
    assert found, result.stdout[:500]
    layout = json.loads(html.unescape(found.group(1)))
    assert layout["viewport"] == WIDTH
    assert layout["page"] <= WIDTH, layout
    assert layout["containers"] and max(layout["containers"]) <= WIDTH, layout
    # the check has teeth: some table is wider than the window, and scrolls in its container
    assert max(layout["tables"]) > min(WIDTH, 1100), layout
    assert layout["images"] == layout["loaded"] == len(list((wide_report / "figures").glob(
        "*.png")))  # fmt: skip


def test_the_page_renders_at_the_window_width(wide_report, tmp_path):
    shot = tmp_path / "page.png"
    result = _browser(f"--screenshot={shot}", (wide_report / "report.html").as_uri())
    assert result.returncode == 0, result.stderr[-2000:]
    header = shot.read_bytes()[:24]
    assert header[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", header[16:24])
    assert (width, height) == (WIDTH, 2000)
    assert shot.stat().st_size > 20_000  # a page with content, not a blank one
