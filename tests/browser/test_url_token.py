"""A sign-in link's token does not stay in the address bar, on any page."""

from __future__ import annotations

import pytest


@pytest.mark.parametrize("path", ["/", "/apm"])
def test_the_token_is_taken_out_of_the_address(live_server, browser, path: str) -> None:
    token = live_server.labeller()
    context = browser.new_context()
    try:
        page = context.new_page()
        with page.expect_response(lambda r: "/api/" in r.url and r.status == 200):
            page.goto(f"{live_server.url}{path}?token={token}")
        page.wait_for_function("!location.search.includes('token')")
        assert token not in page.url
        assert page.evaluate("localStorage.getItem('pickgrid.token')") == token
    finally:
        context.close()
