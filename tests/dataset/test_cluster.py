"""The dataset job on a Dask ``LocalCluster`` of two worker processes (the ``cluster`` extra).

The same files byte for byte as in this process and on two local processes, and the same
after being stopped at random points and resumed — stopped by cancelling the queued tasks
in this process, and by killing a ``pfields dataset --scheduler`` client process.
"""

from __future__ import annotations

import random
from pathlib import Path

import pytest

import pfields as pf
from pfields import dataset as ds
from pfields.runner import TMP_PREFIX, process_pool

distributed = pytest.importorskip("distributed")

CONFIG = ds.DatasetConfig(views_per_panorama=6, width=48, height=40)


def files_of(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in folder.rglob("*")
        if p.is_file() and p.name != ".pfields.lock"
    }


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("panoramas")
    for seed in range(4):
        pf.write_image(folder / f"p{seed}.png", pf.synthetic_panorama(256, 128, seed=seed))
    return folder


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


class StopAfter:
    """An executor that raises KeyboardInterrupt at its n-th submit (a Ctrl-C mid-run), once
    the tasks before it are done."""

    def __init__(self, executor, n):
        self.executor, self.n, self.submitted = executor, n, []

    def submit(self, fn, *args):
        self.n -= 1
        if self.n < 0:
            for future in self.submitted:
                future.result()
            raise KeyboardInterrupt
        self.submitted.append(self.executor.submit(fn, *args))
        return self.submitted[-1]


@pytest.mark.slow
def test_local_cluster_writes_the_same_files(tmp_path, source, client):
    here, local, dask = tmp_path / "here", tmp_path / "local", tmp_path / "dask"
    ds.generate(CONFIG, source, here, progress=False)
    with process_pool(2, preload=("pfields.dataset.job",)) as pool:
        ds.generate(CONFIG, source, local, executor=pool, progress=False)
    summary = ds.generate(CONFIG, source, dask, executor=client.get_executor(), progress=False)
    assert summary.workers == 2
    assert summary.written == 24
    assert files_of(here) == files_of(local) == files_of(dask)

    # stopped at random points (queued tasks cancelled), then resumed: the same files
    resumed = tmp_path / "resumed"
    rng = random.Random(3)
    for _ in range(3):
        stopper = StopAfter(client.get_executor(), rng.randrange(2, 4))
        with pytest.raises(KeyboardInterrupt):
            ds.generate(CONFIG, source, resumed, executor=stopper, progress=False)
    client.run(lambda: None)  # the cluster is still usable
    final = ds.generate(CONFIG, source, resumed, executor=client.get_executor(), progress=False)
    assert final.skipped > 0
    assert not list(resumed.rglob(f"{TMP_PREFIX}*"))
    assert files_of(resumed) == files_of(here)


@pytest.mark.slow
def test_the_commands_run_on_a_scheduler(tmp_path, source, client, capsys):
    from pfields.cli import main

    address = client.scheduler.address
    out = tmp_path / "out"
    args = ["dataset", str(source), str(out), "--size", "48x40", "--views-per-panorama", "6"]
    assert main([*args, "--scheduler", address, "--quiet"]) == 0
    assert "24 views written" in capsys.readouterr().err
    here = tmp_path / "here"
    ds.generate(CONFIG, source, here, progress=False)
    assert files_of(out) == files_of(here)
    # evaluate the dataset's fields against themselves on the cluster: all zero
    fields = str(out / "fields")
    assert main(["evaluate", fields, fields, "--scheduler", address, "--jsonl"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 25
    assert '"up_mean_deg": 0.0' in lines[-1]


def test_an_unreachable_scheduler_is_one_line(tmp_path, source, capsys, monkeypatch):
    from pfields.cli import main

    def refused(address, timeout):
        raise OSError(f"Timed out trying to connect to {address} after {timeout} s")

    monkeypatch.setattr(distributed, "Client", refused)
    args = ["dataset", str(source), str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith(
        "pfields dataset: error: cannot reach the Dask scheduler tcp://127.0.0.1:9"
    )
    assert err.count("\n") == 1


@pytest.mark.slow
def test_the_cluster_page_example_runs(tmp_path):
    import re
    import subprocess
    import sys

    page = (Path(__file__).resolve().parents[2] / "docs" / "cluster.md").read_text()
    code = re.findall(r"```python\n(.*?)```", page, flags=re.S)[0]
    script = tmp_path / "example.py"
    script.write_text(code)
    work = tmp_path / "work"
    work.mkdir()
    done = subprocess.run(
        [sys.executable, str(script), str(work)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "32 views written" in done.stdout
    assert "32 views; scene0_0000 (96, 128, 3) pinhole" in done.stdout
    assert "up error of the fields against themselves: 0.0" in done.stdout


@pytest.mark.slow
def test_a_killed_client_then_resumed_is_byte_identical(tmp_path, source, client):
    """``pfields dataset --scheduler`` killed (SIGKILL, SIGTERM) at random points
    while its tasks run on the cluster, then resumed: every file under its final name
    loads after each kill, and the end result is the files of an uninterrupted run."""
    import signal
    import subprocess
    import sys
    import time

    config = ds.DatasetConfig(views_per_panorama=48, width=64, height=48)
    reference = tmp_path / "reference"
    ds.generate(config, source, reference, progress=False)
    out = tmp_path / "out"
    args = [sys.executable, "-m", "pfields", "dataset", str(source), str(out), "--size",
            "64x48", "--views-per-panorama", "48", "--scheduler", client.scheduler.address,
            "--quiet"]  # fmt: skip

    def finished() -> list[Path]:
        folder = out / "fields"
        return [p for p in folder.iterdir() if p.name[0] != "."] if folder.is_dir() else []

    def cluster_idle() -> bool:
        def count(dask_scheduler):
            return len(dask_scheduler.tasks)

        # the workers' temporaries (the killed client's own manifest under way is stale:
        # the next run removes it)
        views = [p for sub in ("images", "fields") for p in (out / sub).glob(f"{TMP_PREFIX}*")]
        return client.run_on_scheduler(count) == 0 and not views

    rng = random.Random(5)
    interrupted = 0
    for signum in (signal.SIGKILL, signal.SIGTERM, signal.SIGKILL):
        target = len(finished()) + rng.randrange(1, 12)  # kill after this many views
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60
        while proc.poll() is None and len(finished()) < target:
            assert time.monotonic() < deadline, "the run did not start"
            time.sleep(0.01)
        if proc.poll() is None:
            interrupted += 1
            proc.send_signal(signum)
        _, err = proc.communicate(timeout=30)
        if signum != signal.SIGKILL and proc.returncode in (130, 143):
            assert err.count("\n") == 1, err  # one line, no traceback
        deadline = time.monotonic() + 30
        while not cluster_idle():  # the dead client's running tasks finish their writes
            assert time.monotonic() < deadline, "tasks of a dead client still running"
            time.sleep(0.05)
        for field in finished():
            pf.load_field(field)  # every file under a final name is complete
    assert interrupted >= 2
    done = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert not list(out.rglob(f"{TMP_PREFIX}*"))
    assert files_of(out) == files_of(reference)
