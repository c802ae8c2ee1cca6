"""The Ray engine on a real multi-node cluster: a worker node killed mid-sweep changes nothing.

A head node (no CPUs for work) and two worker nodes with one CPU each are started with
`ray start` on this machine, each in its own process group. The smoke config is swept
through the cluster (RAY_ADDRESS) with two actors; once the first scene is on disk, the
worker node running a scene is killed with SIGKILL: its raylet's process group and every descendant (Ray
starts workers in process groups of their own), as a crashed machine. The
engine hands the lost actor's scene to the surviving one, and the version must equal the
local sweep of the same config: same id, same file hashes.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from tests.conftest import REPO, SMOKE

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("ray")]  # one Ray cluster at a time (make test runs 2 processes)
RAY = str(Path(sys.executable).with_name("ray"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(condition, timeout: float, what: str, poll: float = 0.5):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


AUTH = {**os.environ, "RAY_AUTH_MODE": "token"}  # token authentication, Ray's default for `ray start --head` (~/.ray/auth_token)


def cluster_cpus(address: str) -> float:
    done = subprocess.run([RAY, "status", "--address", address], capture_output=True, text=True, timeout=60, env=AUTH)
    for line in done.stdout.splitlines():  # " 0.0/2.0 CPU"
        if line.strip().endswith(" CPU") and "/" in line:
            return float(line.split("/")[1].split()[0])
    return 0.0


def node_processes(leader: int) -> set[int]:
    """The pids of a node: its `ray start` process group (raylet, agents) and every descendant (the workers,
    which Ray starts in process groups of their own)."""
    parents: dict[int, int] = {}
    groups: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        pid = int(stat.parent.name)
        parents[pid], groups[pid] = int(fields[1]), int(fields[2])
    node = {pid for pid, group in groups.items() if group == leader}
    while True:
        children = {pid for pid, parent in parents.items() if parent in node} - node
        if not children:
            return node
        node |= children


def busy_node(nodes: dict[str, subprocess.Popen]) -> str | None:
    """A worker node running a scene right now: Ray titles an actor's process `ray::Worker.run` while it runs a task."""
    for name, process in nodes.items():
        for pid in node_processes(process.pid):
            try:
                if Path(f"/proc/{pid}/cmdline").read_bytes().startswith(b"ray::Worker.run"):
                    return name
            except OSError:
                continue
    return None


def kill_node(process: subprocess.Popen) -> int:
    """SIGKILL a whole node at once, as a crashed machine: returns how many processes it had."""
    pids = node_processes(process.pid)
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return len(pids)


@pytest.fixture
def cluster(tmp_path):
    """(address, {name: Popen}) of a head and two one-CPU worker nodes; every process group is killed afterwards."""
    port, temp = free_port(), tempfile.mkdtemp(prefix="rt", dir="/tmp")  # short: Ray's socket paths must fit 107 bytes
    address = f"127.0.0.1:{port}"
    common = ["--block", "--disable-usage-stats", "--object-store-memory", "150000000", "--node-ip-address", "127.0.0.1"]
    env = AUTH
    nodes = {}

    def start(name: str, args: list[str]) -> None:
        log = open(tmp_path / f"{name}.log", "w")
        nodes[name] = subprocess.Popen([RAY, "start", *common, *args], stdout=log, stderr=subprocess.STDOUT, cwd=REPO, env=env,
                                       start_new_session=True)

    try:
        start("head", ["--head", "--port", str(port), "--num-cpus", "0", "--include-dashboard", "false", "--temp-dir", temp])
        wait_for(lambda: subprocess.run([RAY, "status", "--address", address], capture_output=True, timeout=60, env=AUTH).returncode == 0,
                 120, "the head node")
        for count, name in enumerate(("worker-1", "worker-2"), 1):  # one after the other: simultaneous joins can time out
            start(name, ["--address", address, "--num-cpus", "1"])
            wait_for(lambda: cluster_cpus(address) >= count, 120, f"{count} worker node(s) with one CPU each")
        yield address, nodes
    finally:
        for process in nodes.values():
            kill_node(process)
            process.wait(timeout=30)


def test_killing_a_worker_node_mid_sweep_gives_the_same_version(cluster, smoke_run, tmp_path):
    address, nodes = cluster
    _, reference = smoke_run
    out = tmp_path / "out"
    started = time.monotonic()
    sweep = subprocess.Popen([sys.executable, "-m", "pipelines.cli", "--config", str(SMOKE), "--out", str(out), "--engine", "ray",
                              "--workers", "2", "--no-progress"], cwd=REPO, env={**AUTH, "RAY_ADDRESS": address},
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = wait_for(lambda: next(iter(out.glob("smoke/v*/.work/scene-*/samples.tar")), None) or sweep.poll() is not None, 600,
                     "the first scene on disk", poll=0.1)
    victim = wait_for(lambda: busy_node({n: p for n, p in nodes.items() if n != "head"}) or sweep.poll() is not None, 30,
                      "a worker node running a scene", poll=0.05)
    assert sweep.poll() is None, f"the sweep ended before a node could be killed: {sweep.communicate()}"
    killed = kill_node(nodes[victim])  # raylet, its agents and its workers, as a crashed machine
    killed_at = time.monotonic() - started
    stdout, stderr = sweep.communicate(timeout=900)
    seconds = time.monotonic() - started
    assert sweep.returncode == 0, stderr
    assert "a worker was lost" in stderr, f"the killed node held no scene in flight: {stderr}"
    # the sweep prints its version path; Ray's raylet may log after it at shutdown, over several lines ("(raylet)" and then
    # indented "[state-dump]" lines, seen twice in 2026-12), so the path is the last line naming a folder under `out`
    printed = [Path(line.strip()) for line in stdout.splitlines() if line.strip().startswith(str(out))]
    assert printed, f"the sweep printed no version path under {out}: {stdout[-2000:]}"
    version = printed[-1]
    assert version.name == reference.name  # same version id
    ours, theirs = (json.loads((v / "info.json").read_text()) for v in (version, reference))
    assert {f["path"]: f["sha256"] for f in ours["files"]} == {f["path"]: f["sha256"] for f in theirs["files"]}
    print(f"ray cluster: first scene {first.parent.name} on disk, {victim} killed at {killed_at:.1f} s ({killed} processes), "
          f"sweep finished in {seconds:.1f} s, "
          f"{len(ours['files'])} files equal to the local run")
