"""The faults a new user hit (shared/findings/newcomer.md), each a clear one-line error or a
right answer now: exit 2 naming the flag or field, no traceback, nothing half-done."""

from __future__ import annotations

import os
import re

import pytest

from kernels.layout import MAX_STEPS
from kernels.validate import InputError
from pipeline.cli import main
from pipeline.stages.config import config_from_dict


def test_a_horizon_beyond_the_kernels_step_count_is_refused_before_anything_runs(capsys):
    """N3: 1.08e6 s at dt 5e-4 is more steps than the kernel's int32 counter holds; it used
    to come back as 'stopped' at t_end 0."""
    assert main(["simulate", "--t-end", "1.08e6", "--json"]) == 2
    err = capsys.readouterr().err
    assert "--t-end: at most 1.074e+06 s at --dt 0.0005" in err and "Traceback" not in err


@pytest.mark.parametrize("field", ["horizon_s", "warmup_s"])
def test_a_config_horizon_beyond_the_step_count_names_its_field(field):
    """N3b: a sweep config's horizon or warm-up (no simulate flag is named)."""
    with pytest.raises(InputError, match=rf"settings\.{field}: must be <= 1\.074e\+06 s"):
        config_from_dict({"settings": {field: 2.1475e6}})
    assert config_from_dict({"settings": {field: MAX_STEPS * 5e-4 * 0.99}})


def test_the_backend_refuses_a_step_count_it_cannot_count(ti_backend):
    from kernels import batch
    from kernels.params import load_reading

    r = load_reading("walking")
    s, d = batch.initial(r, 1)
    with pytest.raises(ValueError, match="n_steps: must be in"):
        ti_backend.simulate(r, s, batch.param_rows(r, 1), batch.exp_rows(1), d, 2**31, 5e-4)


def test_an_onset_at_t0_is_an_onset(capsys):
    assert main(["simulate", "--t-end", "0.5", "--onset", "0", "--force", "20", "--json"]) == 0
    assert '"onset_s": 0.0' in capsys.readouterr().out
    assert main(["simulate", "--onset", "-1"]) == 2


def test_an_onset_phase_on_a_reading_that_does_not_walk_says_what_to_do(capsys):
    """The literal reading falls at 1.1 s: no steady gait to take a phase from."""
    assert main(["simulate", "--model", "literal", "--phi-m", "0pi", "--t-end", "12"]) == 2
    err = capsys.readouterr().err
    assert "does not walk steadily" in err and "--onset SECONDS" in err
    assert "Traceback" not in err and err.count("\n") == 1


