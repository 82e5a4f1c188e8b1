"""Headless Chromium for the page tests (Debian's ``chromium`` + ``chromium-driver``, selenium),
and the screenshot of the committed reference page::

    python -m tests.page.chromium PAGE.html OUT.png [--width 1280] [--height 1600] [--scroll-to ID]

WebGL runs on SwiftShader (software GL), so the 3-D viewers draw without a GPU.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import shutil
import time
from collections.abc import Iterator
from pathlib import Path

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
DRIVER_NAMES = ("chromedriver", "chromium-driver")
FLAGS = ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--hide-scrollbars", "--force-device-scale-factor=1")


def _which(env: str, names: tuple[str, ...]) -> str | None:
    if os.environ.get(env):
        return shutil.which(os.environ[env])  # None when it names nothing runnable
    return next((p for p in map(shutil.which, names) if p), None)


def missing() -> str | None:
    """Why the browser tests cannot run here, or None when they can."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[dev]')"
    if _which("CHROMIUM", CHROMIUM_NAMES) is None:
        return "no Chromium installed (apt-get install chromium chromium-driver; or set CHROMIUM)"
    if _which("CHROMEDRIVER", DRIVER_NAMES) is None:
        return "no chromedriver installed (apt-get install chromium-driver; or set CHROMEDRIVER)"
    return None


@contextlib.contextmanager
def browser(width: int = 1280, height: int = 1000) -> Iterator[object]:
    """A headless Chromium driven by selenium, with the browser console log kept."""
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    options = Options()
    for flag in (*FLAGS, f"--window-size={width},{height}"):
        options.add_argument(flag)
    options.binary_location = _which("CHROMIUM", CHROMIUM_NAMES)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(_which("CHROMEDRIVER", DRIVER_NAMES)))
    try:
        yield driver
    finally:
        driver.quit()


def wait_for_viewers(driver, timeout_s: float = 60.0) -> int:
    """Viewers drawn (the page's ``data-viewers-drawn``), waiting for plotly to finish."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        done = driver.execute_script("return document.body.getAttribute('data-viewers-drawn')")
        if done is not None:
            return int(done)
        time.sleep(0.2)
    raise TimeoutError(f"the 3-D viewers were not drawn within {timeout_s:g} s")


def screenshot(driver):
    """The viewport as a PIL image."""
    from PIL import Image

    return Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("page", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=1600)
    ap.add_argument("--scroll-to", default=None, help="element id to scroll to the top first")
    args = ap.parse_args()
    with browser(args.width, args.height) as driver:
        driver.get(args.page.resolve().as_uri())
        if driver.execute_script("return document.querySelector('.viewer') !== null"):
            wait_for_viewers(driver)
        if args.scroll_to:
            driver.execute_script("document.getElementById(arguments[0]).scrollIntoView()", args.scroll_to)
            time.sleep(0.5)
        image = screenshot(driver)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    image.quantize(colors=128).save(args.out, optimize=True)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
