"""A sweep as N cooperating processes (``jax.distributed`` on loopback, gloo collectives): each
process runs its share of the members, the gathered table is the single-process one bit for
bit, and the per-process partial tables make a rerun skip the finished members."""

import json
import os
import socket
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# the reduced cell at 40x the paper's plate speed: two members, ε* 0.27 and 0.58
ARGV = ["sweep", "--dem", "--small", "--seed", "0", "--kmp-ratio", "0.0593,0.0762",
        "--plate-speed", "1", "--json", "--quiet"]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cli(extra, env, **kw):
    return subprocess.Popen([sys.executable, "-m", "jaxseep", *ARGV, *extra], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _finish(proc, timeout=300):
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, err[-3000:]
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from jaxseep.cell import CellConfig, load_cell

    load_cell(0, CellConfig.small())  # initialised (and cached) here if missing
    tmp = tmp_path_factory.mktemp("distributed")
    # one compilation cache for the three runs of this module (made here, removed with tmp)
    env = dict(os.environ, JAX_PLATFORMS="cpu", JAX_COMPILATION_CACHE_DIR=str(tmp / "xla"))
    for name in ("JAXSEEP_PROCESS_ID", "JAXSEEP_NUM_PROCESSES", "JAXSEEP_COORDINATOR",
                 "SLURM_PROCID", "SLURM_NTASKS", "XLA_FLAGS"):
        env.pop(name, None)
    table = tmp / "members.jsonl"
    coord = f"127.0.0.1:{_free_port()}"
    procs = [_cli(["--partial", str(table), "--process-id", str(i), "--num-processes", "2",
                   "--coordinator", coord], env) for i in range(2)]
    try:
        outs = [_finish(p) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    single = _finish(_cli(["--workers", "1"], env))
    resumed = _finish(_cli(["--partial", str(table), "--workers", "1"], env))
    return {"outs": outs, "single": json.loads(single), "resumed": json.loads(resumed),
            "table": table}


@pytest.mark.slow  # a long module: scheduled among the first (tests/conftest.py)
def test_two_processes_gather_the_single_process_table(runs):
    first, second = runs["outs"]
    assert second.strip() == ""  # process 0 reports the gathered table
    merged, single = json.loads(first), runs["single"]
    assert merged["devices"] == 2 and single["devices"] == 1
    assert merged["fixed"]["strategy"] == single["fixed"]["strategy"] == "fanout"
    assert merged["axes"] == single["axes"]
    assert merged["values"] == single["values"]  # JSON floats round-trip: bit for bit
    eps = merged["values"]["eps_star"][0]
    assert 0 < eps[0] < eps[1] < 0.7  # real ε*, growing with kmp/kmm


def test_each_process_ran_its_share_and_a_rerun_skips_them(runs):
    table = runs["table"]
    shards = {i: table.with_name(f"members.process-{i}-of-2.jsonl") for i in range(2)}
    for i, shard in shards.items():
        rows = [json.loads(line) for line in shard.read_text().splitlines()]
        members = [r for r in rows if "key" in r]
        assert len(members) == 1  # member i mod 2 == process id
        assert json.loads(members[0]["key"])["kmp_ratio"] == (0.0593, 0.0762)[i]
    assert not table.exists()  # a single-process rerun found every member in the shards
    assert runs["resumed"]["values"] == runs["single"]["values"]


# --- the fan-out machinery itself, on a function that costs nothing


def test_workers_return_the_serial_results_in_member_order():
    import math

    from jaxseep.distribute import run_members

    members = [float(x) for x in (9, 2, 7, 3, 5)]
    # groups of one parity go to one worker while it has any: order still the members'
    got = run_members(math.sqrt, members, workers=2, group=lambda m: int(m) % 2)
    assert got == [math.sqrt(m) for m in members]  # bit for bit, in order


def test_a_pool_started_without_waiting_answers_members_sent_while_it_starts():
    import math

    from jaxseep.distribute import Workers

    with Workers(2, compilation_cache=False) as pool:
        get = pool._get
        pool._get = lambda *a, **k: pytest.fail("start(wait=False) waited for an answer")
        pool.start(wait=False)
        pool._get = get
        assert len(pool._procs) == 2 and all(p.is_alive() for p in pool._procs)
        got = pool.map(math.sqrt, [4.0, 9.0, 2.0])  # sent before any worker answered
        again = pool.map(math.sqrt, [16.0])  # the ready answers are not taken for results
    assert got == [2.0, 3.0, math.sqrt(2.0)] and again == [4.0]


def test_a_failing_member_raises_naming_it():
    import math

    from jaxseep.distribute import MemberError, run_members

    with pytest.raises(MemberError, match="member 1") as info:
        run_members(math.sqrt, [4.0, -1.0], workers=2)
    assert isinstance(info.value.__cause__, ValueError)  # math domain error, from the worker


def test_workers_end_when_their_parent_is_killed(tmp_path):
    import signal
    import time

    pids = tmp_path / "pids"
    script = f"""
import os, time
from jaxseep.distribute import run_members
open({str(pids)!r}, "w").write("")
run_members(time.sleep, [30.0] * 4, workers=2)
"""
    parent = subprocess.Popen([sys.executable, "-c", script])
    try:
        deadline = time.monotonic() + 120
        workers = []
        while time.monotonic() < deadline and len(workers) < 2:
            time.sleep(0.5)
            out = subprocess.run(["pgrep", "-P", str(parent.pid)], capture_output=True,
                                 text=True).stdout.split()
            workers = [int(w) for w in out if _is_worker(int(w))]
        assert len(workers) == 2, "the pool did not start"
        time.sleep(2.0)  # the workers are inside their first 30 s member
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.2)
        assert not any(_alive(w) for w in workers), "a worker outlived its parent"
    finally:
        if parent.poll() is None:
            parent.kill()


def _is_worker(pid: int) -> bool:
    try:
        return b"spawn_main" in open(f"/proc/{pid}/cmdline", "rb").read()
    except OSError:
        return False


def _alive(pid: int) -> bool:
    try:
        state = open(f"/proc/{pid}/stat").read().split()[2]
    except OSError:
        return False
    return state != "Z"


def test_the_partial_table_skips_finished_members_and_a_cut_line(tmp_path):
    from jaxseep.distribute import read_table, run_members

    calls = []

    def neg(x):
        calls.append(x)
        return -x

    table = tmp_path / "t.jsonl"
    assert run_members(neg, [1, 2, 3], workers=1, table=table) == [-1, -2, -3]
    text = table.read_text()
    table.write_text(text[:-9])  # the last append cut short, as by a killed process
    calls.clear()
    assert run_members(neg, [1, 2, 3, 4], workers=1, table=table) == [-1, -2, -3, -4]
    assert calls == [3, 4]  # member 3's line was cut: it runs again, 1 and 2 do not
    assert read_table(table) == {"1": -1, "2": -2, "3": -3, "4": -4}
    with pytest.raises(ValueError, match="table"):
        run_members(abs, [1], workers=1, table=table)  # another function's table


@pytest.mark.parametrize("argv, option", [
    (["--process-id", "2", "--num-processes", "2", "--coordinator", "127.0.0.1:1"],
     "--process-id"),
    (["--process-id", "0", "--num-processes", "2"], "--coordinator"),
    (["--process-id", "0", "--num-processes", "2", "--coordinator", "host"], "--coordinator"),
    (["--workers", "0"], "--workers"),
    (["--strategy", "vmap", "--workers", "2"], "--workers"),
    (["--partial", "/no/such/folder/t.jsonl"], "--partial"),
])
def test_bad_distribution_options_exit_2_naming_the_option(argv, option, monkeypatch, capsys):
    import jaxseep.sweep
    from jaxseep.cli import main

    monkeypatch.setattr(jaxseep.sweep, "sweep_cell", lambda *a, **k: pytest.fail("the sweep ran"))
    for name in ("JAXSEEP_PROCESS_ID", "JAXSEEP_NUM_PROCESSES", "JAXSEEP_COORDINATOR"):
        monkeypatch.delenv(name, raising=False)
    try:
        rc = main(["sweep", "--dem", "--seed", "0", *argv])
    except SystemExit as exc:
        rc = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and option in err[-1], err
    assert "Traceback" not in "\n".join(err)


# --- nothing silent, nothing lost: a killed parent or worker, a corrupted partial table


def _children(pid: int) -> list:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(w) for w in out.split() if _is_worker(int(w))]


