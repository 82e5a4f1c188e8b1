"""The page in a real browser (headless Chromium): it loads without console errors, a table and a
plot are visible, the 3-D viewers draw (non-blank WebGL pixels in a screenshot), a drill-down
link opens its section, and nothing is fetched from the network."""

from __future__ import annotations

import os

import numpy as np
import pytest

from . import chromium


@pytest.fixture(scope="module")
def driver(built_page):
    reason = chromium.missing()
    if reason is not None and os.environ.get("GGN_REQUIRE_CHROMIUM"):
        pytest.fail(f"GGN_REQUIRE_CHROMIUM is set but {reason}")
    if reason is not None:
        pytest.skip(reason)
    with chromium.browser(1280, 1000) as d:
        d.get(built_page.path.as_uri())
        yield d


def test_page_loads_without_console_errors_and_fetches_nothing(driver, built_page) -> None:
    assert chromium.wait_for_viewers(driver) == built_page.request.max_3d
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == []
    fetched = driver.execute_script("return performance.getEntriesByType('resource').map(e => e.name)")
    assert [u for u in fetched if not u.startswith(("data:", "file:", "blob:"))] == []


def test_a_table_and_a_plot_are_visible(driver) -> None:
    from selenium.webdriver.common.by import By

    table = driver.find_element(By.CSS_SELECTOR, "#tables ~ .tw table")
    assert table.is_displayed() and table.size["height"] > 40 and "allegro" in table.text
    plot = driver.find_element(By.CSS_SELECTOR, 'img[alt="success"]')
    driver.execute_script("arguments[0].scrollIntoView()", plot)
    assert plot.is_displayed() and driver.execute_script("return arguments[0].naturalWidth", plot) > 300


def test_the_3d_viewer_draws_the_hand(driver, built_page) -> None:
    from selenium.webdriver.common.by import By

    chromium.wait_for_viewers(driver)
    viewer = driver.find_elements(By.CSS_SELECTOR, ".viewer")[0]
    driver.execute_script("arguments[0].scrollIntoView()", viewer)
    canvases = viewer.find_elements(By.TAG_NAME, "canvas")
    assert canvases, "plotly drew no canvas"
    gl = driver.execute_script("return arguments[0].getContext('webgl') || arguments[0].getContext('webgl2')",
                               canvases[0])
    assert gl is not None, "the viewer's canvas is not a WebGL canvas"
    shot = np.asarray(chromium.screenshot(driver), dtype=np.int16)
    r = driver.execute_script("const b = arguments[0].getBoundingClientRect(); "
                              "return [b.left, b.top, b.width, b.height]", viewer)
    x, y, w, h = (int(round(v)) for v in r)
    crop = shot[max(y, 0):y + h, max(x, 0):x + w]
    assert crop.size and crop.std() > 10  # not blank
    red, green, blue = crop[..., 0], crop[..., 1], crop[..., 2]
    hand = ((green - red > 40) & (green - blue > 40)) | ((red - green > 60) & (red - blue > 60))
    assert hand.sum() > 500, "no green or red hand pixels in the viewer"


def test_a_drill_down_link_opens_its_section(driver) -> None:
    from selenium.webdriver.common.by import By

    link = driver.find_element(By.CSS_SELECTOR, '#objects ~ .grid a[href^="#d"]')
    section = driver.find_element(By.ID, link.get_attribute("href").split("#", 1)[1])
    assert not section.is_displayed()
    driver.execute_script("arguments[0].scrollIntoView()", link)
    link.click()
    assert section.is_displayed()
    assert link.text in section.text and "Success" in section.text


def test_a_missing_browser_is_named_in_the_skip_reason(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CHROMIUM", "/nonexistent/chromium")
    assert "no Chromium installed" in str(chromium.missing())
