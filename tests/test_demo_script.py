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
