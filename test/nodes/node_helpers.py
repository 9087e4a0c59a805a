"""Shared helpers of the node tests: subprocesses with queued output, domains, waits."""

from __future__ import annotations

from pathlib import Path
import queue
import subprocess
import sys
import threading
import time

import domain_ids

from collidability_ros.recording import inspect_recording
from collidability_ros.runtime.dds.discovery import loopback_environment

REPO = Path(__file__).resolve().parents[2]
PUBLISHER = str(Path(__file__).with_name('system_publisher.py'))
CONFIG = REPO / 'config' / 'paper_kinematic.yaml'


def new_domain() -> int:
    """A ROS_DOMAIN_ID of its own for one test (:mod:`domain_ids`)."""
    return domain_ids.new_domain()


class Proc:
    """A subprocess whose output lines are queued."""

    def __init__(self, args: list[str], domain: int):
        # ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST on the lo interface, a domain per test
        env = dict(loopback_environment(domain), PYTHONPATH=str(REPO))
        self.proc = subprocess.Popen(
            args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            self.output.append(line)
            self.lines.put(line.strip())

    def wait_line(self, predicate, timeout: float = 30.0) -> str:
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            try:
                line = self.lines.get(timeout=max(remaining, 0.001))
            except queue.Empty:
                raise AssertionError(f'timed out; output:\n{"".join(self.output)}') from None
            if predicate(line):
                return line

    def signal(self, sig: int, timeout: float = 30.0) -> int:
        self.proc.send_signal(sig)
        return self.proc.wait(timeout=timeout)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def recorder(procs, domain, path, *params):
    args = [sys.executable, '-m', 'collidability_ros.nodes.recorder', '--ros-args']
    args += ['-p', f'output_path:={path}', *(x for p in params for x in ('-p', p))]
    return procs(args, domain)


def publisher(procs, domain, *args):
    return procs([sys.executable, PUBLISHER, '--wait-subscribers', *args], domain)


def counts(path) -> dict[str, int]:
    return {c.topic: c.message_count for c in inspect_recording(path).channels}


def wait_for(condition, timeout: float = 30.0, what: str = 'condition'):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.05)  # polling interval of a condition with a deadline, not a synchronisation
    raise AssertionError(f'timed out waiting for {what}')