def _wait_gone(pids, seconds=15.0) -> list:
    import time

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and any(_alive(w) for w in pids):
        time.sleep(0.1)
    return [w for w in pids if _alive(w)]


def test_a_worker_stopped_while_starting_ends_once_its_parent_is_killed(tmp_path):
    """The window of the orphans: the parent is killed while a worker is still starting (here
    held there with SIGSTOP), so that when it goes on its parent already reads as pid 1. The
    worker knows its parent's pid from the parent and ends."""
    import signal
    import time

    script = ("from jaxseep.distribute import Workers\n"
              "Workers(2, compilation_cache=False).start()\n")
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    held = []
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(held) < 2:
            held = _children(parent.pid)
            time.sleep(0.02)
        assert len(held) == 2, "the workers did not appear"
        for w in held:
            os.kill(w, signal.SIGSTOP)
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        for w in held:
            os.kill(w, signal.SIGCONT)
        assert _wait_gone(held) == [], "a worker outlived its parent"
    finally:
        for w in held:
            if _alive(w):
                os.kill(w, signal.SIGKILL)


def _sleep_then(x):
    import time

    time.sleep(x)
    return x


def test_a_worker_killed_by_a_signal_is_reported_with_its_member_and_the_signal():
    import signal
    import threading
    import time

    from jaxseep.distribute import WorkerLost, Workers

    with Workers(2, compilation_cache=False) as pool:
        pool.start()
        victim = pool._procs[1].pid

        def kill_soon():
            time.sleep(1.0)
            os.kill(victim, signal.SIGKILL)

        threading.Thread(target=kill_soon, daemon=True).start()
        with pytest.raises(WorkerLost) as info:
            pool.map(_sleep_then, [0.01, 30.0])
    err = info.value
    assert err.signal == "SIGKILL" and err.index == 1 and err.member == 30.0
    assert "killed by SIGKILL running member 1 (30.0)" in str(err)
    assert "__main__" not in str(err)  # not the advice for a script without the guard


