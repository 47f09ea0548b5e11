"""Outputs that survive a full disk, a signal and a second process: what every writer shares.

* :func:`check_output_folder` proves that an ``--out`` folder can be written before any work.
* A stop request: the command line's signal handler calls :func:`request_stop`; from then on
  the writers refuse to make an output look complete (:func:`raise_if_stopped`, which also
  catches a KeyboardInterrupt that Python lost), and an exit that cannot wait removes what is
  :data:`unfinished` (:func:`remove_unfinished`); what a stopped command says about how to
  continue is registered in advance (:func:`note_when_stopped`), so that such an exit says it too.
* A second process: :class:`OutputLock` gives one process at a time the outputs it writes
  (a sweep's file, a report, a folder of figures or exported files), whatever the timing.
* Atomic files: :func:`atomic_write` (and :func:`write_text`) write under a temporary name
  (:func:`partial_path` is the one a reader recognises as unfinished) and rename into place.
* HDF5 after a failed write: :func:`close_hdf5` and :func:`discard_hdf5` close a file without
  the error flood or the crash that h5py gives when a full disk broke HDF5's cache.

Only the standard library is imported, so that the command line can load this at start-up.
"""

from __future__ import annotations

import errno
import json
import os
import re
import secrets
import shutil
import socket
import sys
import time
import warnings
from contextlib import contextmanager, suppress
from datetime import UTC, datetime
from pathlib import Path


class OutputError(Exception):
    """An output folder that cannot be used (a file, not writable, read-only); the message is for the user."""


class OutputBusy(OutputError):
    """Another process is writing the outputs (:class:`OutputLock`); the message names it."""


class StorageError(Exception):
    """A result could not be written (a full disk, an I/O error); the message is for the user."""


#: Files and run directories this process is writing and has not completed.
unfinished: set[Path] = set()
#: The signal that asked this process to stop, 0 while none did.
_stop_signal = 0
#: h5py files (and their holders) that HDF5 could not close after failed writes: freeing them would crash.
_unclosable: list = []
#: Gives the line a stopped command prints before it exits (or None for none); see :func:`note_when_stopped`.
_stop_note: list = []


def request_stop(signum: int) -> None:
    """Record that a signal asked this process to stop: from now on nothing is renamed into place.

    Parameters
    ----------
    signum : int
        The signal's number (SIGINT, SIGTERM); the first one is kept.
    """
    global _stop_signal
    _stop_signal = _stop_signal or signum


def raise_if_stopped() -> None:
    """Raise KeyboardInterrupt if a stop was requested: the writers' check before each step that completes an output.

    Python loses a signal handler's KeyboardInterrupt raised inside a destructor or a weak-reference callback.
    """
    if _stop_signal:
        raise KeyboardInterrupt


def note_when_stopped(note) -> None:
    """Register ``note()``, the line to print if a stop signal ends this command (None: nothing to say).

    It is called when the command is stopped, possibly from another thread, so it must be quick
    and must not take locks (a sweep's: whether its partial file exists, and the command that
    continues it).

    Parameters
    ----------
    note : callable or None
        Called without arguments, it returns the line to print (or None).
    """
    _stop_note[:] = [note]


def stop_note() -> str | None:
    """The registered line for a stopped command, if any (:func:`note_when_stopped`)."""
    return _stop_note[0]() if _stop_note else None


def remove_unfinished() -> None:
    """Remove every unfinished file and run directory (for an exit that cannot wait for the writers)."""
    for path in list(unfinished):
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)


def storage_reason(exc: OSError) -> str:
    """One line for a failed write: the system's words for its errno (HDF5's own messages run over lines).

    Parameters
    ----------
    exc : OSError
        The failed write's error.

    Returns
    -------
    str
        ``os.strerror`` of its errno, else the first line of its message, else its type's name.
    """
    return os.strerror(exc.errno) if exc.errno else (str(exc).splitlines() or [type(exc).__name__])[0]


