"""Outputs that survive a full disk, a signal and a second process: what every writer shares.

* :func:`check_output_folder` proves that an ``--out`` folder can be written before any work.
* A stop request: the command line's signal handler calls :func:`request_stop`; from then on
  the writers refuse to make an output look complete (:func:`raise_if_stopped`, which also
  catches a KeyboardInterrupt that Python lost), and an exit that cannot wait removes what is
  :data:`unfinished` (:func:`remove_unfinished`); what a stopped command says about how to
  continue is registered in advance (:func:`note_when_stopped`), so that such an exit says it too.
* HDF5 after a failed write: :func:`close_hdf5` and :func:`discard_hdf5` close a file without
  the error flood or the crash that h5py gives when a full disk broke HDF5's cache.

Only the standard library is imported, so that the command line can load this at start-up.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
from contextlib import suppress
from pathlib import Path


class OutputError(Exception):
    """An output folder that cannot be used (a file, not writable, read-only); the message is for the user."""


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
    """Record that a signal asked this process to stop: from now on nothing is renamed into place."""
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
    """One line for a failed write: the system's words for its errno (HDF5's own messages run over lines)."""
    return os.strerror(exc.errno) if exc.errno else (str(exc).splitlines() or [type(exc).__name__])[0]


def check_output_folder(folder, option: str = "--out") -> Path:
    """Create ``folder`` if needed and write a probe file in it: an unusable output folder is found before any work.

    ``option`` names the folder in the message (the command-line option it came from).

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