GOOD_ROWS = ['{"format": "jaxseep.distribute/1", "function": "builtins:abs"}',
             '{"key": "1", "index": 0, "result": {"eps": 0.25, "seeped": true}, "seconds": 1.0}',
             '{"key": "2", "index": 1, "result": {"eps": 0.5, "seeped": false}, "seconds": 1.0}']


@pytest.mark.parametrize("bad, expected", [
    (b"5", "is not a row"),
    (b"null", "is not a row"),
    (b"true", "is not a row"),
    (b"[1, 2]", "is not a row"),
    (b'{"key": "3", "result": {}}', "none of the fields of the table's other results"),
    (b'{"key": "3", "result": "abc"}', "is a string; the table's 2 others are objects"),
    (b'{"key": "3", "result": 5}', "is a number; the table's 2 others are objects"),
    (b'{"key": "3", "result": {"eps": "abc", "seeped": true}}', "'eps' is a string; 2 other"),
    (b'{"key": 3, "result": {"eps": 0.1, "seeped": true}}', 'a string "key"'),
    (b'{"key": "3"}', 'a string "key" and a "result"'),
    (b'{"key": "3", "index": -1, "result": {"eps": 0.1, "seeped": true}}', '"index"'),
    (b"\x89PNG\r\n\x1a\x00\xff\xfe garbage", "not text"),
    (b"{not json at all", "not JSON"),
    (b'{"format": "jaxseep.distribute/1", "function": "builtins:abs"}', "a header inside"),
])
@pytest.mark.parametrize("where", ["middle", "end"])
def test_every_malformed_line_is_refused_naming_the_file_and_line(tmp_path, bad, expected,
                                                                  where):
    from jaxseep.distribute import read_table

    table = tmp_path / "t.jsonl"
    lines = [r.encode() for r in GOOD_ROWS]
    lines.insert(2 if where == "middle" else 3, bad)
    table.write_bytes(b"\n".join(lines) + b"\n")
    before = table.read_bytes()
    line = 3 if where == "middle" else 4
    with pytest.raises(ValueError, match=f"^table: {table}:{line}: .*{expected}"):
        read_table(table)
    assert table.read_bytes() == before  # nothing of the table lost


