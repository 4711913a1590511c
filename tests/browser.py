"""How every browser test launches Debian's Chromium (Playwright's own download does not
work here): headless, and with the background networking that this closed network refuses
turned off; and what the dashboard's tests do on a page: sign in, read a chart, take a
screenshot."""

from pathlib import Path

from tests.helpers import ADMIN_EMAIL, ADMIN_PASSWORD, poll_until

SCREENSHOTS = Path(__file__).resolve().parent.parent / "artifacts" / "screenshots"

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def launch(playwright):
    return playwright.chromium.launch(
        executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS
    )


def sign_in(page, server, password: str = ADMIN_PASSWORD) -> None:
    """Sign in as the first admin through the dashboard's own form."""
    page.goto(f"{server.url}/#/patients")
    page.get_by_label("Email").fill(ADMIN_EMAIL)
    page.get_by_label("Password").fill(password)
    page.get_by_role("button", name="Sign in").click()


def points(page, chart: str) -> int:
    return int(page.locator(f"figure[data-chart='{chart}']").get_attribute("data-points"))


def wait_for_points(page, chart: str, at_least: int, timeout_s: float = 15) -> int:
    return poll_until(
        lambda: (n := points(page, chart)) >= at_least and n,
        timeout_s,
        f"the {chart} chart's {at_least} points",
    )


def screenshot(page, name: str, full_page: bool = True) -> Path:
    """Save a screenshot (of the whole page, or of what the window shows) in
    artifacts/screenshots/ (gitignored)."""
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    path = SCREENSHOTS / f"{name}.png"
    page.screenshot(path=str(path), full_page=full_page)
    return path


def element_screenshot(page, locator, name: str) -> Path:
    """Save a screenshot of the part of the page an element covers (a frame, a chart) in
    artifacts/screenshots/; clipped from the page, so a frame that keeps redrawing (the 3D
    view) need not hold still first."""
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    path = SCREENSHOTS / f"{name}.png"
    locator.evaluate("element => element.scrollIntoView({block: 'center'})")
    page.screenshot(path=str(path), clip=locator.bounding_box())
    return path
