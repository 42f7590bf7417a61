"""Browser-test plumbing: one ``cmech serve`` and one Chromium for the whole session, a fresh page
(context) per test, and a screenshot of each failure in /tmp."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from webtools import CHROMIUM, CHROMIUM_ARGS, TIMEOUT, serve


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    setattr(item, f"rep_{report.when}", report)


def _need_browser():
    if not CHROMIUM.exists():
        pytest.skip("browser tests need Debian's chromium at /usr/bin/chromium (apt-get install -y chromium)")
    return pytest.importorskip("playwright.sync_api", reason="browser tests need the playwright package")


@pytest.fixture(scope="session")
def base_url():
    given = os.environ.get("CMECH_WEB_URL")
    if given:
        yield given.rstrip("/")
        return
    with serve("--no-viser") as url:
        yield url


@pytest.fixture(scope="session")
def browser():
    sync_api = _need_browser()
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


def open_page(browser, base_url, request, *, path="/", init_script=None, **context_args):
    """A new context and page at ``path`` once the editor is ready; yields the page, then checks for page errors.
    ``init_script``: JavaScript run in the page before its own scripts (e.g. a stand-in for a route)."""
    args = {"viewport": {"width": 1400, "height": 860}, "accept_downloads": True} | context_args
    context = browser.new_context(**args)
    if init_script:
        context.add_init_script(init_script)
    pg = context.new_page()
    problems: list[str] = []
    pg.on("pageerror", lambda exc: problems.append(f"page error: {exc}"))
    pg.goto(f"{base_url}{path}")
    pg.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
    try:
        yield pg
        rep = getattr(request.node, "rep_call", None)
        if rep is not None and rep.failed:
            shot = Path("/tmp") / f"cmech-web-{request.node.name}.png"
            pg.screenshot(path=str(shot))
            print(f"screenshot of the failure: {shot}")
    finally:
        context.close()
    assert not problems, problems


@pytest.fixture
def page(browser, base_url, request):
    yield from open_page(browser, base_url, request)
