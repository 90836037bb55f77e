"""A headless Chromium on the dashboard's page, for tests (Selenium 4, the OS's chromedriver).

The page is read as the browser has it: the Bokeh models of the document the page's BokehJS
holds (``read_page``). ``chrome()`` starts the browser, or says in one line why it cannot
(the ``browser`` fixture of tests/conftest.py skips with that line).
"""
from pathlib import Path
import re
import shutil
import time
import urllib.request

CHROMEDRIVER = shutil.which('chromedriver') or '/usr/bin/chromedriver'
CHROMIUM = shutil.which('chromium') or shutil.which('chromium-browser')
READ_PAGE = """
const doc = window.Bokeh && Bokeh.documents && Bokeh.documents[0];
if (!doc) return null;
const banner = doc.get_model_by_name('banner ' + arguments[0]);
const teeth = doc.get_model_by_name('teeth ' + arguments[0]);
const facts = doc.get_model_by_name('facts ' + arguments[0]);
if (!banner || !teeth || !facts) return null;
const level = key => { const s = doc.get_model_by_name(key + ' ' + arguments[0]);
                       return s && s.visible ? s.location : null; };
const ma = doc.get_model_by_name('signals ' + arguments[0]).data.ma;
return {banner: banner.text, facts: facts.text, marks: Array.from(teeth.data.mark),
        levels: ['ma_baseline_mm_s', 'ma_detect_level_mm_s', 'ma_zone_threshold_mm_s'].map(level),
        ma_max: ma.length ? Math.max(...ma) : null,
        resources: performance.getEntriesByType('resource').map(e => e.name)};
"""


def wait_http(url: str, timeout: float = 30.0) -> None:
    """Until ``url`` answers 200."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(0.3)
    raise AssertionError(f'{url} did not answer within {timeout} s')


def chrome() -> tuple[object | None, str]:
    """(a headless Chromium driven by Selenium, '') or (None, the one-line reason there is none)."""
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        return None, 'selenium is not installed (requirements.txt)'
    if CHROMIUM is None or not Path(CHROMEDRIVER).exists():
        return None, ('no Chromium/chromedriver on this machine (Debian: apt-get install '
                      'chromium chromium-driver; scripts/bootstrap does it as root)')
    opts = webdriver.ChromeOptions()
    for arg in ('--headless=new', '--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage',
                '--window-size=1000,1500', '--no-proxy-server'):
        opts.add_argument(arg)
    opts.binary_location = CHROMIUM
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts), ''


def read_page(driver, ns: str = '/'):
    """What the browser's copy of the page holds for the rig ``ns`` (None before it exists)."""
    return driver.execute_script(READ_PAGE, ns)


def banner_state(page) -> str:
    """The banner's state word."""
    m = re.search(r'class="state"[^>]*>(\w+)<', page['banner'])
    return m.group(1) if m else ''


