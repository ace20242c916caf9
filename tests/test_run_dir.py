"""One output folder holds one run: ``mjquad run --out DIR`` refuses a folder that holds another
run (unless ``--overwrite``, which removes the old run's files first) and never writes into a
folder of other files; a second process on the same folder refuses at once, through a lock that a
killed process cannot leave stuck; what a killed run left behind is removed by the next."""

import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import hop_toml

from mjquad.cli import main
from mjquad.files import LOCK_FILE


@pytest.fixture(scope="module")
def hop(tmp_path_factory):
    p = tmp_path_factory.mktemp("hop") / "hop.toml"
    p.write_text(hop_toml(duration_s=0.5, dwell_s=0.5))
    return p


def run(hop, out, *extra):
    return main(["run", str(hop), "--out", str(out), "--no-video", "--figures", "none", "--quiet", *extra])


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def test_a_folder_with_another_run_is_refused_unless_overwrite_which_clears_it_first(hop, tmp_path, capsys):
    out = tmp_path / "run"
    assert run(hop, out) == 0
    stale = out / "plans.png"  # what an earlier run with other outputs left
    stale.write_bytes(b"old")
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert run(hop, out) == 2
    line = one_error_line(capsys)
    assert line.startswith("mjquad: error: --out: ") and "holds another run; give --overwrite" in line, line
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before  # nothing written
    assert run(hop, out, "--overwrite") == 0
    assert not stale.exists() and (out / "metrics.json").exists()


def test_a_folder_of_other_files_is_never_written_into(hop, tmp_path, capsys):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "chapter1.tex").write_text("mine")
    for extra in ((), ("--overwrite",)):
        assert run(hop, out, *extra) == 2
        assert "holds files that are not a run's (chapter1.tex)" in one_error_line(capsys)
        assert sorted(p.name for p in out.iterdir()) == ["chapter1.tex"]


def _holder(directory) -> subprocess.Popen:
    """Another process holding the folder's lock (as a running mjquad would)."""
    code = ("import sys, time; from mjquad.files import DirectoryLock; lock = DirectoryLock(sys.argv[1]); "
            "print('locked', flush=True); time.sleep(60)")
    p = subprocess.Popen([sys.executable, "-c", code, str(directory)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "locked"
    return p


def test_a_second_process_on_the_same_folder_refuses_at_once_and_a_killed_one_leaves_no_stuck_lock(hop, tmp_path, capsys):
    out = tmp_path / "busy"
    out.mkdir()
    holder = _holder(out)
    try:
        t0 = time.perf_counter()
        assert run(hop, out) == 2
        assert "another mjquad process is writing to" in one_error_line(capsys)
        assert time.perf_counter() - t0 < 5.0  # at once: no waiting on the lock
        camp = main(["compare", str(hop), "--controllers", "pd", "--seeds", "0", "--out", str(out),
                     "--no-video", "--no-report", "--quiet"])
        assert camp == 2 and "another mjquad process is writing to" in one_error_line(capsys)
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    assert (out / LOCK_FILE).exists()  # the file stays; the kernel released its lock with the process
    assert run(hop, out) == 0


def test_what_a_killed_run_left_is_removed_by_the_next(hop, tmp_path):
    out = tmp_path / "killed"
    out.mkdir()
    left = out / ".log.npz.tmp.999999"  # a temporary file of a process that was SIGKILLed
    left.write_bytes(b"half a log")
    assert run(hop, out) == 0
    assert not left.exists() and (out / "log.npz").exists()