def test_a_cut_short_last_line_is_still_skipped_but_binary_at_the_end_is_not(tmp_path):
    from jaxseep.distribute import read_table

    table = tmp_path / "t.jsonl"
    text = "\n".join(GOOD_ROWS) + "\n"
    table.write_text(text + '{"key": "3", "index": 2, "res')  # a killed writer
    assert read_table(table) == {"1": {"eps": 0.25, "seeped": True},
                                 "2": {"eps": 0.5, "seeped": False}}
    table.write_bytes(text.encode() + b"\xff\xfe\x00")
    with pytest.raises(ValueError, match=f"^table: {table}:4: not text"):
        read_table(table)


def test_a_check_of_the_results_names_the_line_it_refuses(tmp_path):
    from jaxseep.distribute import read_table

    table = tmp_path / "t.jsonl"
    table.write_text("\n".join(GOOD_ROWS[:2]) + "\n")  # one row: no majority to compare with

    def check(result):
        if not 0 < result["eps"] < 0.3:
            raise ValueError(f"eps must lie in (0, 0.3), got {result['eps']}")

    assert read_table(table, check=check) == {"1": {"eps": 0.25, "seeped": True}}
    table.write_text(GOOD_ROWS[0] + "\n" + GOOD_ROWS[2] + "\n")
    with pytest.raises(ValueError, match=f"^table: {table}:2: .*eps must lie in"):
        read_table(table, check=check)
    table.write_text(GOOD_ROWS[0] + '\n{"key": "1", "result": {}}\n')
    with pytest.raises(ValueError, match=f"^table: {table}:2: .*'eps'"):
        read_table(table, check=check)  # a KeyError of the check, named


def test_a_folder_given_as_the_table_is_refused(tmp_path):
    from jaxseep.distribute import read_table

    folder = tmp_path / "t.jsonl"
    folder.mkdir()
    with pytest.raises(ValueError, match="is a folder"):
        read_table(folder)


def _dies_on_three(x):
    """Doubles ``x``; kills its own worker process for ``x == 3`` while JAXSEEP_TEST_DIE=1."""
    import signal

    if x == 3 and os.environ.get("JAXSEEP_TEST_DIE") == "1":
        os.kill(os.getpid(), signal.SIGKILL)
    return 2 * x


def test_a_killed_worker_loses_nothing_of_the_table_and_a_rerun_runs_only_its_member(
        tmp_path, monkeypatch):
    from jaxseep.distribute import WorkerLost, read_table, run_members

    table = tmp_path / "t.jsonl"
    monkeypatch.setenv("JAXSEEP_TEST_DIE", "1")
    with pytest.raises(WorkerLost, match=r"killed by SIGKILL running member 2 \(3\)"):
        run_members(_dies_on_three, [1, 2, 3], workers=2, table=table)  # 3 goes out last
    assert read_table(table) == {"1": 2, "2": 4}  # the finished members, kept
    monkeypatch.delenv("JAXSEEP_TEST_DIE")
    before = table.read_text()
    assert run_members(_dies_on_three, [1, 2, 3], workers=1, table=table) == [2, 4, 6]
    assert table.read_text().startswith(before)
    assert table.read_text().count('"key"') == 3  # member 3 alone ran again


def test_a_row_of_an_older_version_without_a_newer_field_is_read(tmp_path):
    from jaxseep.distribute import read_table

    table = tmp_path / "t.jsonl"
    older = '{"key": "0", "result": {"eps": 0.1}}'
    table.write_text("\n".join([GOOD_ROWS[0], older, *GOOD_ROWS[1:]]) + "\n")
    assert read_table(table)["0"] == {"eps": 0.1}  # its consumer reads the new field as missing


def test_run_members_refuses_a_table_row_its_check_rejects_before_any_work(tmp_path):
    from jaxseep.distribute import run_members

    table = tmp_path / "t.jsonl"
    assert run_members(abs, [-1, -2], workers=1, table=table) == [1, 2]
    with open(table, "a") as fh:
        fh.write('{"key": "-3", "result": -3}\n')  # abs never returns that

    def check(result):
        if result < 0:
            raise ValueError(f"a negative absolute value {result}")

    with pytest.raises(ValueError, match=f"^table: {table}:4: .*negative absolute value -3"):
        run_members(abs, [-1, -2, -3, -4], workers=1, table=table, check=check)
