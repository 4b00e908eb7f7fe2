"""Atomic outputs: a file or a folder of rnnctl appears complete, or not at all.

Every writer goes through here: run folders (``rnnctl simulate``, ``python -m rnnctl.demo``),
the demo's summary files, the benchmark's CSV and report, the sweep's Parquet chunks and
exported scenes, scenario files, the browser replay and the animations.

- A **folder** (:class:`StagedFolder`) is written into a fresh temporary folder beside its
  target, ``.NAME.rnnctl-tmp-<pid>-<token>``, and swapped in by two renames on the same
  file system: the previous folder (if any) becomes ``.NAME.rnnctl-trash-<pid>-<token>``,
  the new one takes its name, and only then is the trash removed. The previous folder is
  therefore intact until the new one is in place, and a run never mixes with an earlier
  run's files.
- A **file** (:func:`atomic_file`, :func:`atomic_write`; :func:`atomic_path` for a writer
  that wants a file name, such as ffmpeg) is written into a temporary file beside it and
  moved over it by one ``os.replace``.

Temporary and trash entries left by writers that died (their pid is no longer alive, or
they are older than :data:`STALE_AFTER_S`) are removed by the next write into the same
folder; a trash folder whose target is missing (a kill between the two renames) is renamed
back, so the previous run reappears. Two runs committing into the same folder at the same
moment: the last rename wins and the other run fails with :class:`OutputError`.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

from rnnctl.exceptions import OutputError

#: Side entries older than this are stale even if their pid is alive (pids are reused).
STALE_AFTER_S = 12 * 3600.0

_SIDE = re.compile(r"^\.(?P<name>.+)\.rnnctl-(?P<kind>tmp|trash)-(?P<pid>\d+)-[0-9a-f]{8}(\.[A-Za-z0-9]+)?$")


def _side_name(name: str, kind: str) -> str:
    return f".{name}.rnnctl-{kind}-{os.getpid()}-{secrets.token_hex(4)}"


def slug(text: str, fallback: str = "scenario") -> str:
    """``text`` as one safe path component: ``[A-Za-z0-9._-]``, no leading dot or dash.

    Other characters (``/``, spaces, control characters, non-ASCII) collapse to ``-`` and
    runs of dots to one; never empty, at most 100 characters.
    """
    s = re.sub(r"[^A-Za-z0-9._-]+", "-", text)
    s = re.sub(r"\.{2,}", ".", s).lstrip(".-")[:100]
    return s or fallback


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # someone else's live process (or an absurd pid we leave alone)
    return True


def _remove(path: Path) -> None:
    """Remove a file or a folder tree; best effort (a leftover is cleaned by a later run)."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            path.unlink()


def clean_stale(parent: str | Path, max_age_s: float = STALE_AFTER_S) -> list[Path]:
    """Remove the temporary and trash entries of dead writers in ``parent``; return them.

    An entry is stale when its pid is no longer alive, or when it is older than
    ``max_age_s`` (then its pid may belong to an unrelated process). A stale trash folder
    whose target does not exist is renamed back instead of removed.
    """
    parent = Path(parent)
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return []
    cleaned = []
    now = time.time()
    for entry in entries:
        match = _SIDE.match(entry.name)
        if match is None:
            continue
        try:
            age = now - entry.stat(follow_symlinks=False).st_mtime
        except OSError:
            continue
        pid = int(match["pid"])
        if _pid_alive(pid) and age < max_age_s:
            continue
        path = parent / entry.name
        target = parent / match["name"]
        if match["kind"] == "trash" and not os.path.lexists(target):
            with contextlib.suppress(OSError):
                os.rename(path, target)
                cleaned.append(path)
                continue
        _remove(path)
        cleaned.append(path)
    return cleaned


