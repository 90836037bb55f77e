"""ROS domain ids for tests and benchmarks: one exclusive lock per domain, per machine.

Every test or bench run that starts ROS processes takes a domain with :func:`acquire`; it
holds an exclusive ``flock`` on ``<tmp>/gear-ros-domain-<id>.lock`` until it releases the
lease (or its process ends: the kernel drops the lock), so two runs on one machine, of any
checkout or user, never share a domain. The ids come from :data:`TEST_DOMAINS` (60..101,
named in the README), which leaves out the demo's default 42 (``scripts/demo``) and the
default domain 0; ``GEAR_TEST_DOMAINS=LO-HI`` moves the range (e.g. when a robot on this
machine uses one of those ids). Stdlib only, no ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass
import errno
import fcntl
import os
from pathlib import Path
import tempfile
import time

TEST_DOMAINS = range(60, 102)
"""Domain ids tests and benches take (60..101): 0 (the default) and 42 (the demo) are not."""
DEMO_DOMAIN = 42
"""``scripts/demo``'s default ROS_DOMAIN_ID; never in the test range."""
RANGE_ENV = 'GEAR_TEST_DOMAINS'
"""Environment variable overriding the range, as ``LO-HI`` (inclusive)."""
MAX_DOMAIN = 232
"""Highest domain id Fast DDS can map to ports."""


class DomainsExhausted(RuntimeError):
    """Every domain of the range is held by another run."""


@dataclass
class DomainLease:
    """A domain id held by this process until :meth:`release`."""

    domain: int
    fd: int

    def release(self) -> None:
        """Drop the lock (the lock file stays: unlinking it could split a later lock)."""
        if self.fd >= 0:
            os.close(self.fd)  # closing the only descriptor releases the flock
            self.fd = -1


def domain_range() -> range:
    """The domain ids to take from: :data:`RANGE_ENV` if set, else :data:`TEST_DOMAINS`.

    Raises:
        ValueError: A malformed range, one outside 1..232, or one that holds the demo's 42.
    """
    text = os.environ.get(RANGE_ENV, '').strip()
    if not text:
        return TEST_DOMAINS
    try:
        lo, hi = (int(x) for x in text.split('-'))
    except ValueError:
        raise ValueError(f'{RANGE_ENV}={text[:40]!r}: expected LO-HI, e.g. 60-101') from None
    if not 1 <= lo <= hi <= MAX_DOMAIN or lo <= DEMO_DOMAIN <= hi:
        raise ValueError(f'{RANGE_ENV}={text!r}: must lie in 1..{MAX_DOMAIN} and leave out '
                         f'the demo\'s {DEMO_DOMAIN}')
    return range(lo, hi + 1)


def lock_path(domain: int) -> Path:
    """The lock file of ``domain`` (in the shared temp directory, sticky on Linux)."""
    return Path(tempfile.gettempdir()) / f'gear-ros-domain-{domain}.lock'


def try_acquire(domain: int) -> DomainLease | None:
    """Lock ``domain`` if no other run holds it; None if one does (or the file is not ours)."""
    flags = os.O_RDONLY | os.O_CREAT | getattr(os, 'O_NOFOLLOW', 0) | getattr(os, 'O_CLOEXEC', 0)
    try:
        fd = os.open(lock_path(domain), flags, 0o644)
    except OSError:  # a symlink, a file we may not read: treat as taken
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            return None
        raise
    return DomainLease(domain, fd)


def acquire(wait_s: float = 300.0, poll_s: float = 0.25) -> DomainLease:
    """A domain of :func:`domain_range` that no other run on this machine holds.

    The search starts at an offset from the process id so concurrent runs rarely try the
    same ids first; when every id is held it waits for one to be released.

    Args:
        wait_s: Longest wait for a free domain [s].
        poll_s: Pause between scans while waiting [s].

    Raises:
        DomainsExhausted: No domain came free within ``wait_s``.
    """
    ids = domain_range()
    start = os.getpid() % len(ids)
    order = [ids[(start + k) % len(ids)] for k in range(len(ids))]
    deadline = time.monotonic() + wait_s
    while True:
        for domain in order:
            lease = try_acquire(domain)
            if lease is not None:
                return lease
        if time.monotonic() >= deadline:
            raise DomainsExhausted(
                f'every ROS domain {ids.start}..{ids.stop - 1} is held by another run (lock '
                f'files {lock_path(ids.start).parent}/gear-ros-domain-*.lock); set '
                f'{RANGE_ENV}=LO-HI for another range')
        time.sleep(poll_s)


_process_lease: DomainLease | None = None


def process_domain() -> int:
    """A domain this process holds until it exits (benches: one per run, taken on first use).

    Raises:
        DomainsExhausted: As :func:`acquire`.
    """
    global _process_lease
    if _process_lease is None:
        _process_lease = acquire()
    return _process_lease.domain
