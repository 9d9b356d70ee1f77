"""Sweeps on dask.distributed: the same dataset as the local executor, and worker faults."""

import os
import signal
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from pipeline.cli import main
from pipeline.stages import store

distributed = pytest.importorskip("distributed", reason="the dask extra is not installed")

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"


def test_local_cluster_sweep_equals_local_sweep(ti_backend, tmp_path):
    assert main(["sweep", str(SMOKE), "--out", str(tmp_path / "local"), "--quiet"]) == 0
    argv = [
        "sweep",
        str(SMOKE),
        "--out",
        str(tmp_path / "dask"),
        "--quiet",
        "--executor",
        "dask",
        "--workers",
        "2",
        "--threads",
        "2",
    ]
    assert main(argv) == 0
    pd.testing.assert_frame_equal(
        store.read_dataset(tmp_path / "local"),
        store.read_dataset(tmp_path / "dask"),
        check_exact=True,
    )


def test_killed_worker_chunk_is_retried(ti_backend, tmp_path):
    import dask
    from distributed import Client, LocalCluster

    from pipeline.stages.config import load_config
    from pipeline.stages.sweep import run_sweep

    cfg_path = tmp_path / "kill.toml"
    text = SMOKE.read_text().replace("chunk_size = 5", "chunk_size = 1")
    cfg_path.write_text(text.replace("horizon_s = 3.0", "horizon_s = 8.0"))
    cfg = load_config(cfg_path)
    out = tmp_path / "killed"
    dask.config.set({"distributed.worker.multiprocessing-method": "spawn"})
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        pids = list(client.run(os.getpid).values())
        killed: list[int] = []  # chunks done when the worker was killed

        def killer():
            # once the first parts exist, kill -9 one worker process mid-sweep
            deadline = time.time() + 180
            while time.time() < deadline:
                if out.exists() and len(list(out.glob("part-*.parquet"))) >= 2:
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append(len(store.read_manifest(out)["done"]))
                    return
                time.sleep(0.01)

        th = threading.Thread(target=killer, daemon=True)
        th.start()
        run_sweep(cfg, out, ti_backend, quiet=True, executor="dask", scheduler=client)
        th.join(timeout=1)
    assert killed and killed[0] < cfg.n_walkers, f"the kill did not land mid-sweep: {killed}"
    man = store.read_manifest(out)
    assert man["done"] == list(range(cfg.n_walkers))
    df = store.read_dataset(out)
    assert len(df) == cfg.n_walkers and df.walker_id.is_unique
    ref = tmp_path / "ref"
    run_sweep(cfg, ref, ti_backend, quiet=True)
    pd.testing.assert_frame_equal(df, store.read_dataset(ref), check_exact=True)


def test_real_scheduler_and_workers_with_one_killed(ti_backend, tmp_path):
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1, as a cluster user runs
    them; one worker is killed (kill -9, its whole process group) mid-sweep: the sweep
    finishes on the other, and the dataset is bitwise the local one."""
    import json
    import shutil
    import subprocess
    import sys

    dask_cli = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")
    if dask_cli is None:
        pytest.skip("the dask command is not installed")
    cfg = tmp_path / "real.toml"
    text = SMOKE.read_text().replace("chunk_size = 5", "chunk_size = 1")
    cfg.write_text(text.replace("horizon_s = 3.0", "horizon_s = 6.0"))
    sched_file = tmp_path / "scheduler.json"
    env = {
        **os.environ,
        "DASK_DISTRIBUTED__WORKER__MULTIPROCESSING_METHOD": "spawn",
        "PYTHONPATH": str(ROOT),
    }
    common = {
        "cwd": ROOT,
        "env": env,
        "start_new_session": True,
        "stdout": subprocess.DEVNULL,
        "stderr": subprocess.DEVNULL,
    }
    procs = [
        subprocess.Popen(
            [
                dask_cli,
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
            ],
            **common,
        )
    ]
    try:
        deadline = time.time() + 60
        while not sched_file.exists() and time.time() < deadline:
            time.sleep(0.1)
        time.sleep(0.3)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        dask_cli,
                        "worker",
                        address,
                        "--nworkers",
                        "1",
                        "--nthreads",
                        "1",
                        "--no-dashboard",
                    ],
                    **common,
                )
            )
        out = tmp_path / "real"
        at_kill: list[int] = []

        def killer():
            deadline = time.time() + 240
            while time.time() < deadline:
                if out.exists() and len(list(out.glob("part-*.parquet"))) >= 2:
                    os.killpg(procs[2].pid, signal.SIGKILL)
                    at_kill.append(len(store.read_manifest(out)["done"]))
                    return
                time.sleep(0.01)

        th = threading.Thread(target=killer, daemon=True)
        th.start()
        argv = [
            "sweep",
            str(cfg),
            "--out",
            str(out),
            "--quiet",
            "--executor",
            "dask",
            "--scheduler",
            address,
        ]
        assert main(argv) == 0
        th.join(timeout=1)
        assert at_kill and at_kill[0] < 12, f"the kill did not land mid-sweep: {at_kill}"
        assert procs[1].poll() is None  # the scheduler and the other worker carried on
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "local"), "--quiet"]) == 0
    pd.testing.assert_frame_equal(
        store.read_dataset(out), store.read_dataset(tmp_path / "local"), check_exact=True
    )
