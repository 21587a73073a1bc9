"""The built site in a real browser: headless Chromium (Debian's package, driven by
Playwright) opens the home page, a tutorial and a results page of ``site/`` served on
localhost, and every page loads with no console error, no failed request and no page
error, every image is decoded (a figure that failed to render or to copy has no pixels),
and the page and each figure are not blank.

Marked ``browser`` (``make test`` leaves it out): ``make docs-browser`` runs it after
``make docs``, and CI runs both (``.ci/run``)."""

import functools
import http.server
import io
import shutil
import threading
from pathlib import Path

import numpy as np
import pytest
from matplotlib import image

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "site"
PAGES = ("index.html", "tutorials/01-paper-to-simulation.html", "results/reproduction.html")
#: Headless Chromium as root on this machine: no sandbox (root), no GPU, and no background
#: connections (the network is closed: they would fail, many at a time).
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def blank(png: bytes) -> bool:
    """Whether a screenshot shows (almost) one colour: a figure that did not render.

    A rendered figure has axes, text and lines: its pixels spread over many values. The
    bound, a standard deviation of 1 % of the intensity range, lies far below any page or
    plot (white with black text is about 30 %) and above a flat colour (0)."""
    pixels = image.imread(io.BytesIO(png), format="png")[..., :3]
    return float(pixels.std()) < 0.01 or len(np.unique(pixels.reshape(-1, 3), axis=0)) < 3


@pytest.fixture(scope="module")
def server():
    if not (SITE / "index.html").is_file():
        pytest.fail("no site/index.html: run make docs first")
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):  # no access log in the test output
            pass

    handler = functools.partial(Quiet, directory=str(SITE))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


@pytest.fixture(scope="module")
def browser():
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.fail("no chromium: make chromium (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=chromium, args=FLAGS)
        yield b
        b.close()


def test_blank_tells_a_flat_image_from_a_figure():
    flat = io.BytesIO()
    image.imsave(flat, np.ones((20, 30, 3)), format="png")
    drawn = np.ones((20, 30, 3))
    drawn[5:15, 5:25] = [0.1, 0.3, 0.8]
    drawn[10, :] = 0.0
    figure = io.BytesIO()
    image.imsave(figure, drawn, format="png")
    assert blank(flat.getvalue()) and not blank(figure.getvalue())


@pytest.mark.parametrize("path", PAGES)
def test_page_and_its_figures_render(server, browser, path):
    page = browser.new_page(viewport={"width": 1280, "height": 1000})
    problems = []
    page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}")
            if m.type in ("error", "warning") else None)
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    page.on("requestfailed", lambda r: problems.append(f"failed request: {r.url}"))
    page.on("response", lambda r: problems.append(f"HTTP {r.status}: {r.url}")
            if r.status >= 400 else None)
    response = page.goto(f"{server}/{path}", wait_until="networkidle")
    assert response is not None and response.ok, path
    images = page.eval_on_selector_all(
        "img", "els => els.map(e => [e.currentSrc, e.complete, e.naturalWidth])")
    assert images, f"{path}: no figure"
    undecoded = [src for src, complete, width in images if not (complete and width > 0)]
    assert not undecoded, f"{path}: figures that did not load: {undecoded}"
    assert not blank(page.screenshot()), f"{path}: the page is blank"
    for k in range(len(images)):
        figure = page.locator("img").nth(k)
        figure.scroll_into_view_if_needed()
        assert not blank(figure.screenshot()), f"{path}: figure {images[k][0]} is blank"
    page.close()
    assert not problems, f"{path}: {problems}"