def test_the_summary_line_says_model_and_fall(capsys):
    assert main(["simulate", "--t-end", "3"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("model walking-neural: walking over 3.0 s; speed") and "n/a s" not in out
    assert main(["simulate", "--model", "literal", "--t-end", "3"]) == 0
    assert "; fell at 1.1" in capsys.readouterr().out


def test_compare_warns_when_the_two_are_not_the_same_experiment(tmp_path, capsys):
    """N7: walkers matched on their axes, but a different horizon and force grid; N6: an
    unfinished dataset is refused without naming an option compare does not have."""
    import json

    import numpy as np

    from pipeline.stages import store
    from tests.test_report import _synthetic

    df = _synthetic(np.arange(-100, 101, 20), [0.05])
    a, b, c = (tmp_path / n for n in "abc")
    for d, prov, frame in ((a, {"horizon_s": 10.0, "dt_s": 5e-4}, df),
                           (b, {"horizon_s": 3.0, "dt_s": 5e-4}, df[df.force_N.abs() <= 60])):  # fmt: skip
        d.mkdir()
        store.write_part(d, 0, frame, prov)
    assert main(["compare", str(a), str(b), "--json"]) == 0
    warn = json.loads(capsys.readouterr().out)["warnings"]
    assert any("horizon differs: 10.0 against 3.0" in w for w in warn)
    assert any("force grid differs: 11 forces" in w for w in warn)
    assert not any("dt differs" in w for w in warn)
    assert main(["compare", str(a), str(a)]) == 0
    assert "warning" not in capsys.readouterr().err
    c.mkdir()
    store.write_part(c, 0, df, {})
    (c / "_manifest.json").write_text(json.dumps({"done": [0], "n_chunks": 2}))
    assert main(["compare", str(a), str(c)]) == 2
    err = capsys.readouterr().err
    assert "incomplete" in err and "--allow-partial" not in err


def test_the_dataset_format_is_versioned_and_checked_on_read(tmp_path, capsys):
    """A manifest records its format_version; a newer one is refused with what to do, an
    older one (0.1's, without the key) is readable but not resumed into."""
    import json
    from pathlib import Path

    import numpy as np

    from pipeline.stages import resume, store
    from pipeline.stages.config import load_config
    from pipeline.stages.provenance import resume_key
    from tests.test_report import _synthetic

    out = tmp_path / "d"
    out.mkdir()
    df = _synthetic(np.arange(-40, 41, 20), [0.05])
    key = resume_key(load_config(Path(__file__).parent.parent / "configs" / "smoke.toml"), 5)
    resume.prepare(out, key, 1, overwrite=False)
    store.write_part(out, 0, df, {"dt_s": 5e-4})
    resume.mark_done(out, 0)
    man = json.loads((out / "_manifest.json").read_text())
    assert man["format_version"] == store.FORMAT_VERSION == 2
    assert main(["info", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["format_version"] == 2
    (out / "_manifest.json").write_text(json.dumps({**man, "format_version": 99}))
    assert main(["info", str(out)]) == 2
    err = capsys.readouterr().err
    assert "format_version 99, written by a newer flexwalk" in err and "Traceback" not in err
    old = {k: v for k, v in man.items() if k != "format_version"}
    (out / "_manifest.json").write_text(json.dumps(old))
    assert main(["info", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["format_version"] == 1
    with pytest.raises(store.StoreError, match="format_version 1, written by an older"):
        resume.prepare(out, key, 1, overwrite=False)


# --- the dataset's files: N1, N2, N4, N5, N9, N10 (a 12-walker sweep in 3 parts) -----------

SMALL = (
    '[sweep]\nname = "faults"\nmodel = "walking"\n'
    '[axes]\nforce_N = [-150.0, 0.0, 150.0]\nonset_phase = [0.0, 0.5]\nphi_m = ["0.05pi", "0pi"]\n'
    "[settings]\nhorizon_s = 1.0\nwarmup_s = 6.0\nchunk_size = 5\nfig3_traces = false\n"
)


def _files(d):
    return {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def small(tmp_path_factory, ti_backend):
    """(config path, a finished dataset) of the 12-walker sweep."""
    root = tmp_path_factory.mktemp("faults")
    cfg = root / "small.toml"
    cfg.write_text(SMALL)
    out = root / "ref"
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 0
    return cfg, out


def _copy(src, dst):
    import shutil

    shutil.copytree(src, dst)
    return dst


@pytest.mark.parametrize("where", ["", "sub/report"])
def test_a_report_into_another_dataset_is_refused_and_leaves_it_intact(
    small, tmp_path, capsys, where
):
    """N1: `report A --out B` with B (or a folder in it) another dataset used to write the
    report among B's parts, after which B no longer read."""
    import pandas as pd

    cfg, ref = small
    other = _copy(ref, tmp_path / "other")
    before = _files(other)
    target = other / where if where else other
    assert main(["report", str(ref), "--out", str(target), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert re.search(r"inside (another|the) flexwalk dataset", err) and "Traceback" not in err
    assert _files(other) == before and not (other / "sub").exists()
    assert len(pd.read_parquet(other)) == 12
    # and the sweep's --report is held to the same rule
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "new"), "--report", str(other)]) == 2
    assert re.search(r"inside (another|the) flexwalk dataset", capsys.readouterr().err)
    assert _files(other) == before and not (tmp_path / "new").exists()


@pytest.mark.parametrize("flip", ["byte", "bit"])
def test_a_damaged_part_is_named_by_info_report_and_compare(small, tmp_path, capsys, flip):
    """N2: a flipped byte gave a pyarrow traceback; a flipped bit (41 of 204 offsets tried)
    gave silently changed data and duplicate walker_ids. The manifest's sha256 catches
    both before anything is read."""
    _, ref = small
    bad = _copy(ref, tmp_path / "bad")
    part = bad / "part-00001.parquet"
    data = bytearray(part.read_bytes())
    k = 297 if flip == "bit" else len(data) // 2
    data[k] ^= 0x01 if flip == "bit" else 0xFF
    part.write_bytes(bytes(data))
    for argv in (
        ["info", str(bad)],
        ["report", str(bad), "--out", str(tmp_path / "rep"), "--quiet"],
        ["compare", str(ref), str(bad)],
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "part-00001.parquet: corrupt (its sha256 differs" in err, argv
        assert "run the sweep again" in err and "Traceback" not in err
        assert err.count("\n") == 1
    assert not (tmp_path / "rep").exists()
    assert main(["info", str(ref)]) == 0  # the intact one still reads


def test_a_relative_out_reaches_a_worker_in_another_directory(small, tmp_path, monkeypatch):
    """N4: a Dask worker resolves a relative --out against its own cwd; the client now
    sends the resolved path. The stand-in cluster runs each task from another cwd."""
    import pandas as pd

    from pipeline.stages import dask_exec

    cfg, ref = small
    elsewhere = tmp_path / "worker-cwd"
    elsewhere.mkdir()
    seen = []

    def run_tasks(tasks, fn, finished, **kw):
        here = os.getcwd()
        for t in tasks.values():
            seen.append(t.out)
            os.chdir(elsewhere)
            try:
                c = fn(t)
            finally:
                os.chdir(here)
            finished(c)

    monkeypatch.setattr(dask_exec, "run_tasks", run_tasks)
    monkeypatch.chdir(tmp_path)
    assert main(["sweep", str(cfg), "--out", "rel/out", "--executor", "dask", "--quiet"]) == 0
    assert seen and all(s == str(tmp_path / "rel" / "out") for s in seen)
    assert not any(elsewhere.iterdir())
    got = pd.read_parquet(tmp_path / "rel" / "out").sort_values("walker_id")
    want = pd.read_parquet(ref).sort_values("walker_id")
    pd.testing.assert_frame_equal(got.reset_index(drop=True), want.reset_index(drop=True))


def _never(x):
    return x


def test_a_cluster_with_no_worker_times_out_with_a_message():
    """N5: with every worker gone the client used to wait silently (over 10 minutes)."""
    import time

    from distributed import Client, LocalCluster

    from pipeline.stages.dask_exec import DaskNoWorkers, run_tasks

    with (
        LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        t0 = time.monotonic()
        got = []
        with pytest.raises(DaskNoWorkers, match=r"no worker for 2 s; 3 of 3 chunks are not done"):
            run_tasks(
                {0: 0, 1: 1, 2: 2},
                _never,
                got.append,
                scheduler=client,
                no_worker_timeout_s=2.0,
                poll_s=0.25,
            )
        assert got == [] and time.monotonic() - t0 < 30


def test_a_full_disk_is_one_line_and_the_sweep_resumes(small, tmp_path, capsys):
    """N9: EFBIG (a file-size limit) while writing a part used to be a traceback. Now: one
    line, exit 1, no temporary file left, the manifest lists exactly the parts on disk, and
    the same command resumes to the reference dataset."""
    import resource

    import pandas as pd

    cfg, ref = small
    out = tmp_path / "full"
    part = (ref / "part-00000.parquet").stat().st_size
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (part // 2, hard))
    try:
        rc = main(["sweep", str(cfg), "--out", str(out), "--quiet"])
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    err = capsys.readouterr().err
    assert rc == 1, err
    assert err.startswith("flexwalk: error: writing ") and "part-00000.parquet" in err
    assert "File too large" in err and "run the same command again to resume" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not list(out.glob(".*tmp*")) and not (out / "_lock.json").exists()
    assert store_done(out) == sorted(int(p.name[5:-8]) for p in out.glob("part-*.parquet"))
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 0
    got, want = pd.read_parquet(out), pd.read_parquet(ref)
    pd.testing.assert_frame_equal(
        got.sort_values("walker_id").reset_index(drop=True),
        want.sort_values("walker_id").reset_index(drop=True),
    )


def store_done(out):
    from pipeline.stages import store

    return sorted((store.read_manifest(out) or {"done": []})["done"])


def test_enospc_reads_as_a_full_disk():
    import errno

    from pipeline.cli import _os_error

    msg = _os_error(OSError(errno.ENOSPC, "No space left on device", "/x/part-00003.parquet"))
    assert msg.startswith("writing /x/part-00003.parquet: No space left on device; ")
    assert "resume" in msg
    assert _os_error(OSError(errno.EROFS, "Read-only file system", "/x/a")).endswith(
        "Read-only file system"
    )


def test_a_lock_from_another_host_says_how_to_take_it_over(small, tmp_path, capsys):
    """N10: a lock left by a killed job on another node is never stale to this host; the
    message now says what to delete."""
    import json

    cfg, ref = small
    out = _copy(ref, tmp_path / "locked")
    lock = {"pid": 4242, "host": "node-17.cluster", "since": "2026-12-01T00:00:00Z"}
    (out / "_lock.json").write_text(json.dumps(lock))
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "already being written by PID 4242 on node-17.cluster" in err
    assert f"delete {out / '_lock.json'} and run the same command again" in err
    (out / "_lock.json").unlink()
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 0


def test_cycle_beyond_the_start_band_says_what_the_warm_up_did(capsys):
    """`cycle --phi-c 0.088pi` on `walking`: the 10 s warm-up takes 2 same-leg steps. The
    message says so, and that it is the start's convergence, not the reading's gait, that
    ends there."""
    assert main(["cycle", "--model", "walking", "--phi-c", "0.088pi", "--json"]) == 2
    err = capsys.readouterr().err
    assert "at φ_c = 0.088π does not walk steadily" in err
    assert "15 alternating and 2 same-leg steps" in err
    assert "not necessarily the end of the reading's gait" in err
    assert "Traceback" not in err and err.count("\n") == 1


# --- issue 37: nothing lands inside a dataset; readers name a foreign file ----------------


@pytest.mark.parametrize(
    "argv",
    [
        ["replay", "{ds}", "3", "--trace", "{ds}/w3.parquet"],  # F1
        ["replay", "{ds}", "3", "--plot", "{ds}/w3.png"],  # F6
        ["simulate", "--t-end", "1", "--trace", "{ds}/part-00001.parquet"],  # F7
        ["simulate", "--t-end", "1", "--plot", "{ds}/sub/w.png"],
    ],
)
def test_no_output_lands_inside_a_dataset(small, tmp_path, capsys, argv):
    """F1, F6, F7: a trace, plot or animation into (or under) a finished dataset was
    accepted; afterwards pd.read_parquet(DS) gave 274 rows, or info ended in a traceback,
    or a finished part was overwritten. Now: exit 2 before any work, the dataset intact."""
    import pandas as pd

    _, ref = small
    ds = _copy(ref, tmp_path / "ds")
    (ds / "sub").mkdir()
    before = _files(ds)
    assert main([a.format(ds=ds) for a in argv]) == 2
    err = capsys.readouterr().err
    assert "inside the flexwalk dataset" in err and "Traceback" not in err
    assert _files(ds) == before and len(pd.read_parquet(ds)) == 12


def test_a_foreign_file_in_a_dataset_is_named_not_read(small, tmp_path, capsys):
    """F6: a file flexwalk did not write (put there by hand) made info, report and replay
    end in ArrowInvalid; now each names it in one line."""
    _, ref = small
    ds = _copy(ref, tmp_path / "ds")
    (ds / "w3.png").write_bytes(b"\x89PNG not parquet")
    for argv in (
        ["info", str(ds)],
        ["report", str(ds), "--out", str(tmp_path / "rep"), "--quiet"],
        ["replay", str(ds), "3"],
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "w3.png" in err and "flexwalk did not write" in err and "Traceback" not in err


@pytest.mark.parametrize("wid", ["9223372036854775808", "-1", "12"])
def test_a_walker_id_out_of_range_is_one_line(small, capsys, wid):
    """F8: an ID past int64 gave an OverflowError traceback."""
    _, ref = small
    assert main(["replay", str(ref), wid]) == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]  # argparse's own refusals print the usage first
    assert "walker" in last.lower() and "Traceback" not in err


@pytest.mark.parametrize("flag", ["--dt", "--t-end"])
def test_a_negative_number_is_read_as_a_value(capsys, flag):
    """F12: `--dt -1e-4` was 'expected one argument' (argparse took it for an option); now
    the value is read and refused for what it is."""
    assert main(["simulate", flag, "-1e-4"]) == 2
    err = capsys.readouterr().err
    assert "expected one argument" not in err and flag in err and "Traceback" not in err


@pytest.mark.parametrize("axis", ["force_N", "sustained_force_N", "gust_force_N"])
def test_a_force_beyond_the_bodys_scale_is_refused(axis):
    """F9: gust_force_N = 1e9 was accepted; its diverged walkers carried distance_m -1074 m
    under a forward force. A force axis is bounded at 10 kN (15x body weight)."""
    with pytest.raises(InputError, match=axis):
        config_from_dict({"axes": {axis: [1e9]}}, "c.toml")
    config_from_dict({"axes": {axis: [9e3]}}, "c.toml")  # within the bound


def test_a_diverged_walker_has_no_distance_or_speed(ti_backend):
    """F9: a diverged walker's distance and speed are NaN, not a number (a ground 10^4
    times stiffer than the model's diverges at dt = 5e-4 s)."""
    import numpy as np

    from kernels.params import DEFAULT_READING, load_reading
    from pipeline.stages.classify import Thresholds
    from pipeline.stages.run import run_chunk
    from pipeline.stages.warmup import run_warmup

    r = load_reading(DEFAULT_READING)
    warm = run_warmup(r, ti_backend, 5e-4, 10.0, 0.5)
    w = {"params.kg": np.array([1e10, r.params.kg]), "onset_phase": np.zeros(2),
         "model": np.array([DEFAULT_READING] * 2, dtype=object)}  # fmt: skip
    df = run_chunk(warm, w, np.arange(2), 2.0, Thresholds(), ti_backend)
    gone = df.outcome.astype(str) == "diverged"
    assert gone.tolist() == [True, False]
    assert df.distance_m[gone].isna().all() and df.mean_speed_mps[gone].isna().all()
    assert df.distance_m[~gone].notna().all()


def test_more_threads_than_cores_are_warned_about_and_cut(monkeypatch, capsys):
    """F11: --threads 999 on 2 cores was accepted silently, and every new count compiled the
    kernel again. Above the core count: a warning and the cores; the core count itself is
    the default (the cached kernels)."""
    from kernels.taichi_backend import _usable_threads

    monkeypatch.setattr("os.cpu_count", lambda: 2)
    assert _usable_threads(999) is None and "has 2 cores; using 2" in capsys.readouterr().err
    assert _usable_threads(2) is None and _usable_threads(None) is None
    assert _usable_threads(1) == 1 and capsys.readouterr().err == ""


def test_the_wording_of_f14(small, tmp_path, capsys):
    """F14: 'φ_b openπ', 'φ_b n/aπ', '0 walkers/s' on a resume, 'at most about 0 s', and
    compare's φ_m in rad."""
    from pipeline.cli.common import _estimate
    from pipeline.cli.studies import _edge
    from pipeline.stages.config import load_config

    assert _edge(None, True, "below") == "open (walks at every φ_c below the scan)"
    assert _edge(None, False, "above") == "none (no walking φ_c)"
    assert _edge(0.0612, False, "above") == "0.061π"
    cfg_path, ref = small
    assert "at most about a second" in _estimate(load_config(cfg_path), 2)
    capsys.readouterr()
    assert main(["sweep", str(cfg_path), "--out", str(ref)]) == 0  # all done: a resume
    err = capsys.readouterr().err
    assert "nothing to run (every chunk was done)" in err and "0 walkers/s" not in err
    assert main(["compare", str(ref), str(ref)]) == 0
    out = capsys.readouterr().out
    assert "forward, φ_m 0.05π: f50" in out and "phi_m_rad 0.1571" not in out


def _race_for_the_lock(out: str, q, ready, go) -> None:  # a spawned writer (picklable)
    import time

    from pipeline.stages.files import DirLock
    from pipeline.stages.store import StoreError

    ready.release()
    go.wait()  # both start together: the race is real
    try:
        with DirLock(out):
            q.put("won")
            time.sleep(0.5)
    except StoreError:
        q.put("busy")


def test_an_empty_lock_being_written_is_held_and_a_stale_one_goes_to_one_writer(tmp_path):
    """The lock: an empty _lock.json (a writer between O_EXCL and its write) was taken over
    as stale; now one younger than a second is held. And two processes racing on a stale
    lock (its PID gone): exactly one wins, three times over."""
    import json
    import multiprocessing as mp
    import os
    import time

    from pipeline.stages.files import LOCK, DirLock
    from pipeline.stages.store import StoreError

    out = tmp_path / "ds"
    out.mkdir()
    (out / LOCK).write_text("")
    with pytest.raises(StoreError, match="being written"):
        DirLock(out).__enter__()
    old = time.time() - 5
    os.utime(out / LOCK, (old, old))  # an empty lock left by a writer killed long ago
    with DirLock(out):
        pass
    ctx = mp.get_context("spawn")
    dead = ctx.Process(target=time.sleep, args=(0,))
    dead.start()
    dead.join()
    for _ in range(3):
        (out / LOCK).write_text(json.dumps({"pid": dead.pid, "host": os.uname().nodename}))
        q, ready, go = ctx.Queue(), ctx.Semaphore(0), ctx.Event()
        ps = [
            ctx.Process(target=_race_for_the_lock, args=(str(out), q, ready, go)) for _ in range(2)
        ]
        for p in ps:
            p.start()
        for _ in ps:
            ready.acquire()
        go.set()
        for p in ps:
            p.join(30)
        got = sorted(q.get(timeout=5) for _ in ps)
        assert got == ["busy", "won"], got


def test_a_damaged_sidecar_is_named_and_a_resume_computes_it_again(tmp_path, capsys):
    """F3: a flipped byte in _fig3.parquet or _boundary.parquet was not in the manifest's
    checksums: read as -99155 instead of -2.90 and drawn. Now each sidecar's sha256 is in
    the manifest: info and report name it, and a resume writes it again, bit for bit."""
    cfg = tmp_path / "f.toml"
    cfg.write_text(SMALL.replace("fig3_traces = false", "fig3_traces = true"))
    out = tmp_path / "ds"
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 0
    names = [n for n in ("_fig3.parquet", "_boundary.parquet") if (out / n).is_file()]
    assert "_fig3.parquet" in names  # (this sweep has no boundary walkers to trace)
    for name in names:
        f = out / name
        good = f.read_bytes()
        data = bytearray(good)
        data[len(data) // 2] ^= 0xFF
        f.write_bytes(bytes(data))
        for argv in (["info", str(out)], ["report", str(out), "--out", str(tmp_path / "r")]):
            assert main(argv) == 2, argv
            err = capsys.readouterr().err
            assert f"{name}: corrupt" in err and "Traceback" not in err, argv
        assert main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 0
        assert f.read_bytes() == good
        assert main(["info", str(out)]) == 0


def test_a_report_owns_its_folder(small, tmp_path, capsys):
    """F2: two reports into one --out at once mixed both datasets' figures, and a report into
    a folder of an older report left its stale figures beside the new page. Now a report
    replaces its folder whole, under a lock, with a _report.json naming its dataset; another
    dataset's report is replaced only with --overwrite; a folder of the user's files never."""
    import json

    _, ref = small
    other = _copy(ref, tmp_path / "other")
    rep = tmp_path / "rep"
    assert main(["report", str(ref), "--out", str(rep), "--quiet"]) == 0
    assert json.loads((rep / "_report.json").read_text())["dataset"] == str(ref.resolve())
    (rep / "stale_figure.png").write_bytes(b"old")  # as an older report's figure
    assert main(["report", str(ref), "--out", str(rep), "--quiet"]) == 0  # its own: replaced
    assert not (rep / "stale_figure.png").exists()
    before = _files(rep)
    assert main(["report", str(other), "--out", str(rep), "--quiet"]) == 2
    assert "holds the report of another dataset" in capsys.readouterr().err
    assert _files(rep) == before
    assert main(["report", str(other), "--out", str(rep), "--quiet", "--overwrite"]) == 0
    assert json.loads((rep / "_report.json").read_text())["dataset"] == str(other.resolve())
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("my notes")
    assert main(["report", str(ref), "--out", str(mine), "--quiet", "--overwrite"]) == 2
    assert "files a report does not write (notes.txt)" in capsys.readouterr().err
    assert (mine / "notes.txt").read_text() == "my notes"
    # a report under way holds the lock: a second one into the same folder is refused
    from pipeline.stages.files import DirLock

    with DirLock(tmp_path / ".rep.report-lock"):
        assert main(["report", str(other), "--out", str(rep), "--quiet"]) == 2
        assert "already being written" in capsys.readouterr().err
    assert not list(tmp_path.glob(".rep.*"))  # nothing left beside it


def test_a_resume_is_keyed_on_the_configs_meaning(small, tmp_path, capsys, monkeypatch):
    """F10: a comment-only edit was refused as 'the config text changed', --model on the
    command line was called a config change, and every refusal came after the warm-up. Now
    a comment or whitespace edit resumes, a change is refused naming its field, before any
    warm-up runs."""
    cfg, ref = small
    ds = _copy(ref, tmp_path / "ds")
    edited = tmp_path / "edited.toml"
    edited.write_text("# a comment\n" + cfg.read_text().replace(" = ", "  =  "))
    assert main(["sweep", str(edited), "--out", str(ds), "--quiet"]) == 0
    assert "already done" not in capsys.readouterr().err  # (quiet) and nothing was refused

    import pipeline.stages.sweep as sweep_mod

    def no_warmup(*a, **k):
        raise AssertionError("the warm-up ran before the refusal")

    monkeypatch.setattr(sweep_mod, "run_warmup", no_warmup)
    longer = tmp_path / "longer.toml"
    longer.write_text(cfg.read_text().replace("horizon_s = 1.0", "horizon_s = 2.0"))
    assert main(["sweep", str(longer), "--out", str(ds), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "settings.horizon_s 1.0 -> 2.0" in err and "Traceback" not in err
    assert main(["sweep", str(cfg), "--out", str(ds), "--model", "walking-neural"]) == 2
    assert "the config's axes.model; the model reading(s) changed" in capsys.readouterr().err
    monkeypatch.undo()
    assert main(["sweep", str(cfg), "--out", str(ds), "--model", "walking", "--quiet"]) == 0
