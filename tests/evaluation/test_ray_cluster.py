"""The Ray backend on a real two-node Ray cluster (issue 14): ``ray start --head`` and a second
``ray start --address`` worker node, both on localhost with one CPU each, a tiny sweep submitted
with ``mimic sweep --backend ray --address``, and its results compared with the local backend's.

The cluster runs in a mode the test controls, whatever the machine holds (issue 21): token
authentication on (``RAY_AUTH_MODE=token``, the default since Ray 2.61) with a token made for the
test in a temporary file (``RAY_AUTH_TOKEN_PATH``), and ``HOME`` pointed at an empty temporary
folder, so a new machine without ``~/.ray/auth_token`` passes as an old one does and the real
``~/.ray`` is neither read nor written. The sweep reaches the cluster with the same token; a
client without it is refused with one line naming what to set.

The cluster's processes run in their own process groups (``ray start --block``, one per node), so
the finalizer stops exactly them, also when the test fails. Every process gets PYTHONPATH with
this checkout's ``src`` first, so Ray's workers import the mimic under test.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from mimic.evaluation.evaluate import METRIC_KEYS
from mimic.evaluation.sweep import load_table
from tests.conftest import REPO
from tests.helpers.evaluation import tiny_dataset

pytest.importorskip("ray", reason="the Ray backend test needs Ray: pip install 'mimic[ray]'")

pytestmark = pytest.mark.slow

STARTUP_S = 90  # generous: two nodes start on a loaded 2-core machine
#: The nodes' addresses: loopback, but not 127.0.0.1, which Ray replaces by the host's network
#: address (a cluster on 127.0.0.1 only works with Ray's single-machine mode, without worker nodes)
HEAD_IP, WORKER_IP = "127.0.0.2", "127.0.0.3"

#: Four runs that share no training (hidden and seed differ): four tasks of one CPU each.
SPEC = """
name = "ray-cluster"

[datasets.tiny]
path = "ds"

[[groups]]
name = "mlp"
settings = { model = "mlp", epochs = 2, lr = 3e-3, val_every = 1, input_noise = 0.02 }
grid = { hidden = [8, 12], seed = [0, 1] }
"""


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


#: The test cluster's authentication: set by the ``ray_cluster`` fixture before any node starts.
AUTH: dict[str, str] = {}


def environment(token: bool = True) -> dict[str, str]:
    """This process's environment for a node or a client: the checkout's ``src`` first, no
    inherited Ray address or authentication, the test's ``HOME`` and (``token``) its token."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_AUTH")}
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(REPO / "src"), env.get("PYTHONPATH", "")) if p
    )
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    env.pop("RAY_ADDRESS", None)
    env["RAY_AUTH_MODE"] = "token"
    env["HOME"] = AUTH["home"]
    if token:
        env["RAY_AUTH_TOKEN_PATH"] = AUTH["token_path"]
    return env


def ray_start(ip: str, extra: list[str], temp_dir: Path, log: Path) -> subprocess.Popen:
    """One Ray node at loopback address ``ip`` (1 CPU), blocking in its own process group."""
    ports = {
        "--node-manager-port": free_port(),
        "--object-manager-port": free_port(),
        "--dashboard-agent-listen-port": free_port(),
        "--dashboard-agent-grpc-port": free_port(),
        "--metrics-export-port": free_port(),
        "--runtime-env-agent-port": free_port(),
    }
    cmd = [
        sys.executable,
        "-c",
        "import sys; from ray.scripts.scripts import main; sys.exit(main())",
        "start",
        "--block",
        f"--node-ip-address={ip}",
        "--num-cpus=1",
        "--num-gpus=0",
        "--object-store-memory=100000000",
        "--disable-usage-stats",
        f"--temp-dir={temp_dir}",
        "--min-worker-port=0",
        "--max-worker-port=0",
        *[f"{k}={v}" for k, v in ports.items()],
        *extra,
    ]
    with log.open("w") as fh:
        return subprocess.Popen(
            cmd, stdout=fh, stderr=subprocess.STDOUT, env=environment(), start_new_session=True
        )


def stop(proc: subprocess.Popen) -> None:
    """Stop one node: SIGTERM to ``ray start --block``, which stops the node's processes (about
    2 s); SIGKILL to whatever is left of its process group after a grace period."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # the group is this node's alone (start_new_session)
    except ProcessLookupError:
        pass
    proc.wait()


ALIVE_NODES = """
import json, sys, time, ray
ray.init(address=sys.argv[1], log_to_driver=False)
deadline = time.monotonic() + float(sys.argv[2])
while True:
    nodes = [n["NodeID"] for n in ray.nodes() if n["Alive"]]
    if len(nodes) >= 2 or time.monotonic() > deadline:
        break
    time.sleep(0.5)
