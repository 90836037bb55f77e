"""The foxglove node's cost and latency (issue 12 item 2), sim -> monitor -> bridge -> clients.

Figures, each over a WINDOW-second window once the monitor reports the crack (tooth 15, 0.8):

1. CPU of the bridge process (user + system time / wall time, from /proc) with
   (a) one client on /gear/crack and /diagnostics (a dashboard),
   (b) plus a client reading every channel, the two encoders included (about 1 MB/s),
   (c) plus a stalled client subscribed to everything that never reads.
2. The bridge's added latency for /gear/crack: for each message (matched by header stamp),
   the time a client here receives it over the WebSocket minus the time a ROS subscriber in
   this same process receives it directly (median, p95).
3. /gear/crack messages the dashboard client received vs. the direct ROS subscriber, in each
   window (a stalled client must not reduce it), and what the stalled client got.

Run: ``source scripts/env.sh && python bench/bench_foxglove.py`` (about 1-2 minutes).
"""
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import threading
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests' / 'tools'))
from foxglove_client import FoxgloveClient, bridge_url  # noqa: E402
from ros_domains import process_domain  # noqa: E402  (a domain locked per machine)

WINDOW = 10.0
CACHE = tempfile.gettempdir() + '/gear_bench_curves'


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def exe(pkg: str, name: str) -> str:
    return str(ROOT / 'install' / pkg / 'lib' / pkg / name)


class Reader(threading.Thread):
    """Reads a client until stopped; keeps arrival times and stamps of /gear/crack."""

    def __init__(self, client: FoxgloveClient) -> None:
        super().__init__(daemon=True)
        self.client, self.stop = client, threading.Event()
        self.crack: list[tuple[float, tuple[int, int]]] = []
        self.bytes = 0
        self.state = -1  # the last CrackEstimate.state received

    def run(self) -> None:
        """Receive until :attr:`stop` is set."""
        while not self.stop.is_set():
            m = self.client.receive(timeout=0.2)
            if m is None:
                continue
            self.bytes += len(m.data)
            if m.topic == '/gear/crack':
                msg = self.client.decode(m)
                self.state = msg.state
                self.crack.append((m.received, (msg.header.stamp.sec, msg.header.stamp.nanosec)))


def main() -> None:
    from gear_msgs.msg import CrackEstimate
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from gear_msgs_py.topics import CRACK_QOS, CRACK_TOPIC

    env = dict(os.environ, ROS_DOMAIN_ID=str(process_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(env)
    bridge = subprocess.Popen([exe('gear_foxglove', 'foxglove'), '--ros-args', '-p', 'port:=0'],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True)
    procs = [bridge]
    clients = []
    rclpy.init()
    node = rclpy.create_node('bench_foxglove')
    direct: list[tuple[float, tuple[int, int]]] = []
    node.create_subscription(
        CrackEstimate, CRACK_TOPIC,
        lambda m: direct.append((time.monotonic(), (m.header.stamp.sec, m.header.stamp.nanosec))),
        CRACK_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spin_stop = threading.Event()

    def spin() -> None:
        while not spin_stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin, daemon=True)
    try:
        url = bridge_url(bridge)
        threading.Thread(target=lambda: [None for _ in bridge.stderr], daemon=True).start()
        procs.append(subprocess.Popen(
            [exe('gear_te_monitor', 'monitor'), '--ros-args', '-p', f'curves_cache:={CACHE}'],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        procs.append(subprocess.Popen(
            [exe('gear_sim', 'sim'), '--ros-args', '-p', 'crack_tooth:=15',
             '-p', 'crack_depth:=0.8'], env=env, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL))
        spinner.start()
        dashboard = FoxgloveClient(url)
        clients.append(dashboard)
        dashboard.subscribe('/gear/crack', '/diagnostics')
        reader = Reader(dashboard)
        reader.start()
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and reader.state != CrackEstimate.CRACK:
            time.sleep(0.5)
        print(f'bridge {url}; the monitor reports the crack')

        def window(label: str) -> None:
            t0, c0 = time.monotonic(), cpu_seconds(bridge.pid)
            time.sleep(WINDOW)
            t1, c1 = time.monotonic(), cpu_seconds(bridge.pid)
            time.sleep(0.5)
            ros = {s: t for t, s in direct if t0 <= t < t1}
            ws = {s: t for t, s in reader.crack}
            lat = sorted(ws[s] - t for s, t in ros.items() if s in ws)
            med = lat[len(lat) // 2] * 1e3 if lat else float('nan')
            p95 = lat[int(0.95 * (len(lat) - 1))] * 1e3 if lat else float('nan')
            print(f'{label:44s}: bridge CPU {100 * (c1 - c0) / (t1 - t0):5.1f} %; '
                  f'/gear/crack {len(ros)} direct, {len(lat)} via bridge; '
                  f'added latency median {med:.2f} ms, p95 {p95:.2f} ms')

        window('(a) one client: /gear/crack + /diagnostics')
        full = FoxgloveClient(url, max_queue=None)
        clients.append(full)
        full.subscribe(*full.channels)
        full_reader = Reader(full)
        full_reader.start()
        time.sleep(1.0)
        b0 = full_reader.bytes
        window('(b) + a client reading every channel')
        print(f'    the full client received {(full_reader.bytes - b0) / WINDOW / 1e6:.2f} MB/s')
        stalled = FoxgloveClient(url, max_queue=1, ping_interval=None)  # no keepalive of its own
        clients.append(stalled)
        stalled.subscribe(*stalled.channels)
        time.sleep(1.0)
        window('(c) + a stalled client on every channel')
        from websockets.exceptions import ConnectionClosed

        # Read what was queued for it (logged before now, the bridge's clock is wall time),
        # until it has caught up with the live stream.
        now_ns, got, note = time.time_ns(), 0, 'caught up with the live stream'
        try:
            while (m := stalled.receive(timeout=2.0)) is not None and m.log_time_ns < now_ns:
                got += 1
        except ConnectionClosed as err:
            note = f'then the server closed its connection ({err})'
        print(f'    the stalled client, once it reads: {got} queued messages, {note}')
    finally:
        for r in (reader, full_reader) if 'full_reader' in dir() else ():
            r.stop.set()
            r.join()
        spin_stop.set()
        if spinner.is_alive():
            spinner.join()
        for c in clients:
            c.close()
        for p in reversed(procs):
            p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.terminate()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
