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


def test_redoc_loads_from_this_server_only(page, server, watch):
    # ReDoc's sidebar asks for its maker's logo from a CDN: the page's policy refuses it
    # (a console message), so no request is sent
    watch.allow_refused_by_csp.append(r"^https://cdn\.redoc\.ly/redoc/logo-mini\.svg$")
    page.goto(f"{server.url}/redoc")
    expect(page.get_by_role("heading", name="SynergyFit", exact=False).first).to_be_visible()
    expect(page.get_by_text("/api/auth/token").first).to_be_attached()
    screenshot(page, "31-docs-redoc", full_page=False)  # the whole reference is very long
