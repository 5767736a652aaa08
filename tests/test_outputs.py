"""Where the CLI writes (jaxseep.cli._outputs, the checks of jaxseep.cli._common): paths refused
before any work as one line by doing what the run will do; one run per output folder (a lock
with the holder's pid, a dead holder's lock taken over); a result set replaced whole, so a
failed write (a full disk: a 2 MB tmpfs where this machine lets us mount one) leaves the
earlier complete run as it was; SIGTERM and SIGINT end a command with one line, 143 and 130."""

import errno
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from jaxseep.cli import _outputs as outputs
from jaxseep.cli._common import check_input_file, check_output_file, check_output_folder

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _one_line(err) -> str:
    text = str(err)
    assert "\n" not in text, text
    return text


# --- the path checks --------------------------------------------------------------------------


@pytest.mark.parametrize("check", [check_output_file, check_output_folder])
def test_an_empty_path_is_refused(check):
    with pytest.raises(ValueError, match="^--out: an empty path"):
        check("", "--out")


@pytest.mark.parametrize("check", [check_output_file, check_output_folder])
@pytest.mark.parametrize("where", ["relative", "absolute", "below a missing folder"])
def test_a_300_character_name_is_one_line_not_an_oserror(tmp_path, check, where):
    name = "n" * 300
    path = {"relative": name, "absolute": str(tmp_path / name),
            "below a missing folder": str(tmp_path / "new" / name)}[where]
    with pytest.raises(ValueError, match="^--out: .*File name too long") as info:
        check(path, "--out")
    assert " characters)" in _one_line(info.value)  # the long name shortened, its length said
    assert os.listdir(tmp_path) == []  # the probe left nothing behind


def test_a_name_that_leaves_no_room_for_the_atomic_temporary_is_refused_saying_so(tmp_path):
    with pytest.raises(ValueError, match="writing it atomically .* shorten it by"):
        check_output_file(str(tmp_path / ("z" * 250)), "--out")


def test_a_folder_given_where_a_file_is_expected_and_the_reverse(tmp_path):
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(ValueError, match="is a folder, not a file"):
        check_output_file(str(tmp_path), "--partial")
    with pytest.raises(ValueError, match="is a folder, not a file"):
        check_output_file(str(tmp_path / "sub") + os.sep, "--png")
    with pytest.raises(ValueError, match="exists and is not a folder"):
        check_output_folder(str(tmp_path / "file.txt"), "--out")
    with pytest.raises(ValueError, match="is a file, not a folder"):
        check_output_file(str(tmp_path / "file.txt" / "x.png"), "--png")


@pytest.mark.parametrize("check, path", [(check_output_file, "/proc/self/result.json"),
                                         (check_output_folder, "/proc/jaxseep-out"),
                                         (check_output_file, "/proc/jaxseep/x.npz")])
def test_a_virtual_file_system_is_refused_even_where_os_access_says_yes(check, path):
    if not os.path.isdir("/proc/self"):
        pytest.skip("no /proc on this machine")
    with pytest.raises(ValueError, match=f"^--out: {path}") as info:
        check(path, "--out")
    _one_line(info.value)