@contextlib.contextmanager
def deferred_sigint() -> Iterator[None]:
    """Hold a Ctrl-C (SIGINT) back until the block has finished, then deliver it.

    Keeps a rename pair or a cleanup from being cut in the middle. Outside the main
    thread, or when SIGINT is not handled by Python, it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    if not callable(previous):
        yield
        return
    caught: list[tuple] = []
    signal.signal(signal.SIGINT, lambda signum, frame: caught.append((signum, frame)))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            previous(*caught[0])


def _resolve(target: str | Path) -> Path:
    text = os.fspath(target)
    if not text:
        raise OutputError(repr(text), "expected a path, got an empty string")
    path = Path(os.path.realpath(os.path.abspath(os.path.expanduser(text))))
    if path.parent == path:
        raise OutputError(text, "is a file-system root; rnnctl will not write there")
    return path


def _make_parent(path: Path, shown: str) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise OutputError(shown, f"a part of {path.parent} is a file, not a folder") from None
    except OSError as exc:
        raise OutputError(shown, f"cannot create the folder {path.parent}: {exc.strerror}") from None


class StagedFolder:
    """A folder written beside ``target`` and swapped in whole by :meth:`commit`.

    Creating one checks ``target``, creates its parent, cleans stale entries of dead
    writers there and creates the staging folder :attr:`path` (which proves the parent is
    writable). As a context manager it commits on success and aborts on any exception::

        with StagedFolder(out, replaceable=is_run_folder) as stage:
            write_files(stage.path)

    Args:
        target: The folder to create or replace.
        replaceable: Predicate telling whether an existing, non-empty ``target`` may be
            replaced (for example "holds an rnnctl run's metrics.json"). ``None``: only a
            missing or empty folder may be replaced.
        what: What ``replaceable`` accepts, for the error message.

    Raises:
        OutputError: ``target`` is a file, a non-empty folder ``replaceable`` rejects, or
            its parent cannot be created or written.
    """

    def __init__(
        self,
        target: str | Path,
        replaceable: Callable[[Path], bool] | None = None,
        what: str = "an empty folder",
    ):
        self.shown = os.fspath(target)
        self.target = _resolve(target)
        self.replaceable, self.what = replaceable, what
        self.committed = False
        self.check_target()
        _make_parent(self.target, self.shown)
        clean_stale(self.target.parent)
        self.path = self.target.parent / _side_name(self.target.name, "tmp")
        try:
            self.path.mkdir()
        except OSError as exc:
            raise OutputError(self.shown, f"cannot write in {self.target.parent}: {exc.strerror}") from None

    def check_target(self) -> None:
        """Raise :class:`OutputError` unless ``target`` is missing, empty or replaceable."""
        t = self.target
        if not t.exists():
            return
        if not t.is_dir():
            raise OutputError(self.shown, "exists and is not a folder")
        try:
            empty = next(os.scandir(t), None) is None
        except OSError as exc:
            raise OutputError(self.shown, f"cannot read the folder: {exc.strerror}") from None
        if not empty and not (self.replaceable is not None and self.replaceable(t)):
            raise OutputError(
                self.shown, f"exists, holds files and is not {self.what}; refusing to replace it"
            )

    def commit(self) -> Path:
        """Swap the staged folder in place of ``target``; return ``target``.

        Raises:
            OutputError: ``target`` changed into something not replaceable meanwhile, or a
                rename failed; ``target`` is then as it was and the staged folder is removed.
        """
        parent, name = self.target.parent, self.target.name
        trash = None
        with deferred_sigint():  # a Ctrl-C during the swap and cleanup is delivered after both
            try:
                self.check_target()
                if os.path.lexists(self.target):
                    trash = parent / _side_name(name, "trash")
                    os.rename(self.target, trash)
                try:
                    os.rename(self.path, self.target)
                except OSError:
                    if trash is not None:
                        with contextlib.suppress(OSError):
                            os.rename(trash, self.target)
                            trash = None
                    raise
                self.committed = True
            except OSError as exc:
                self.abort()
                raise OutputError(self.shown, f"cannot move the new results into place: {exc}") from None
            except BaseException:
                self.abort()
                raise
            _fsync_folder(parent)
            if trash is not None:
                _remove(trash)
        return self.target

    def abort(self) -> None:
        """Remove the staged folder (nothing is left of this run); no-op after commit."""
        if not self.committed:
            with deferred_sigint():
                _remove(self.path)

    def __enter__(self) -> StagedFolder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()


def _fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def check_writable_folder(folder: str | Path) -> Path:
    """Create ``folder`` if missing and check that files can be written into it.

    Raises:
        OutputError: ``folder`` is a file, or cannot be created or written.
    """
    shown = os.fspath(folder)
    path = _resolve(folder)
    if path.exists() and not path.is_dir():
        raise OutputError(shown, "exists and is not a folder")
    _make_parent(path / "x", shown)
    probe = path / _side_name("probe", "tmp")
    try:
        probe.touch(exist_ok=False)
        probe.unlink()
    except OSError as exc:
        raise OutputError(shown, f"cannot write in the folder: {exc.strerror}") from None
    return path


@contextlib.contextmanager
def atomic_file(path: str | Path, mode: str = "w", **open_kwargs) -> Iterator[IO]:
    """Open a temporary file beside ``path``; on success it replaces ``path`` in one step.

    On any exception (Ctrl-C included) the temporary file is removed and ``path`` is left
    as it was. ``mode`` is ``"w"`` or ``"wb"``; ``open_kwargs`` go to :func:`open`
    (``newline=""`` for :mod:`csv`, ``encoding``).

    Raises:
        OutputError: The folder cannot be created or written, or the replace failed.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_file writes whole files: mode 'w' or 'wb', got {mode!r}")
    if "b" not in mode:
        open_kwargs.setdefault("encoding", "utf-8")
    with atomic_path(path) as tmp:
        try:
            f = open(tmp, mode.replace("w", "x"), **open_kwargs)
        except OSError as exc:
            raise OutputError(os.fspath(path), f"cannot write in {tmp.parent}: {exc.strerror}") from None
        with f:
            yield f


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary file name beside ``path`` (same suffix, so that a writer picks the format
    from it); on success the file written there replaces ``path`` in one step.

    :func:`atomic_file` opens it for you; this is for writers that open the file themselves
    (matplotlib's movie writers, ffmpeg, pyarrow). On any exception (Ctrl-C included) the
    temporary file is removed and ``path`` is left as it was.

    Raises:
        OutputError: The folder cannot be created or written, the writer wrote nothing, or
            the replace failed.
    """
    shown = os.fspath(path)
    target = _resolve(path)
    _make_parent(target, shown)
    clean_stale(target.parent)
    tmp = target.parent / (_side_name(target.name, "tmp") + target.suffix)
    try:
        yield tmp
        if not tmp.is_file():
            raise OutputError(shown, "the writer wrote nothing")
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        with deferred_sigint():
            os.replace(tmp, target)
    except OSError as exc:
        _remove(tmp)
        raise OutputError(shown, f"cannot write the file: {exc}") from None
    except BaseException:
        _remove(tmp)
        raise


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` atomically; return ``path``."""
    with atomic_file(path, "wb" if isinstance(data, bytes) else "w") as f:
        f.write(data)
    return Path(path)
