"""A campaign folder and its processes: one campaign process at a time in a folder (a lock that a killed process
does not leave behind), and local workers that end when the campaign process does, however it ended."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_campaign import CAMPAIGN, write

from hexarotor.campaign.lock import lock_folder
from hexarotor.campaign.shards import read_manifest
from hexarotor.cli.campaign import program
from hexarotor.cli.main import main

HOLD = "import sys, time; from pathlib import Path; from hexarotor.campaign.lock import lock_folder\n" \
       "held = lock_folder(Path(sys.argv[1]), '--resume'); print('held', flush=True); time.sleep(600)\n"


def children_of(pid: int) -> list[int]:
    """Process ids whose parent is `pid` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_a_folder_in_use_is_refused_and_a_killed_holder_leaves_no_lock(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture) -> None:
    path = write(tmp_path, CAMPAIGN.replace("runs = 6", "runs = 2"))
    assert main(["campaign", str(path), "--workers", "1", "--out", str(tmp_path / "c")]) == 0
    capsys.readouterr()
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path / "c")], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main(["campaign", str(path), "--workers", "1", "--resume", str(tmp_path / "c")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "another campaign process" in err and f"pid {holder.pid}" in err, err
        with pytest.raises(Exception, match="another campaign process"):
            lock_folder(tmp_path / "c", "--resume")
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    # The kernel released the killed holder's lock: the folder is free, the file left behind does not matter.
    assert (tmp_path / "c" / ".lock").exists()
    assert main(["campaign", str(path), "--workers", "1", "--resume", str(tmp_path / "c")]) == 0
    with lock_folder(tmp_path / "c", "--resume"):
        pass


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process table from /proc")
def test_workers_end_when_the_campaign_process_is_killed(tmp_path: Path) -> None:
    path = write(tmp_path, CAMPAIGN.replace("runs = 6", "runs = 40").replace("shard_size = 2", "shard_size = 1"))
    process = subprocess.Popen([sys.executable, "-m", "hexarotor", "campaign", str(path), "--workers", "2", "--out",
                                str(tmp_path / "k")], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               cwd=tmp_path)
    deadline = time.time() + 180
    while time.time() < deadline and not read_manifest_done(tmp_path / "k"):
        time.sleep(0.05)
    workers = children_of(process.pid)
    assert len(workers) >= 2, workers  # the two workers (and multiprocessing's resource tracker)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    # A worker ends within half a second of noticing; one still importing (on a loaded machine) notices as soon
    # as it starts, having been told its parent's id.
    deadline = time.time() + 90
    while time.time() < deadline and any(alive(pid) for pid in workers):
        time.sleep(0.1)
    assert not any(alive(pid) for pid in workers), [pid for pid in workers if alive(pid)]


def read_manifest_done(folder: Path) -> bool:
    try:
        return bool(read_manifest(folder)["done"])
    except Exception:
        return False


def test_resume_flies_again_a_shard_of_another_campaign_and_rebuilds_unreadable_results(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from test_campaign import rows_of

    path = write(tmp_path, CAMPAIGN.replace("runs = 6", "runs = 4"))
    other = tmp_path / "other"
    other.mkdir()
    other_path = write(other, CAMPAIGN.replace("runs = 6", "runs = 4").replace("seed = 11", "seed = 12"))
    for source, out in ((path, "a"), (other_path, "b")):
        assert main(["campaign", str(source), "--workers", "1", "--out", str(tmp_path / out)]) == 0
    intact = rows_of(tmp_path / "a")
    statistics = (tmp_path / "a" / "statistics.json").read_text()
    assert rows_of(tmp_path / "b") != intact
    # Shard 1 of the campaign with another seed, copied in: same shape, other rows. Flown again, and said so.
    shard = Path("shards") / "shard-000001.parquet"
    (tmp_path / "a" / shard).write_bytes((tmp_path / "b" / shard).read_bytes())
    capsys.readouterr()
    assert main(["campaign", str(path), "--workers", "1", "--resume", str(tmp_path / "a")]) == 0
    captured = capsys.readouterr()
    assert "from another campaign or of other runs (1); they are flown again" in captured.err, captured.err
    assert rows_of(tmp_path / "a") == intact
    assert (tmp_path / "a" / "statistics.json").read_text() == statistics
    # A finished campaign whose statistics are not JSON and whose report is gone: both written again.
    (tmp_path / "a" / "statistics.json").write_text("{ truncated")
    (tmp_path / "a" / "report.md").unlink()
    assert main(["campaign", "--workers", "1", "--resume", str(tmp_path / "a")]) == 0
    assert "statistics.json and report.md written again" in capsys.readouterr().out
    assert (tmp_path / "a" / "statistics.json").read_text() == statistics
    assert (tmp_path / "a" / "report.md").stat().st_size > 0


def test_a_worker_whose_campaign_is_already_gone_ends_at_once() -> None:
    """A worker that starts after its campaign process died (still importing when the parent was killed) is told
    its parent's id and ends as soon as it starts, instead of taking init for its parent and flying on."""
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()  # a process id that is no one's parent now
    start = time.monotonic()
    worker = subprocess.run([sys.executable, "-c", "import time; from hexarotor.campaign.shards import "
                             f"_worker_start; _worker_start({gone.pid}); time.sleep(60)"], timeout=50)
    assert worker.returncode == 1 and time.monotonic() - start < 15


CLUSTER = """
import time
if __name__ == "__main__":
    from distributed import LocalCluster
    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None)
    print(cluster.scheduler_address, flush=True)
    time.sleep(600)
"""


@pytest.mark.slow
def test_a_dask_scheduler_that_goes_away_is_one_line_with_the_command_that_finishes(tmp_path: Path) -> None:
    """Issue 31, item 9: distributed's own reconnection traceback reached the terminal, and the message was two
    lines. Now one line, the resume command; and that command finishes the campaign (here on this machine)."""
    import shlex

    path = write(tmp_path, CAMPAIGN.replace("runs = 6", "runs = 40").replace("shard_size = 2", "shard_size = 1"))
    (tmp_path / "cluster.py").write_text(CLUSTER)
    cluster = subprocess.Popen([sys.executable, str(tmp_path / "cluster.py")], stdout=subprocess.PIPE,
                               stderr=subprocess.DEVNULL, text=True, cwd=tmp_path, start_new_session=True)
    campaign = None
    try:
        address = cluster.stdout.readline().strip()
        assert address.startswith("tcp://"), address
        campaign = subprocess.Popen([sys.executable, "-m", "hexarotor", "campaign", str(path), "--scheduler", address,
                                     "--out", str(tmp_path / "d")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    text=True, cwd=tmp_path)
        deadline = time.time() + 180
        while time.time() < deadline and not read_manifest_done(tmp_path / "d") and campaign.poll() is None:
            time.sleep(0.05)
        os.killpg(cluster.pid, signal.SIGKILL)  # the scheduler, its nanny and its worker
        _, err = campaign.communicate(timeout=180)
    finally:
        if cluster.poll() is None:
            os.killpg(cluster.pid, signal.SIGKILL)
        cluster.wait()
        if campaign is not None and campaign.poll() is None:
            campaign.kill()
            campaign.wait()
    assert campaign.returncode == 1, err
    assert "Traceback" not in err and "distributed." not in err, err
    (line,) = [line for line in err.splitlines() if line.startswith("hexarotor:")]
    assert line.startswith(f"hexarotor: campaign stopped: the Dask scheduler at {address} went away ("), err
    assert line.endswith(f"; the finished shards are kept. Finish it with: {program()} campaign --resume "
                         f"{shlex.quote(str(tmp_path / 'd'))}"), err
    done = read_manifest(tmp_path / "d")["done"]
    assert 1 <= len(done) < 40
    finished = subprocess.run([*shlex.split(line.split("Finish it with: ")[1]), "--workers", "1"],
                              capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert finished.returncode == 0, finished.stderr
    assert len(read_manifest(tmp_path / "d")["done"]) == 40
