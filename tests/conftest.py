"""Fixtures of the cross-package tests in this directory (the root conftest.py has the rest)."""
from collections.abc import Iterator

from browser_page import chrome  # tests/tools, on sys.path by the root conftest.py
import pytest


@pytest.fixture
def browser() -> Iterator[object]:
    """A headless Chromium (Selenium 4, the OS's chromedriver); skips with one line without."""
    driver, why = chrome()
    if driver is None:
        pytest.skip(why)
    yield driver
    driver.quit()
