"""rnnctl.atomic: files and folders appear whole or not at all; stale entries of dead writers
are cleaned; a Ctrl-C during a swap is held; output names are safe path components."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

import rnnctl.atomic as atomic
from rnnctl.atomic import atomic_file, atomic_path, atomic_write, check_writable_folder, clean_stale, slug
from rnnctl.exceptions import OutputError
from rnnctl.sim.run_folder import is_run_folder


def side_entries(folder) -> list[str]:
    """Staging and trash entries of rnnctl in ``folder``."""
    return sorted(p.name for p in folder.iterdir() if ".rnnctl-" in p.name)


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_entries_are_cleaned_and_live_ones_kept(tmp_path):
    dead = dead_pid()
    stale_tmp = tmp_path / f".D.rnnctl-tmp-{dead}-0123abcd"
    stale_tmp.mkdir()
    (stale_tmp / "trajectory.npz").write_bytes(b"partial")
    stale_file = tmp_path / f".results.csv.rnnctl-tmp-{dead}-0123abcd"
    stale_file.write_text("partial")
    old = tmp_path / f".E.rnnctl-tmp-{os.getpid()}-00000000"  # live pid, but older than the limit
    old.mkdir()
    past = time.time() - atomic.STALE_AFTER_S - 60
    os.utime(old, (past, past))
    live = tmp_path / f".F.rnnctl-tmp-{os.getpid()}-11111111"  # a run of ours, in progress
    live.mkdir()
    orphan = tmp_path / f".G.rnnctl-trash-{dead}-22222222"  # killed between the two renames
    orphan.mkdir()
    (orphan / "metrics.json").write_text('{"scenario": "s", "solver": "rnn"}')
    unrelated = tmp_path / ".D.backup"
    unrelated.mkdir()
    cleaned = clean_stale(tmp_path)
    assert sorted(p.name for p in cleaned) == sorted([stale_tmp.name, stale_file.name, old.name, orphan.name])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([".D.backup", "G", live.name])
    assert is_run_folder(tmp_path / "G")  # the previous run is back under its name


def test_trash_of_a_replaced_folder_is_removed_not_restored(tmp_path):
    dead = dead_pid()
    (tmp_path / "D").mkdir()
    (tmp_path / f".D.rnnctl-trash-{dead}-33333333").mkdir()
    clean_stale(tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["D"]


def test_atomic_file_all_or_nothing(tmp_path):
    path = tmp_path / "sub" / "results.csv"
    atomic_write(path, "a,b\n1,2\n")
    assert path.read_text() == "a,b\n1,2\n"
    with pytest.raises(ValueError, match="half"):
        with atomic_file(path, "w", newline="") as f:
            f.write("partial")
            raise ValueError("half written")
    assert path.read_text() == "a,b\n1,2\n"
    atomic_write(path, b"\x00\x01")
    assert path.read_bytes() == b"\x00\x01"
    assert side_entries(path.parent) == []
    with pytest.raises(ValueError, match="mode"):
        with atomic_file(path, "a"):
            pass


def test_check_writable_folder(tmp_path):
    assert check_writable_folder(tmp_path / "new" / "deeper").is_dir()
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="not a folder"):
        check_writable_folder(tmp_path / "file")
    with pytest.raises(OutputError, match="not a folder"):
        check_writable_folder(tmp_path / "file" / "below")
    assert side_entries(tmp_path / "new" / "deeper") == []


def test_atomic_path_for_writers_that_open_the_file(tmp_path):
    """A writer given a file name (ffmpeg, Pillow) writes beside the target under the same
    suffix; the target appears only when it is done, and a failure leaves the old file."""
    path = tmp_path / "animation.gif"
    with atomic_path(path) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".gif" and not path.exists()
        tmp.write_bytes(b"GIF89a")
    assert path.read_bytes() == b"GIF89a" and side_entries(tmp_path) == []
    with pytest.raises(RuntimeError, match="encoder"):
        with atomic_path(path) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("encoder died")
    assert path.read_bytes() == b"GIF89a" and side_entries(tmp_path) == []
    with pytest.raises(OutputError, match="wrote nothing"):
        with atomic_path(path):
            pass
    stale = tmp_path / f".x.gif.rnnctl-tmp-{dead_pid()}-0123abcd.gif"  # a dead writer's, suffixed
    stale.write_bytes(b"partial")
    assert clean_stale(tmp_path) == [stale]


def test_deferred_sigint_delivers_after_the_block():
    done = []
    with pytest.raises(KeyboardInterrupt):
        with atomic.deferred_sigint():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # a handler would run here; the deferred one only records
            done.append("finished")
    assert done == ["finished"]


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("single-obstacle", "single-obstacle"),
        ("../../etc/passwd", "etc-passwd"),
        ("/abs/path", "abs-path"),
        ("..", "scenario"),
        (".hidden", "hidden"),
        ("a b\tc\x1b[31m", "a-b-c-31m"),
        ("café/..", "caf-."),
        ("", "scenario"),
        ("-rf", "rf"),
    ],
)
def test_slug(name, expected):
    s = slug(name)
    assert s == expected
    assert s and not s.startswith((".", "-")) and "/" not in s and ".." not in s
