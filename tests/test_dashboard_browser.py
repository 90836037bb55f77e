"""The dashboard in a real headless browser (issue 12 item 1): sim -> monitor -> dashboard.

Chromium from the OS packages (Debian: chromium, chromium-driver; scripts/bootstrap installs
them as root) driven by Selenium 4 through the system chromedriver. The page is read as the
browser has it: the Bokeh models of the document the page's BokehJS holds (banner text, the
per-tooth marks of the pinion picture, the depth line) and the resources it loaded.
Screenshots are saved under the test's tmp_path and their paths printed.
"""
import json
from pathlib import Path
import re
import shutil
import time
import urllib.request

from free_port import free_port  # tests/tools (conftest)
import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')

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


@pytest.fixture
def browser():
    """A headless Chromium driven by Selenium; skips (one line) where there is none."""
    webdriver = pytest.importorskip('selenium.webdriver', reason='selenium is not installed')
    if CHROMIUM is None or not Path(CHROMEDRIVER).exists():
        pytest.skip('no Chromium/chromedriver on this machine (Debian: apt-get install '
                    'chromium chromium-driver; scripts/bootstrap does it as root)')
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    for arg in ('--headless=new', '--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage',
                '--window-size=1000,1500', '--no-proxy-server'):
        opts.add_argument(arg)
    opts.binary_location = CHROMIUM
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    yield driver
    driver.quit()


def read_page(driver, ns: str = '/'):
    """What the browser's copy of the page holds for the rig ``ns`` (None before it exists)."""
    return driver.execute_script(READ_PAGE, ns)


def banner_state(page) -> str:
    """The banner's state word."""
    m = re.search(r'class="state"[^>]*>(\w+)<', page['banner'])
    return m.group(1) if m else ''


def test_browser_shows_crack_on_tooth_15_then_stale(processes, browser, curves_cache_dir,
                                                   tmp_path):
    port = free_port()
    url = f'http://127.0.0.1:{port}/'
    processes.node('gear_te_monitor', 'monitor', '--ros-args',
                   '-p', f'curves_cache:={curves_cache_dir}')
    sim = processes.node('gear_sim', 'sim', '--ros-args', '-p', 'crack_tooth:=15',
                         '-p', 'crack_depth:=0.8', '-p', 'seed:=7')
    processes.node('gear_dashboard', 'dashboard', '--ros-args', '-p', f'port:={port}')
    wait_http(url)
    browser.get(url)

    deadline, page = time.monotonic() + 150, None
    while time.monotonic() < deadline:
        page = read_page(browser)
        if page and banner_state(page) == 'CRACK' and 'depth 0.' in page['facts']:
            break
        time.sleep(0.5)
    shot = tmp_path / 'dashboard_crack.png'
    browser.save_screenshot(str(shot))
    print(f'\nscreenshot (CRACK): {shot}')
    assert page and banner_state(page) == 'CRACK', page
    # Tooth 15 is the one marked cracked on the pinion picture (the marks are 1-based teeth).
    assert page['marks'][14] == 'cracked', page['marks']
    assert page['marks'].count('cracked') == 1
    depth = float(re.search(r'depth (\d\.\d\d)', page['facts']).group(1))
    assert abs(depth - 0.8) <= 0.07, page['facts']  # the monitor's tolerance (test_ros_habits)
    # The moving average is drawn with the monitor's levels: baseline < zone threshold, and
    # the peak of a detected crack reaches the detection level (model.md 6).
    base, detect, zone = page['levels']
    assert None not in (base, detect, zone, page['ma_max']), page['levels']
    assert base < zone < page['ma_max'] and base < detect <= page['ma_max']
    # Every resource the page loaded came from the dashboard itself: no CDN, no internet.
    assert page['resources'] and all(r.startswith(url) or r.startswith(url.replace(
        'http', 'ws')) for r in page['resources']), json.dumps(page['resources'])[:500]

    processes.stop(sim)
    t_stop = time.monotonic()
    while time.monotonic() - t_stop < 10:
        page = read_page(browser)
        if page and banner_state(page) == 'STALE':
            break
        time.sleep(0.2)
    took = time.monotonic() - t_stop
    shot = tmp_path / 'dashboard_stale.png'
    browser.save_screenshot(str(shot))
    print(f'screenshot (STALE, {took:.1f} s after the sim stopped): {shot}')
    assert banner_state(page) == 'STALE', page['banner']
    # Monitor: STALE after stale_timeout_s (1 s) of silence; page: next poll (0.1 s).
    assert took <= 5.0
    assert page['marks'].count('cracked') == 0  # a stale rig marks no tooth


def test_browser_shows_two_namespaced_rigs_side_by_side(processes, browser, curves_cache_dir,
                                                       tmp_path):
    """rig_a (tooth 15 cracked, 0.8) and rig_b (healthy), found on /diagnostics."""
    port = free_port()
    url = f'http://127.0.0.1:{port}/'
    rigs = {'/rig_a': ('15', '0.8'), '/rig_b': ('15', '0.0')}
    for ns, (tooth, depth) in rigs.items():
        processes.node('gear_te_monitor', 'monitor', '--ros-args', '-r', f'__ns:={ns}',
                       '-p', f'curves_cache:={curves_cache_dir}')
        processes.node('gear_sim', 'sim', '--ros-args', '-r', f'__ns:={ns}',
                       '-p', f'crack_tooth:={tooth}', '-p', f'crack_depth:={depth}',
                       '-p', f'seed:={len(ns) + ord(ns[-1])}')
    # No rig named: the dashboard finds both on /diagnostics (rigs:=[''] watches none first).
    processes.node('gear_dashboard', 'dashboard', '--ros-args', '-p', f'port:={port}',
                   '-p', "rigs:=['']")
    wait_http(url)
    browser.get(url)
    deadline = time.monotonic() + 150
    a = b = None
    while time.monotonic() < deadline:
        a, b = read_page(browser, '/rig_a'), read_page(browser, '/rig_b')
        if (a and b and banner_state(a) == 'CRACK' and banner_state(b) == 'HEALTHY'
                and 'depth 0.' in a['facts']):
            break
        time.sleep(0.5)
    shot = tmp_path / 'dashboard_two_rigs.png'
    browser.save_screenshot(str(shot))
    print(f'\nscreenshot (two rigs): {shot}')
    assert a and b, (a, b)
    assert banner_state(a) == 'CRACK' and banner_state(b) == 'HEALTHY', (a['banner'], b['banner'])
    assert a['marks'][14] == 'cracked' and b['marks'].count('cracked') == 0
    assert abs(float(re.search(r'depth (\d\.\d\d)', a['facts']).group(1)) - 0.8) <= 0.07
    assert '(/rig_a)' in a['banner'] and '(/rig_b)' in b['banner']
    # Side by side: the page's root is a row of one column per rig, in namespace order.
    root = browser.execute_script("""
        const root = Bokeh.documents[0].roots()[0];
        return [root.type, root.children.map(c => c.name)];""")
    assert root == ['Row', ['rig /rig_a', 'rig /rig_b']], root