def test_a_read_only_folder_is_refused(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes in a mode-555 folder (the /proc test covers root)")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(ValueError, match="Permission denied"):
            check_output_folder(str(ro), "--out")
        with pytest.raises(ValueError, match="Permission denied"):
            check_output_file(str(ro / "a.json"), "--out")
    finally:
        ro.chmod(0o755)


def test_writable_paths_pass_and_the_checks_leave_nothing_behind(tmp_path):
    check_output_file(str(tmp_path / "a" / "b" / "c.npz"), "--out")
    check_output_file(str(tmp_path / "c.npz"), "--out")
    check_output_folder(str(tmp_path / "new" / "deeper"), "--out")
    check_output_folder(str(tmp_path), "--out")
    (tmp_path / "old.json").write_text("{}")
    check_output_file(str(tmp_path / "old.json"), "--out")
    assert sorted(os.listdir(tmp_path)) == ["old.json"]
    assert (tmp_path / "old.json").read_text() == "{}"


def test_input_files_missing_empty_a_folder_or_too_long_are_one_line(tmp_path):
    for path, says in [("", "an empty path"), (str(tmp_path), "is a folder"),
                       (str(tmp_path / "none.npz"), "does not exist"),
                       ("c" * 300, "File name too long")]:
        with pytest.raises(ValueError, match=f"^--cell: .*{says}") as info:
            check_input_file(path, "--cell", "a cell file")
        _one_line(info.value)


# --- one run per folder ----------------------------------------------------------------------


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_second_run_into_a_locked_folder_is_refused_naming_the_holder(tmp_path):
    out = tmp_path / "out"
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import sys, time
        from jaxseep.cli._outputs import FolderLock
        FolderLock({str(out)!r}).acquire()
        print("held", flush=True)
        time.sleep(60)
        """)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(ValueError, match=f"in use by another jaxseep run \\(pid {holder.pid}"):
            outputs.FolderLock(out).acquire()
    finally:
        holder.kill()
        holder.wait()
    with outputs.FolderLock(out) as lock:  # the holder is gone: its lock is taken over
        assert lock.path.read_text().split()[0] == str(os.getpid())
    assert not (out / outputs.LOCK_NAME).exists()


@pytest.mark.parametrize("content", ["{pid}\n", "{pid} 1\n", "", "garbage\n"])
def test_a_stale_lock_is_taken_over(tmp_path, content):
    (tmp_path / outputs.LOCK_NAME).write_text(content.format(pid=_dead_pid()))
    with outputs.FolderLock(tmp_path, "--out") as lock:
        assert lock.path.read_text().split()[0] == str(os.getpid())
    assert os.listdir(tmp_path) == []


def test_a_lock_of_this_process_started_before_refuses_with_its_start_time(tmp_path):
    """The holder's start time is recorded: a pid reused by a new process is not the holder."""
    lock = outputs.FolderLock(tmp_path).acquire()
    try:
        pid, start = lock.path.read_text().split()
        assert int(pid) == os.getpid() and start.isdigit()
        with pytest.raises(ValueError, match="in use"):
            outputs.FolderLock(tmp_path).acquire()
    finally:
        lock.release()
    (tmp_path / outputs.LOCK_NAME).write_text(f"{os.getpid()} 1\n")  # our pid, not our start
    with outputs.FolderLock(tmp_path):
        pass


def test_a_folder_the_lock_created_is_removed_when_nothing_was_written(tmp_path):
    with outputs.locks_held():
        outputs.lock_folder(tmp_path / "a" / "b")
        assert (tmp_path / "a" / "b" / outputs.LOCK_NAME).exists()
    assert os.listdir(tmp_path) == []


# --- a result set replaced whole ---------------------------------------------------------------

NAMES = ["snapshot.png", "force.csv", "result.json"]


def _write_set(folder, tag, fail_at=None):
    for name in NAMES:
        if name == fail_at:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(folder / name))
        (folder / name).write_text(f"{tag} {name}")


def test_a_complete_new_set_replaces_the_earlier_one(tmp_path):
    _write_set(tmp_path, "old")
    (tmp_path / "mine.txt").write_text("the user's")
    with outputs.replaced_set(tmp_path, NAMES):
        _write_set(tmp_path, "new")
    assert sorted(os.listdir(tmp_path)) == sorted(NAMES + ["mine.txt"])
    assert all((tmp_path / n).read_text() == f"new {n}" for n in NAMES)


@pytest.mark.parametrize("fail_at", NAMES)
def test_a_failed_write_leaves_the_earlier_set_whole(tmp_path, fail_at):
    _write_set(tmp_path, "old")
    with pytest.raises(OSError):
        with outputs.replaced_set(tmp_path, NAMES):
            _write_set(tmp_path, "new", fail_at=fail_at)
    assert sorted(os.listdir(tmp_path)) == sorted(NAMES)
    assert all((tmp_path / n).read_text() == f"old {n}" for n in NAMES)


def test_a_failed_first_run_leaves_no_partial_set(tmp_path):
    with pytest.raises(OSError):
        with outputs.replaced_set(tmp_path, NAMES):
            _write_set(tmp_path, "new", fail_at="result.json")
    assert os.listdir(tmp_path) == []


