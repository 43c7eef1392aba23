"""Results folders that two runs share, or that are not oscbudget's: nothing lost, nothing mixed."""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from oscbudget.cli import cli
from oscbudget.results.files import FolderLock

ROOT = Path(__file__).resolve().parents[2]
PROFILE = ROOT / "profiles" / "og2-rate.yaml"


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def _held(lock_path: Path) -> bool:
    """Whether another process holds the flock on lock_path (probed without taking it for long)."""
    try:
        fd = os.open(lock_path, os.O_RDWR)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    except BlockingIOError:
        return True
    finally:
        os.close(fd)


@pytest.mark.slow
def test_a_second_run_into_a_busy_folder_is_refused_and_the_first_is_not_mixed(tmp_path):
    """Run A (seed 1) holds out/; run B (seed 2) into out/ while A runs is refused with exit 2,
    naming A's process; A finishes with exactly the numbers of a seed-1 run made alone."""
    out = tmp_path / "out"
    a = subprocess.Popen([sys.executable, "-c", "from oscbudget.cli import main; main()", "run", str(PROFILE), "-o", str(out), "--seed", "1",
                          "--samples", "3000", "--no-report", "-q"], cwd=tmp_path, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    lock = out.parent / ".out.lock"
    deadline = time.monotonic() + 120
    try:
        # probed as soon as A holds the flock, before A may have written its line: the refusal
        # must still name A (FolderLock.holder waits for the line; CI once saw '?' here)
        while not _held(lock):
            assert a.poll() is None and time.monotonic() < deadline, a.communicate()
            time.sleep(0.05)
        r = invoke("run", PROFILE, "-o", out, "--seed", 2, "--samples", 3000, "--no-report", "-q")
        assert r.exit_code == 2 and "in use by another oscbudget process" in r.stderr and str(a.pid) in r.stderr, r.output
        assert "Traceback" not in r.output
        stdout, stderr = a.communicate(timeout=300)
    finally:
        if a.poll() is None:
            a.kill()
            a.communicate()
    assert a.returncode == 0, stderr
    alone = tmp_path / "alone"
    assert invoke("run", PROFILE, "-o", alone, "--seed", 1, "--samples", 3000, "--no-report", "-q").exit_code == 0
    assert (out / "samples.parquet").read_bytes() == (alone / "samples.parquet").read_bytes()
    assert json.loads((out / "summary.json").read_text())["seed"] == 1
    assert not lock.exists()  # released and removed by its holder


def test_the_lock_is_taken_over_after_its_holder_dies(tmp_path):
    """A holder killed outright leaves its lock file; the OS has released the flock, so the next
    run takes it over."""
    folder = tmp_path / "res"
    code = (f"import sys, time; sys.path.insert(0, {str(ROOT)!r}); from oscbudget.results.files import FolderLock; "
            f"FolderLock({str(folder)!r}).acquire(); print('held', flush=True); time.sleep(60)")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "held"
    with pytest.raises(BlockingIOError):
        FolderLock(folder).acquire()
    p.kill()
    p.wait()
    p.stdout.close()
    assert (tmp_path / ".res.lock").exists()
    with FolderLock(folder):
        assert _held_by_me(tmp_path / ".res.lock")


def test_a_refusal_names_a_holder_that_has_locked_but_not_yet_written(tmp_path):
    """The instant between a holder's flock and its line: the refused process reads the file
    empty. FolderLock.holder waits for the whole line (ending in a newline) instead of saying
    '?'; a holder that never writes gets '?' after the wait, not a hang."""
    code = ("import fcntl, os, sys, time; fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT); "
            "fcntl.flock(fd, fcntl.LOCK_EX); print('held', flush=True); time.sleep(float(sys.argv[2])); "
            "os.write(fd, b'%d late writer\\n' % os.getpid()); time.sleep(60)")
    for name, delay, wait, expected in (("late", 0.5, 5.0, "late writer"), ("never", 60.0, 0.3, "?")):
        folder = tmp_path / name
        p = subprocess.Popen([sys.executable, "-c", code, str(tmp_path / f".{name}.lock"), str(delay)],
                             stdout=subprocess.PIPE, text=True)
        try:
            assert p.stdout.readline().strip() == "held"
            with pytest.raises(BlockingIOError):
                FolderLock(folder).acquire()
            t0 = time.monotonic()
            said = FolderLock(folder).holder(wait=wait)
            assert expected in said and (expected == "?" or str(p.pid) in said), said
            assert time.monotonic() - t0 < wait + 1.0
        finally:
            p.kill()
            p.wait()
            p.stdout.close()


def _held_by_me(path: Path) -> bool:
    return str(os.getpid()) in path.read_text()


def test_a_gate_and_a_report_wait_for_no_run_but_refuse_a_busy_folder(tmp_path):
    out = tmp_path / "res"
    assert invoke("run", PROFILE, "-o", out, "--samples", 8, "--no-report", "-q").exit_code == 0
    with FolderLock(out):
        for args in (("gate", out), ("report", out)):
            r = CliRunner().invoke(cli, [str(a) for a in args])
            assert r.exit_code == 2 and "in use by another oscbudget process" in r.stderr, (args, r.output)
    r = CliRunner().invoke(cli, ["gate", str(out)])
    assert r.exit_code in (0, 1, 3), r.output


def test_a_folder_with_a_summary_but_no_marker_is_not_ours(tmp_path):
    """The issue's case: a summary.json alone does not make a folder oscbudget's."""
    f = tmp_path / "f"
    f.mkdir()
    (f / "summary.json").write_text("{}")
    (f / "important.csv").write_text("x\n")
    r = invoke("run", PROFILE, "-o", f, "--samples", 4, "--no-report")
    assert r.exit_code == 2 and "not an oscbudget results folder" in r.stderr, r.output
    assert (f / "important.csv").read_text() == "x\n" and (f / "summary.json").read_text() == "{}"
    assert sorted(p.name for p in f.iterdir()) == ["important.csv", "summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]  # no lock file, no staging left


def test_a_rerun_keeps_what_the_user_put_in_the_results_folder(tmp_path):
    """A real results folder with the user's notes.txt and mydata/ in it: the rerun is refused
    and names them, nothing is touched; moved out, the rerun replaces oscbudget's own files."""
    out = tmp_path / "res"
    assert invoke("run", PROFILE, "-o", out, "--samples", 8, "--no-report", "-q").exit_code == 0
    before = (out / "samples.parquet").read_bytes()
    (out / "notes.txt").write_text("my notes")
    (out / "mydata").mkdir()
    (out / "mydata" / "a.csv").write_text("1,2\n")
    r = invoke("run", PROFILE, "-o", out, "--samples", 8, "--seed", 9, "--no-report", "-q")
    assert r.exit_code == 2 and "mydata/, notes.txt" in r.stderr and "they are kept" in r.stderr, r.output
    assert (out / "notes.txt").read_text() == "my notes" and (out / "mydata" / "a.csv").read_text() == "1,2\n"
    assert (out / "samples.parquet").read_bytes() == before
    (out / "notes.txt").unlink()
    (out / "mydata" / "a.csv").unlink()
    (out / "mydata").rmdir()
    assert invoke("run", PROFILE, "-o", out, "--samples", 8, "--seed", 9, "--no-report", "-q").exit_code == 0
    assert (out / "samples.parquet").read_bytes() != before


def test_the_marker_lists_what_oscbudget_wrote_and_a_junit_file_inside_is_ours(tmp_path):
    out = tmp_path / "res"
    r = invoke("run", PROFILE, "-o", out, "--samples", 8, "-q", "--gate", "--junit", out / "junit.xml")
    assert r.exit_code in (0, 1, 3), r.output
    marker = json.loads((out / ".oscbudget.json").read_text())
    assert set(marker["files"]) == {"summary.json", "samples.parquet", "profile.yaml", "traces.npz", "report.html",
                                    "report.pdf", "junit.xml"}
    r = invoke("run", PROFILE, "-o", out, "--samples", 8, "--no-report", "-q")  # its own files: replaced
    assert r.exit_code == 0, r.output
    assert not (out / "junit.xml").exists()  # the folder is the new run's, whole


@pytest.mark.parametrize("kind", ["file", "empty"])
def test_an_empty_folder_is_used_and_a_file_is_refused(tmp_path, kind):
    target = tmp_path / "t"
    if kind == "file":
        target.write_text("not a folder")
        r = invoke("run", PROFILE, "-o", target, "--samples", 4, "--no-report", "-q")
        assert r.exit_code == 2 and "is a file" in r.stderr and target.read_text() == "not a folder"
    else:
        target.mkdir()
        assert invoke("run", PROFILE, "-o", target, "--samples", 4, "--no-report", "-q").exit_code == 0
        assert (target / ".oscbudget.json").exists()


def test_a_results_folder_follows_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        out = tmp_path / "res"
        assert invoke("run", PROFILE, "-o", out, "--samples", 4, "--no-report", "-q").exit_code == 0
        assert out.stat().st_mode & 0o777 == 0o755
    finally:
        os.umask(old)


# ----------------------------------------------------------------------------- other paths to a folder


def test_a_second_run_through_a_symlink_to_a_busy_folder_is_refused(tmp_path):
    """The lock was keyed on the path string: a run through a link into a folder another run
    held was not refused, and the first folder's summary said seed 7 over seed 8's samples."""
    real = tmp_path / "real"
    assert invoke("run", PROFILE, "-o", real, "--samples", 4, "--no-report", "-q").exit_code == 0
    (tmp_path / "link").symlink_to(real)
    (tmp_path / "sub").mkdir()
    for other in (tmp_path / "link", tmp_path / "sub" / ".." / "real"):
        with FolderLock(real):
            r = invoke("run", PROFILE, "-o", other, "--samples", 4, "--seed", 8, "--no-report", "-q")
            assert r.exit_code == 2 and "in use by another oscbudget process" in r.stderr, (other, r.output)
    assert json.loads((real / "summary.json").read_text())["seed"] != 8


def test_a_results_folder_named_through_a_symlink_stays_behind_its_link(tmp_path):
    """-o a symlink: the link was replaced by a folder and a dangling .link.old-PID was left."""
    real = tmp_path / "data" / "real"
    real.mkdir(parents=True)
    link = tmp_path / "link"
    link.symlink_to(real)
    for seed in (1, 2):  # into an empty folder, then over its own results
        assert invoke("run", PROFILE, "-o", link, "--samples", 4, "--seed", seed, "--no-report", "-q").exit_code == 0
        assert link.is_symlink() and os.readlink(link) == str(real)
        assert json.loads((real / "summary.json").read_text())["seed"] == seed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data", "link"]
    assert sorted(p.name for p in real.parent.iterdir()) == ["real"]  # no staging, no .old, no lock left


def test_a_mount_point_is_refused_before_the_monte_carlo(tmp_path, monkeypatch):
    """To another filesystem the swap's rename failed after the whole Monte Carlo, and the
    chunks went with it: a folder on another device than its parent is refused first."""
    import oscbudget.results.folder as folder

    out = tmp_path / "mnt"
    out.mkdir()
    real_stat = os.stat

    def stat(path, *a, **kw):
        st = real_stat(path, *a, **kw)
        if Path(path) == out:
            return os.stat_result((st.st_mode, st.st_ino, st.st_dev + 1, *tuple(st)[3:]))
        return st

    monkeypatch.setattr(folder.os, "stat", stat)
    r = invoke("run", PROFILE, "-o", out, "--samples", 4, "--no-report", "-q")
    assert r.exit_code == 2 and "is a mount point" in r.stderr and "give a folder inside it" in r.stderr, r.output
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("option", ["--json", "--junit"])
def test_a_file_option_writes_through_a_symlink_and_into_a_device(tmp_path, option):
    """--json and --junit replaced whatever stood at the path: a symlink became a file, and
    as root `--json /dev/full` replaced the device node."""
    import stat as st

    res = tmp_path / "res"
    if option == "--junit":
        assert invoke("run", PROFILE, "-o", res, "--samples", 8, "--no-report", "-q").exit_code == 0

    def command(path):
        return ("datasheet", PROFILE, "--samples", 8, "--json", path) if option == "--json" else \
            ("gate", res, "--junit", path)

    target = tmp_path / "kept" / "out.xml"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "link.xml"
    link.symlink_to(target)
    r = CliRunner().invoke(cli, [str(a) for a in command(link)])
    assert r.exit_code in (0, 1, 3), r.output
    assert link.is_symlink() and target.read_text() != "old" and target.stat().st_size > 10
    r = CliRunner().invoke(cli, [str(a) for a in command("/dev/null")])
    assert r.exit_code in (0, 1, 3) and st.S_ISCHR(os.stat("/dev/null").st_mode), r.output
    if Path("/dev/full").exists():
        r = CliRunner().invoke(cli, [str(a) for a in command("/dev/full")])
        assert r.exit_code == 2 and "No space left on device" in r.stderr, r.output
        assert st.S_ISCHR(os.stat("/dev/full").st_mode)
    r = CliRunner().invoke(cli, [str(a) for a in command(tmp_path)])
    assert r.exit_code == 2 and "is a directory" in r.stderr, r.output  # click refuses a folder itself


def test_a_report_rebuilt_in_a_folder_that_lost_its_marker_marks_the_results_too(tmp_path):
    """An artifact upload drops dotfiles: `oscbudget report` then marked the folder with the
    report alone, and the next run refused the folder's own files."""
    out = tmp_path / "res"
    assert invoke("run", PROFILE, "-o", out, "--samples", 4, "--no-report", "-q").exit_code == 0
    (out / ".oscbudget.json").unlink()
    shutil.rmtree(out / ".chunks")
    assert invoke("report", out).exit_code == 0
    assert set(json.loads((out / ".oscbudget.json").read_text())["files"]) == {
        "summary.json", "samples.parquet", "profile.yaml", "traces.npz", "report.html", "report.pdf"}
    r = invoke("run", PROFILE, "-o", out, "--samples", 4, "--seed", 5, "--no-report", "-q")
    assert r.exit_code == 0, r.output
    (out / ".oscbudget.json").unlink()
    (out / "mine.txt").write_text("mine")  # what is not a result stays the user's
    assert invoke("report", out).exit_code == 0
    r = invoke("run", PROFILE, "-o", out, "--samples", 4, "--no-report", "-q")
    assert r.exit_code == 2 and "mine.txt" in r.stderr


def test_a_damaged_marker_is_called_damaged(tmp_path):
    """A marker holding {"x": 1} was reported as missing."""
    out = tmp_path / "res"
    assert invoke("run", PROFILE, "-o", out, "--samples", 4, "--no-report", "-q").exit_code == 0
    (out / ".oscbudget.json").write_text('{"x": 1}')
    r = invoke("run", PROFILE, "-o", out, "--samples", 4, "--no-report", "-q")
    assert r.exit_code == 2 and "is not oscbudget's marker (damaged or edited)" in r.stderr, r.output
