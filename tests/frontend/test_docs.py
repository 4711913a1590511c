"""The API documentation loads with no internet: Swagger UI and ReDoc come from
this server; the `page` fixture fails the test on any request that leaves loopback."""

from playwright.sync_api import expect

from tests.browser import screenshot


def test_swagger_ui_loads_from_this_server_only(page, server):
    page.goto(f"{server.url}/docs")
    expect(page.locator(".swagger-ui .title")).to_contain_text("SynergyFit")
    expect(page.locator(".opblock-summary-path", has_text="/api/auth/token")).to_be_visible()
    expect(page.get_by_role("button", name="Authorize")).to_be_visible()
    screenshot(page, "30-docs-swagger")


def test_redoc_loads_from_this_server_only_with_a_clean_console(page, server):
    # the `page` fixture fails on any console error: a logo refused by the page's policy
    # would be one
    page.goto(f"{server.url}/redoc")
    title = page.get_by_role("heading", name="SynergyFit", exact=False).first
    expect(title).to_be_visible(timeout=30_000)  # the whole reference is drawn first
    expect(page.get_by_text("/api/auth/token").first).to_be_attached()
    expect(page.get_by_text("API docs by Redocly")).to_be_attached()  # the sidebar is drawn
    assert page.locator("img[alt='redocly logo']").count() == 0
    screenshot(page, "31-docs-redoc", full_page=False)  # the whole reference is very long