def rename_into_place(tmp: Path, path: Path, replace: bool) -> None:
    """Rename ``tmp`` to ``path``; without ``replace`` not over an existing ``path`` (FileExistsError instead).

    Without ``replace`` the rename is one step (a hard link) where the file system has them.

    Parameters
    ----------
    tmp : pathlib.Path
        The complete file, under its temporary name.
    path : pathlib.Path
        Its final name.
    replace : bool
        Replace an existing ``path``.

    Raises
    ------
    FileExistsError
        Without ``replace``, when ``path`` exists.
    """
    if replace:
        os.replace(tmp, path)
        return
    try:
        os.link(tmp, path)  # creating a name fails if it exists: no second writer can slip in between
    except FileExistsError:
        raise FileExistsError(errno.EEXIST, "exists", str(path)) from None
    except OSError:  # a file system without hard links: check, then rename
        if path.exists():
            raise FileExistsError(errno.EEXIST, "exists", str(path)) from None
        os.replace(tmp, path)
        return
    tmp.unlink()


def check_output_folder(folder, option: str = "--out") -> Path:
    """Create ``folder`` if needed and write a probe file in it: an unusable output folder is found before any work.

    ``option`` names the folder in the message (the command-line option it came from).

    Parameters
    ----------
    folder : str or pathlib.Path
        The output folder.
    option : str, optional
        The command-line option it came from, for the message.

    Returns
    -------
    pathlib.Path
        The folder, created.

    Raises
    ------
    OutputError
        ``folder`` (or a parent) is a file, or it cannot be created or written (permissions,
        a read-only or full file system).
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        where = "is" if folder.exists() else "has a parent that is"
        raise OutputError(f"{option} {folder}: {where} a file, not a folder") from None
    except OSError as exc:
        raise OutputError(f"{option} {folder}: cannot create it ({storage_reason(exc)})") from None
    probe = folder / f".mlflc-probe-{os.getpid()}"
    try:
        with open(probe, "xb") as f:
            f.write(b"mlflc")
    except OSError as exc:
        raise OutputError(f"{option} {folder}: cannot write there ({storage_reason(exc)})") from None
    finally:
        with suppress(OSError):
            probe.unlink()
    return folder


def close_hdf5(file, *holders) -> None:
    """Close an h5py file now; if HDF5 cannot write what it holds, discard it (:func:`discard_hdf5`) and raise OSError.

    ``holders`` are objects that hold the file's datasets (see :func:`discard_hdf5`).

    Parameters
    ----------
    file : h5py.File
        The file to close.
    *holders
        Objects holding the file's datasets, kept alive with it if it cannot be closed.

    Raises
    ------
    OSError
        If HDF5 could not write what the file held (with the errno h5py reported, or EIO).
    """
    try:
        file.flush()
        file.close()
    except (OSError, RuntimeError) as exc:
        discard_hdf5(file, *holders)
        if isinstance(exc, OSError):
            raise
        found = re.search(r"errno = (\d+)", str(exc))  # h5py reports some failed writes as RuntimeError
        raise OSError(int(found.group(1)) if found else errno.EIO, str(exc)) from None


def discard_hdf5(file, *holders) -> None:
    """Close an h5py file that is to be deleted or given up, after failed writes, without output or crash.

    HDF5's remaining writes go to an in-memory file (its descriptor is replaced), where they
    cannot fail. If HDF5 is past closing anyway (a failed metadata flush breaks its cache),
    the file and ``holders`` are kept until the process ends: h5py would print an error for
    every object it frees, or crash.

    Parameters
    ----------
    file : h5py.File
        The file to give up (closing an already closed one does nothing).
    *holders
        Objects holding the file's datasets, kept with it if it cannot be closed.
    """
    if not file.id.valid:
        return
    with suppress(OSError, ValueError, AttributeError):  # memfd is Linux's; only the default driver has a descriptor
        handle = file.id.get_vfd_handle()
        sink = os.memfd_create("mlflc-discarded")
        os.dup2(sink, handle)
        os.close(sink)
    try:
        file.close()
    except (OSError, RuntimeError):
        _unclosable.append((file, holders))


#: How long a writer waits for the workers of a dead client to release its outputs' lock, s.
ORPHAN_WAIT = 3.0
#: How long a writer that waits for another's lock waits before it says so (a warning), s: a
#: wait the user would not notice (another export finishing its files) needs no word.
WAIT_NOTICE_AFTER = 2.0


class OutputLock:
    """Exclusive ownership of a writer's outputs: a lock file, locked while this process works on them.

    The claim is an ``flock`` on the lock file (default ``<final>.lock``), which the kernel
    releases when its process ends however it ends (even SIGKILL), so a second writer of the
    same outputs is refused (:class:`OutputBusy`), or with ``wait`` waits for the first to end,
    whatever the timing; a lock file left by a process that died is stale by definition: it is
    taken over (:attr:`previous` says whose it was). The file says who holds it (pid, host,
    start time, command) for the refusal's message. Forked workers share the lock, so a writer
    counts as running until its last worker is gone.

    Parameters
    ----------
    final : Path
        What is written: a file, or a folder of files.
    writer : str
        What the writer is called in messages ("sweep", "plot", ...).
    wait : bool
        Wait for another process's lock instead of refusing.
    lock : Path, optional
        The lock file, when ``<final>.lock`` is not where it belongs (inside a folder ``final``).
    """

    def __init__(self, final, writer: str, wait: bool = False, lock=None):
        self.final = Path(final)
        self.path = self.final.with_name(self.final.name + ".lock") if lock is None else Path(lock)
        self.writer = writer
        self.wait = wait
        #: The owner record of a stale lock this process took over, else None.
        self.previous: dict | None = None
        self._fd: int | None = None

    def __enter__(self) -> OutputLock:
        import fcntl

        deadline = time.monotonic() + ORPHAN_WAIT
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise OutputError(f"{self.path}: cannot create it ({storage_reason(exc)}); use another --out") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                owner = _owner(os.pread(fd, 4096, 0))
                if self.wait:
                    self._wait_for(fd, owner)
                    continue
                os.close(fd)
                if orphaned(owner) and time.monotonic() < deadline:
                    time.sleep(0.05)  # its client died; its workers end within a moment and release the lock
                    continue
                gone = " (its client is gone, its workers still run)" if orphaned(owner) else ""
                raise OutputBusy(
                    f"{self.final}: another {self.writer} is writing it ({_owner_text(owner)}{gone}); "
                    "wait for it to end, or use another --out"
                ) from None
            except OSError as exc:
                os.close(fd)
                raise OutputError(f"{self.path}: cannot lock it ({storage_reason(exc)}); use another --out") from None
            try:
                current = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                current = False
            if current:
                break
            os.close(fd)  # its owner removed it between our open and our lock: claim the new one
        self._fd = fd
        try:
            previous = os.pread(fd, 4096, 0)
            record = {
                "pid": os.getpid(),
                "host": socket.gethostname(),
                "started_utc": datetime.now(UTC).isoformat(),
                "argv": sys.argv,
            }
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(record).encode(), 0)
        except OSError as exc:
            self.__exit__()
            raise OutputError(f"{self.path}: cannot write it ({storage_reason(exc)}); use another --out") from None
        self.previous = _owner(previous)
        return self

    def _wait_for(self, fd: int, owner: dict | None) -> None:
        """Wait until the lock's owner ends, then let go of ``fd``; past :data:`WAIT_NOTICE_AFTER`,
        say whom this process waits for (a warning).

        The lock is then taken again from the start: its owner removes the file it held.
        """
        import fcntl

        deadline = time.monotonic() + WAIT_NOTICE_AFTER
        try:
            while time.monotonic() < deadline:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    return
                except BlockingIOError:
                    time.sleep(0.02)
            warnings.warn(
                f"{self.final}: another {self.writer} is writing it ({_owner_text(owner)}); waiting for it to end",
                stacklevel=3,
            )
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot lock it ({storage_reason(exc)}); use another --out") from None
        finally:
            os.close(fd)  # a stop signal while waiting ends the wait too

    def __exit__(self, *exc_info) -> None:
        if self._fd is None:
            return
        try:
            if os.path.samestat(os.fstat(self._fd), os.stat(self.path)):
                os.unlink(self.path)  # before unlocking: a process waiting on this file sees it is gone
        except FileNotFoundError:
            pass
        os.close(self._fd)
        self._fd = None

    def took_over(self) -> str | None:
        """A note on the stale lock this process took over, if it did."""
        if self.previous is None:
            return None
        return (
            f"took over the lock {self.path} of a {self.writer} that is no longer running "
            f"({_owner_text(self.previous)})"
        )


def orphaned(owner: dict | None) -> bool:
    """Whether a recorded owner (a lock's, a tune trial's) was a process of this host that no longer runs.

    Parameters
    ----------
    owner : dict or None
        ``{"host": ..., "pid": ...}``.
    """
    if owner is None or owner.get("host") != socket.gethostname() or not isinstance(owner.get("pid"), int):
        return False
    try:
        os.kill(owner["pid"], 0)
    except ProcessLookupError:
        return True
    except PermissionError:  # alive, another user's
        return False
    return False


def _owner(data: bytes) -> dict | None:
    try:
        owner = json.loads(data) if data else None
    except ValueError:
        return None
    return owner if isinstance(owner, dict) else None


def _owner_text(data) -> str:
    owner = _owner(data) if isinstance(data, bytes) else data
    if owner is None:
        return "a process that is starting up"
    return f"pid {owner.get('pid')} on {owner.get('host')}, since {owner.get('started_utc')}"


# ----------------------------------------------------------------------------- atomic writes

#: Suffix of a file being written; readers recognise it as "not finished".
PARTIAL_SUFFIX = ".partial"


def partial_path(path: Path) -> Path:
    """Where ``path`` is written before it is complete: ``<name>.partial`` beside it.

    Parameters
    ----------
    path : pathlib.Path
        The final file.

    Returns
    -------
    pathlib.Path
        The same folder and name plus ``.partial``.
    """
    return path.with_name(path.name + PARTIAL_SUFFIX)


def file_kind(path) -> str | None:
    """The root attribute ``kind`` of an HDF5 file (``mlflc-sweep``, ``mlflc-stability``), or None
    when ``path`` is not a readable HDF5 file or has none.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    str or None
        The ``kind`` attribute of its root group.
    """
    import h5py

    path = Path(path)
    if not path.is_file():
        return None
    try:
        with h5py.File(path, "r") as f:
            kind = f.attrs.get("kind")
    except OSError:
        return None
    return kind.decode() if isinstance(kind, bytes) else kind


@contextmanager
def atomic_write(path, tmp=None, replace: bool = True):
    """Write a file under ``tmp`` (default: a name no other writer uses), renamed to ``path`` when the block succeeds.

    Yields the temporary path. If the block raises (an error, a full disk, Ctrl-C), or a stop
    was requested meanwhile, the temporary file is removed and ``path`` is untouched. With
    ``replace`` false an existing ``path`` is never replaced, whatever another process does
    meanwhile: FileExistsError is raised instead.

    Parameters
    ----------
    path : str or pathlib.Path
        The file to write.
    tmp : str or pathlib.Path, optional
        The temporary name to write under (default: ``<name>.<pid>-<random>.partial`` beside
        ``path``).
    replace : bool, optional
        Replace an existing ``path`` (default); if false, raise FileExistsError instead.
    """
    path = Path(path)
    own = f"{path.name}.{os.getpid()}-{secrets.token_hex(4)}{PARTIAL_SUFFIX}"  # <name>.<pid>-<random>.partial
    tmp = path.with_name(own) if tmp is None else Path(tmp)
    unfinished.add(tmp)
    try:
        yield tmp
        raise_if_stopped()
        rename_into_place(tmp, path, replace)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        unfinished.discard(tmp)


def write_text(path, text: str) -> Path:
    """Write a text file atomically (UTF-8).

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    text : str
        Its content.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    with atomic_write(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return Path(path)


def utc_now() -> datetime:
    """The current time, in UTC (what every stored timestamp uses)."""
    return datetime.now(UTC)


def utc_stamp(moment: datetime) -> str:
    """``moment`` as a compact ISO 8601 basic stamp (``20261222T061000Z``), for file and folder names.

    Parameters
    ----------
    moment : datetime.datetime
        A time, in UTC.

    Returns
    -------
    str
        ``YYYYmmddTHHMMSSZ``.
    """
    return moment.strftime("%Y%m%dT%H%M%SZ")
