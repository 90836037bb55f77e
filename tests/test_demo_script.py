"""`make demo`'s script refuses bad arguments with one line before it starts anything."""
from pathlib import Path
import subprocess

REPO = Path(__file__).resolve().parents[1]


def run_demo(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(REPO / 'scripts' / 'demo'), *args], capture_output=True,
                          text=True, timeout=60)


def test_missing_calibrated_rig_is_one_line(tmp_path):
    r = run_demo('--cal', str(tmp_path / 'none.yaml'))
    assert r.returncode == 2
    assert r.stderr.strip() == f'demo: no calibrated rig file at {tmp_path}/none.yaml'
    assert 'demo: simulated rig' not in r.stdout  # nothing was started


def test_missing_sim_rig_and_unknown_argument(tmp_path):
    r = run_demo('--sim-rig', str(tmp_path / 'none.yaml'))
    assert r.returncode == 2 and r.stderr.strip().startswith('demo: no rig file at ')
    r = run_demo('--frobnicate')
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def _demo_lines(env: dict, seconds: int = 6) -> tuple[list, int]:
    """Run the demo for ``seconds``: its stdout lines, and the printed URL's HTTP status.

    The URL is fetched while the demo runs; the status is 0 when no URL was printed.
    """
    import re
    import urllib.request

    proc = subprocess.Popen([str(REPO / 'scripts' / 'demo'), '--seconds', str(seconds)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, start_new_session=True)
    lines, status = [], 0
    try:
        for line in proc.stdout:
            lines.append(line.rstrip())
            m = re.search(r'dashboard on (http://\S+)', line)
            if m:
                with urllib.request.urlopen(m.group(1), timeout=10) as r:
                    status = r.status if b'bokeh' in r.read() else -1
        proc.wait(60)
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(20)
    return lines, status


def test_demo_starts_the_dashboard_and_prints_its_url_unless_dashboard_0(ros_env):
    from free_port import free_port  # tests/tools (conftest)

    port = free_port()
    env = dict(ros_env, DASHBOARD_PORT=str(port))
    lines, status = _demo_lines(env)
    assert f'demo: dashboard on http://127.0.0.1:{port}/ (open it in a browser; DASHBOARD=0 ' \
           'turns it off)' in lines, lines
    assert status == 200
    lines, status = _demo_lines(dict(env, DASHBOARD='0'))
    assert status == 0 and not any('dashboard' in line for line in lines), lines