def test_a_run_killed_mid_replacement_is_undone_by_the_next_run(tmp_path):
    _write_set(tmp_path, "old")
    script = textwrap.dedent(f"""
        import os
        from pathlib import Path
        from jaxseep.cli._outputs import FolderLock, replaced_set
        folder = Path({str(tmp_path)!r})
        FolderLock(folder).acquire()
        with replaced_set(folder, {NAMES!r}):
            (folder / "snapshot.png").write_text("new half")
            os._exit(9)  # killed outright: no cleanup
        """)
    assert subprocess.run([sys.executable, "-c", script], cwd=ROOT).returncode == 9
    assert not (tmp_path / "result.json").exists()  # an incomplete run, as it reads
    with outputs.FolderLock(tmp_path):  # the next run takes the dead run's lock over
        pass
    assert sorted(os.listdir(tmp_path)) == sorted(NAMES)
    assert all((tmp_path / n).read_text() == f"old {n}" for n in NAMES)


def test_write_errors_are_one_line_naming_the_file_and_the_errno_meaning():
    err = OSError(errno.ENOSPC, "No space left on device", "/out/cell_force.png")
    text = _one_line(outputs.write_error(err, "--out"))
    assert text.startswith("--out: could not write /out/cell_force.png: No space left on device")


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MB tmpfs (root and a kernel that allows it); skipped with the reason otherwise."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


def test_a_full_disk_keeps_the_earlier_set_and_is_one_line(small_disk):
    out = small_disk / "out"
    out.mkdir()
    from jaxseep.dem.io import write_atomic

    for name in NAMES:
        write_atomic(out / name, f"old {name}")
    with pytest.raises(OSError) as info:
        with outputs.replaced_set(out, NAMES):
            write_atomic(out / "snapshot.png", b"\0" * 1500_000)
            write_atomic(out / "force.csv", b"\0" * 1500_000)  # no room left for it
            write_atomic(out / "result.json", "new")
    assert info.value.errno == errno.ENOSPC
    assert sorted(n for n in os.listdir(out) if not n.startswith(".")) == sorted(NAMES)
    assert all((out / n).read_text() == f"old {n}" for n in NAMES)
    assert "No space left on device" in _one_line(outputs.write_error(info.value, "--out"))


# --- SIGTERM and SIGINT ------------------------------------------------------------------------

WATCHED = textwrap.dedent("""
    import signal, sys, time
    # Ctrl-C as from a terminal: a background job inherits it ignored (and the watchdog leaves
    # an ignored signal ignored), a thread's blocked mask is inherited too
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    from jaxseep.cli._common import interrupt_watchdog
    from jaxseep.cli._outputs import lock_folder, locks_held
    with interrupt_watchdog(), locks_held():
        lock_folder(sys.argv[1])
        print("ready", flush=True)
        while True:
            time.sleep(0.01)
""")


@pytest.mark.parametrize("signum, code, line", [
    (signal.SIGTERM, 143, "jaxseep: terminated (SIGTERM)"),
    (signal.SIGINT, 130, "jaxseep: interrupted")])
def test_sigterm_and_sigint_end_the_command_with_one_line_and_release_the_lock(
        tmp_path, signum, code, line):
    proc = subprocess.Popen([sys.executable, "-c", WATCHED, str(tmp_path)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == code
    assert err.strip().splitlines() == [line]
    assert not (tmp_path / outputs.LOCK_NAME).exists()


def test_figures_on_a_full_disk_is_one_line_and_keeps_the_earlier_figures(small_disk,
                                                                          monkeypatch, capsys):
    """The renderer replaced by one that writes a figure too large for the disk: the CLI's
    handling is what is checked (one line naming the file and errno's meaning, exit 2, the
    earlier figures byte for byte)."""
    import jaxseep.plots
    from jaxseep.cli import main

    out = small_disk / "figs"
    out.mkdir()
    for n in (3, 4):
        (out / f"fig{n}.png").write_bytes(b"old figure %d" % n)

    def too_large(out_dir, only=None, **kw):
        written = []
        for n in only:
            path = os.path.join(out_dir, f"fig{n}.png")
            with open(path, "wb") as fh:
                fh.write(b"\0" * (3 << 20))  # 3 MB on a 2 MB disk
            written.append((n, path, 0.0))
        return written

    monkeypatch.setattr(jaxseep.plots, "save_figures", too_large)
    code = main(["figures", "--out", str(out), "--only", "3,4"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    # a failed write() names no file: the folder is named
    assert err[0].endswith(f"--out: could not write {out}: No space left on device (the "
                           "figures of an earlier run there are kept as they were)"), err
    assert {n: (out / n).read_bytes() for n in os.listdir(out) if not n.startswith(".")} == {
        "fig3.png": b"old figure 3", "fig4.png": b"old figure 4"}
