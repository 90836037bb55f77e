"""ROS domains of concurrent runs on one machine never coincide (issue 11 item 15).

Before: ``(pid * 7) % 90`` then 1..100, shared by nothing: two runs (or a run and the demo's
42) could take the same domain and receive each other's messages.
"""
from pathlib import Path
import re
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests' / 'tools'))
from ros_domains import (  # noqa: E402
    DEMO_DOMAIN,
    RANGE_ENV,
    TEST_DOMAINS,
    DomainsExhausted,
    acquire,
    domain_range,
    try_acquire,
)

HOLD = f'''
import sys
sys.path.insert(0, {str(ROOT / "tests" / "tools")!r})
from ros_domains import acquire
lease = acquire(wait_s=0)
print(lease.domain, flush=True)
sys.stdin.read()
'''


def test_the_fixtures_domain_is_locked_for_the_test(ros_domain):
    assert ros_domain in TEST_DOMAINS
    assert try_acquire(ros_domain) is None  # held: no other run can take it


def test_concurrent_runs_get_different_domains_until_none_is_left(monkeypatch):
    # a private two-id range, so the test never competes with real runs for their domains
    monkeypatch.setenv(RANGE_ENV, '230-231')
    holder = subprocess.Popen([sys.executable, '-c', HOLD], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        held = int(holder.stdout.readline())
        assert held in (230, 231)
        mine = acquire(wait_s=0)
        assert mine.domain == ({230, 231} - {held}).pop()
        with pytest.raises(DomainsExhausted, match='230..231'):
            acquire(wait_s=0)
        mine.release()
        again = acquire(wait_s=0)
        assert again.domain == mine.domain
        again.release()
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
    both = [acquire(wait_s=0), acquire(wait_s=0)]  # the holder's exit freed its domain
    assert sorted(lease.domain for lease in both) == [230, 231]
    for lease in both:
        lease.release()


def test_range_leaves_out_the_demo_and_the_default_domain(monkeypatch):
    monkeypatch.delenv(RANGE_ENV, raising=False)
    ids = domain_range()
    assert DEMO_DOMAIN not in ids and 0 not in ids and max(ids) <= 101
    demo = (ROOT / 'scripts' / 'demo').read_text()
    assert re.search(r'ROS_DOMAIN_ID:-(\d+)', demo).group(1) == str(DEMO_DOMAIN)
    readme = (ROOT / 'README.md').read_text()
    assert f'{ids.start}..{ids.stop - 1}' in readme and RANGE_ENV in readme
    monkeypatch.setenv(RANGE_ENV, '40-50')
    with pytest.raises(ValueError, match='demo'):
        domain_range()