print(json.dumps(nodes))
"""


@pytest.fixture(scope="module")
def ray_cluster():
    """(address, node ids) of a running two-node cluster on localhost; stopped afterwards."""
    # short path: Ray's unix sockets live under it (108-byte limit on their paths)
    root = Path(tempfile.mkdtemp(prefix="mimic-ray-", dir="/tmp"))
    (root / "home").mkdir()  # an empty HOME: no ~/.ray/auth_token, as on a new machine
    token_path = root / "auth_token"
    token_path.write_text(secrets.token_hex(32))
    token_path.chmod(0o600)
    AUTH.update(home=str(root / "home"), token_path=str(token_path))
    port = free_port()
    address = f"{HEAD_IP}:{port}"
    nodes: list[subprocess.Popen] = []
    try:
        nodes.append(
            ray_start(
                HEAD_IP,
                [
                    "--head",
                    f"--port={port}",
                    f"--ray-client-server-port={free_port()}",
                    "--include-dashboard=false",
                ],
                root / "head",
                root / "head.log",
            )
        )
        nodes.append(
            ray_start(WORKER_IP, [f"--address={address}"], root / "worker", root / "worker.log")
        )
        probe = subprocess.run(
            [sys.executable, "-c", ALIVE_NODES, address, str(STARTUP_S)],
            env=environment(),
            capture_output=True,
            text=True,
            timeout=STARTUP_S + 60,
        )
        logs = "\n".join(f"{p.name}: {p.read_text()[-2000:]}" for p in root.glob("*.log"))
        assert probe.returncode == 0, f"cannot reach the cluster: {probe.stderr[-3000:]}\n{logs}"
        alive = json.loads(probe.stdout.strip().splitlines()[-1])
        assert len(alive) == 2, f"{len(alive)} of 2 Ray nodes came up\n{logs}"
        yield address, set(alive)
    finally:
        for proc in reversed(nodes):
            stop(proc)
        shutil.rmtree(root, ignore_errors=True)


def mimic_sweep(
    spec: Path, out: Path, *args: str, token: bool = True
) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "mimic.cli", "sweep", str(spec), "--out", str(out), *args]
    return subprocess.run(
        cmd, env=environment(token), capture_output=True, text=True, timeout=300, cwd=spec.parent
    )


def test_sweep_on_a_two_node_cluster_equals_the_local_backend(ray_cluster, tmp_path):
    address, node_ids = ray_cluster
    tiny_dataset(tmp_path / "ds")
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)

    # without the token: one line naming what to set, nothing trained
    refused = mimic_sweep(
        spec, tmp_path / "no-token", "--backend", "ray", "--address", address, token=False
    )
    assert refused.returncode != 0
    errors = [ln for ln in refused.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1, refused.stderr  # beside Ray's own "Connecting to ..." log line
    assert "RAY_AUTH_TOKEN_PATH" in errors[0] and "Traceback" not in refused.stderr
    assert not list((tmp_path / "no-token").glob("runs/*/result.json"))

    on_ray = mimic_sweep(spec, tmp_path / "ray", "--backend", "ray", "--address", address)
    assert on_ray.returncode == 0, on_ray.stdout + on_ray.stderr
    local = mimic_sweep(spec, tmp_path / "local", "--backend", "local", "--workers", "1")
    assert local.returncode == 0, local.stdout + local.stderr

    # both nodes trained runs (each has one CPU, the four tasks need one each)
    results = _results(tmp_path / "ray")
    assert len(results) == 4
    used = {r["worker"]["ray_node"] for r in results}
    assert used == node_ids, f"runs ran on {used}, the cluster's nodes are {node_ids}"
    assert all(r["worker"]["ray_node"] is None for r in _results(tmp_path / "local"))

    # same runs, same metrics and losses (seeded training, one thread each)
    a = load_table(tmp_path / "ray").sort_values("run_id").reset_index(drop=True)
    b = load_table(tmp_path / "local").sort_values("run_id").reset_index(drop=True)
    assert list(a["run_id"]) == list(b["run_id"]) and len(a) == 4
    assert (a["status"] == "ok").all() and (b["status"] == "ok").all()
    columns = ["final_train_loss", "final_val_loss"] + [
        f"{split}_{key}" for split in ("train", "val") for key in METRIC_KEYS
    ]
    for col in columns:
        assert np.allclose(a[col], b[col], rtol=1e-6, atol=1e-9, equal_nan=True), col
    assert np.isfinite(a[["final_val_loss", "val_position_error"]]).all().all()  # not NaN only


def _results(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in out.glob("runs/*/result.json")]
