"""The built leaderboard page in a real headless Chromium: one row per entry, sorting, no XSS.

Needs Debian's ``chromium`` and ``chromium-driver`` packages (``apt-get install -y
--no-install-recommends chromium chromium-driver``) and the ``selenium`` Python package.
Nothing is downloaded: Selenium gets the system chromedriver and browser paths, and
Selenium Manager runs offline. The tests FAIL (not skip) when any of them is missing.
"""

import os
import shutil
import tempfile

import leaderboard_fixtures as F
import pytest

from swarm_bench.leaderboard import build

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
_INSTALL = ("install it: apt-get install -y --no-install-recommends chromium chromium-driver "
            "(and pip install selenium)")
_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
          "--disable-background-networking", "--disable-component-update", "--disable-sync",
          "--disable-dev-shm-usage", "--window-size=1400,1000")


def _require_browser(chromium: str, chromedriver: str) -> None:
    """``pytest.fail`` (never skip) with the install command when a binary is missing."""
    for path, what in ((chromium, "chromium"), (chromedriver, "chromedriver")):
        if not (os.path.isfile(path) and os.access(path, os.X_OK)):
            pytest.fail(f"{what} not found at {path}: the leaderboard browser test needs it; {_INSTALL}")


def test_missing_browser_fails_with_install_hint(tmp_path):
    with pytest.raises(pytest.fail.Exception, match="apt-get install .*chromium chromium-driver"):
        _require_browser(str(tmp_path / "no-chromium"), CHROMEDRIVER)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    _require_browser(CHROMIUM, CHROMEDRIVER)
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.fail(f"selenium is not installed: pip install selenium (dev extra); {_INSTALL}")
    os.environ["SE_OFFLINE"] = "true"  # Selenium Manager must never try to download a browser/driver

    root = tmp_path_factory.mktemp("lbb")
    board_path, subs, _ = F.standard_site(root)
    out = root / "site"
    n, _ = build.build(subs, out, build.board_mod.load_board(board_path))
    assert n == 4

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    profile = tempfile.mkdtemp(prefix="chromium-profile-", dir=root)
    for flag in (*_FLAGS, f"--user-data-dir={profile}"):
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=opts)
    try:
        # Count alert() calls from the very start of the document (before any page script).
        driver.execute_cdp_cmd("Page.addScriptToEvaluateOnNewDocument", {"source": (
            "window.__alerts = 0; window.alert = function () { window.__alerts += 1; };")})
        driver.get((out / "index.html").as_uri())
        yield driver
    finally:
        driver.quit()


def _column(driver, col):
    return driver.execute_script(
        "return Array.from(document.querySelectorAll('#leaderboard tbody tr'))"
        ".map(r => r.cells[arguments[0]].getAttribute('data-sort'));", col)


def _header_index(driver, label):
    heads = driver.execute_script(
        "return Array.from(document.querySelectorAll('#leaderboard thead th'))"
        ".map(h => h.textContent.trim());")
    return heads.index(label)


def _click_header(driver, col):
    driver.find_elements("css selector", "#leaderboard thead th")[col].click()


def test_one_row_per_entry_in_rank_order(page):
    rows = page.find_elements("css selector", "#leaderboard tbody tr")
    assert len(rows) == 4
    assert [r.get_attribute("data-folder") for r in rows] == [
        "20260102_strong", "20260101_base", "20260104_xss", "20260103_weak"]
    assert _column(page, 0) == ["1", "2", "3", "4"]


def test_hostile_method_name_is_literal_text(page):
    assert page.execute_script("return window.__alerts;") == 0
    imgs = page.execute_script(
        "return Array.from(document.images).map(i => i.getAttribute('src').slice(0, 22));")
    assert imgs == ["data:image/png;base64,"] * 2  # only the two plots; no injected <img>
    assert page.find_elements("css selector", "#leaderboard img, #leaderboard script") == []
    row = page.find_element("css selector", 'tr[data-folder="20260104_xss"]')
    cell = row.find_elements("css selector", "td")[1]
    assert cell.text.startswith(F.XSS_NAME)
    assert cell.find_elements("css selector", "a") == []  # javascript: URL was not linked
    assert cell.get_attribute("title") == '"><script>alert(2)</script>'
    # Plots are rendered (decoded) despite the strict CSP.
    assert page.execute_script(
        "return Array.from(document.images).every(i => i.complete && i.naturalWidth > 0);")


def test_header_click_sorts_numerically_both_ways(page):
    col = _header_index(page, "Env steps / seed (all tasks)")
    _click_header(page, col)
    asc = [int(v) for v in _column(page, col)]
    # Numeric order: 9000 < 500000 (text order would put "9000" last).
    assert asc == sorted(asc) and asc[0] == 9000
    th = page.find_elements("css selector", "#leaderboard thead th")[col]
    assert th.get_attribute("aria-sort") == "ascending"
    _click_header(page, col)
    desc = [int(v) for v in _column(page, col)]
    assert desc == sorted(desc, reverse=True) and th.get_attribute("aria-sort") == "descending"

    agg = _header_index(page, "Aggregate IQM [95% CI]")
    _click_header(page, agg)
    vals = [float(v) for v in _column(page, agg)]
    assert vals == sorted(vals) and vals[0] < 0  # the worse-than-random entry first
    assert page.find_elements("css selector", "#leaderboard tbody tr")[0].get_attribute("data-folder") \
        == "20260103_weak"


def test_text_column_and_missing_values(page):
    method = _header_index(page, "Method")
    _click_header(page, method)
    names = _column(page, method)
    assert names == sorted(names)
    # P(> leader) is empty for the leader: it stays last whatever the direction.
    poi = _header_index(page, "P(> leader) [95% CI]")
    for _ in range(2):
        _click_header(page, poi)
        vals = _column(page, poi)
        assert vals[-1] == "" and all(v != "" for v in vals[:-1])
        nums = [float(v) for v in vals[:-1]]
        th = page.find_elements("css selector", "#leaderboard thead th")[poi]
        direction = th.get_attribute("aria-sort")
        assert nums == sorted(nums, reverse=direction == "descending")
    assert len(page.find_elements("css selector", "#leaderboard tbody tr")) == 4
