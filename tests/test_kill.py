"""Fault injection: a study killed (``kill -9`` or ``SIGTERM``) at a random moment leaves no process
of its sweep behind and no complete row lost, and reruns to its end; a worker killed under a
batched sweep (as the out-of-memory killer would) is replaced, and every job ends with a row."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.store.results import load
from bench.studies import qube
from bench.studies.study import experiment_jobs
from tests.conftest import FAST, ROOT

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc")]


def _with_env(marker: str) -> list[int]:
    """The live processes whose environment holds ``marker`` (``KEY=VALUE``)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            try:
                if marker.encode() in (entry / "environ").read_bytes().split(b"\0"):
                    state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
                    if state != "Z":
                        found.append(int(entry.name))
            except OSError:
                continue
    return found


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(entry.name))
            except OSError:
                continue
    return out


def _gone(marker: str, within: float = 10.0) -> bool:
    end = time.monotonic() + within
    while time.monotonic() < end:
        if not _with_env(marker):
            return True
        time.sleep(0.2)
    return False


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM])
def test_a_killed_study_leaves_no_process_and_no_lost_row(tmp_path: Path, how: signal.Signals) -> None:
    seed = random.randrange(1 << 16)
    wait = random.Random(seed).uniform(6.0, 20.0)  # (the seed is in the failure's message)
    res, work = tmp_path / "res", tmp_path / "work"
    cmd = [sys.executable, "-m", "bench.qube", "--results-dir", str(res), "--work-dir", str(work), "train.epochs=3"]
    study = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(wait)
    study.send_signal(how)
    study.wait()
    marker = f"KKL_PARENT={study.pid}"
    assert _gone(marker), f"seed {seed}: processes of the sweep outlived the study: {_with_env(marker)}"
    table = work / "runs.csv"
    before = set(load(table).run_id) if table.exists() else set()  # every complete row parses
    out = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, f"seed {seed}: {out.stderr[-2000:]}"
    after = load(table)
    assert before <= set(after.run_id) and (after.status == "ok").all(), f"seed {seed}"
    jobs = sum(len(experiment_jobs(name, [])) for name in qube.EXPERIMENTS)
    assert len(load(res)) == jobs, f"seed {seed}: {len(load(res))} rows for {jobs} jobs"


def test_a_killed_worker_is_replaced_and_every_job_gets_its_row(tmp_path: Path) -> None:
    seed = random.randrange(1 << 16)
    wait = random.Random(seed).uniform(0.0, 1.0)  # after the workers start (they live about 3 s)
    res = tmp_path / "res"
    cmd = [sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", "method=mlp,wm", "gamma=3,30",
           "seed=0,1,2,3,4", *FAST, "data.n_test=10", "lipschitz.exact=false", f"results_dir={res}", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    launcher = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    pick, killed, started = random.Random(seed), None, None
    end = time.monotonic() + 300
    while killed is None and launcher.poll() is None and time.monotonic() < end:
        time.sleep(0.1)
        workers = [w for server in _children(launcher.pid) for w in _children(server)]
        if workers and started is None:
            started = time.monotonic()
        if workers and time.monotonic() - started >= wait:
            try:
                os.kill(pick.choice(workers), signal.SIGKILL)
                killed = True
            except ProcessLookupError:  # (a worker that had just ended)
                continue
    assert killed, f"seed {seed}: no worker process killed"
    _, stderr = launcher.communicate(timeout=900)
    assert launcher.returncode in (0, 1), f"seed {seed}: {stderr[-2000:]}"
    assert "Traceback" not in stderr and "BrokenProcessPool" not in stderr, f"seed {seed}: {stderr[-2000:]}"
    df = load(res)
    assert len(df) == 15, f"seed {seed}: {len(df)} rows"  # 20 jobs; each of mlp's two gammas is the same run
    assert set(df.status) <= {"ok", "failed:worker"}, f"seed {seed}: {df.status.tolist()}"
