"""The dashboard's cost and the page's update latency (issue 12 item 1).

Starts the ``dashboard`` node and a headless Chromium on its page, and publishes, from this
process, what a monitor publishes per update (``gear/crack``, ``gear/diagnosis`` with every
KeyValue, ``gear/tsa`` and ``gear/moving_average`` of 3600 samples) at ``--rates`` updates
per second (default 1 and 20), ``--seconds`` each (default 15). Each update carries its
number in ``revolutions``; the page is watched from inside the browser (every 5 ms) and the
time an update's number first shows in the page's model is compared with the time it was
published (one clock: the same machine). Prints per rate: the dashboard process's CPU (user
+ system, % of one core), the latency median / p95 / max [s] (target <= 0.5 s) and the
fraction of updates the page showed (the page draws the latest state; at 20 updates/s it
shows about 1 in 2 at the default 0.1 s poll, by design).

Run: ``source scripts/env.sh && python bench/bench_dashboard.py [--rates 1 20] [--seconds 15]``
(needs chromium and chromium-driver: scripts/bootstrap installs them as root).
"""
import argparse
import os
from pathlib import Path
import shutil
import subprocess
import sys
import time
import urllib.request

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests' / 'tools'))
from fake_monitor import WATCH_JS, FakeMonitor  # noqa: E402
from free_port import free_port  # noqa: E402
from ros_domains import process_domain  # noqa: E402  (a domain locked per machine)


def cpu_s(pid: int) -> float:
    """User + system CPU time of a process [s]."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def main() -> int:
    """Run the rates and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--rates', type=float, nargs='+', default=[1.0, 20.0])
    ap.add_argument('--seconds', type=float, default=15.0)
    args = ap.parse_args()
    driver_path, chromium = shutil.which('chromedriver'), shutil.which('chromium')
    if not (driver_path and chromium):
        print('bench_dashboard: needs chromium and chromedriver (apt-get install chromium '
              'chromium-driver)', file=sys.stderr)
        return 2
    import rclpy
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    env = dict(os.environ, ROS_DOMAIN_ID=str(process_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(env)
    port = free_port()
    url = f'http://127.0.0.1:{port}/'
    run = str(Path(__file__).resolve().parents[1] / 'scripts' / 'ros2run')
    dash = subprocess.Popen([run, 'gear_dashboard', 'dashboard', '--ros-args', '-p',
                             f'port:={port}'], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node('bench_dashboard')
    fake = FakeMonitor(node)
    opts = webdriver.ChromeOptions()
    for arg in ('--headless=new', '--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage'):
        opts.add_argument(arg)
    opts.binary_location = chromium
    browser = None
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                urllib.request.urlopen(url, timeout=2).close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    print('bench_dashboard: the dashboard did not start', file=sys.stderr)
                    return 1
                time.sleep(0.3)
        browser = webdriver.Chrome(service=Service(driver_path), options=opts)
        browser.get(url)
        for _ in range(20):  # the page finds the rig and draws it
            fake.publish()
            rclpy.spin_once(node, timeout_sec=0.1)
        time.sleep(2.0)
        browser.execute_script(WATCH_JS, '/')
        print(f'bench_dashboard: dashboard pid {dash.pid}, page {url}, {args.seconds:g} s '
              'per rate, one headless Chromium page')
        for rate in args.rates:
            first = fake.count + 1
            c0, t0 = cpu_s(dash.pid), time.monotonic()
            next_t = t0
            while time.monotonic() - t0 < args.seconds:
                fake.publish()
                next_t += 1.0 / rate
                while time.monotonic() < next_t:
                    rclpy.spin_once(node, timeout_sec=max(0.0, next_t - time.monotonic()))
            cpu = 100.0 * (cpu_s(dash.pid) - c0) / (time.monotonic() - t0)
            time.sleep(1.0)
            seen = browser.execute_script('return window.__seen;')
            last = fake.count
            lat = np.array([seen[str(n)] - fake.sent[n] for n in range(first, last + 1)
                            if str(n) in seen])
            shown = lat.size / (last + 1 - first)
            if lat.size == 0:
                print(f'  {rate:5.1f} updates/s: CPU {cpu:5.1f} %, the page showed none')
                continue
            print(f'  {rate:5.1f} updates/s: dashboard CPU {cpu:5.1f} % of a core; latency '
                  f'/gear/crack -> page median {np.median(lat):.3f} s, p95 '
                  f'{np.percentile(lat, 95):.3f} s, max {lat.max():.3f} s (target <= 0.5 s); '
                  f'{100 * shown:.0f} % of {last + 1 - first} updates shown')
    finally:
        if browser is not None:
            browser.quit()
        dash.send_signal(2)
        try:
            dash.wait(15)
        except subprocess.TimeoutExpired:
            dash.terminate()
            dash.wait(10)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
