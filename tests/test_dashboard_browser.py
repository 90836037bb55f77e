"""The dashboard in a real headless browser (issue 12 item 1): sim -> monitor -> dashboard.

Chromium from the OS packages (Debian: chromium, chromium-driver; scripts/bootstrap installs
them as root) driven by Selenium 4 through the system chromedriver. The page is read as the
browser has it: the Bokeh models of the document the page's BokehJS holds (banner text, the
per-tooth marks of the pinion picture, the depth line) and the resources it loaded.
Screenshots are saved under the test's tmp_path and their paths printed.
"""
import json
import re
import time

from browser_page import banner_state, read_page, wait_http  # tests/tools (conftest)
from free_port import free_port  # tests/tools (conftest)
import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')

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
        # the signals are redrawn at most every 0.5 s, after the banner: wait for both
        if page and banner_state(page) == 'CRACK' and 'depth 0.' in page['facts'] \
                and page['ma_max'] is not None:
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
