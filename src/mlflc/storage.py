"""Outputs that survive a full disk: what every writer shares.

* :func:`check_output_folder` proves that an ``--out`` folder can be written before any work.
* HDF5 after a failed write: :func:`close_hdf5` and :func:`discard_hdf5` close a file without
  the error flood or the crash that h5py gives when a full disk broke HDF5's cache.

Only the standard library is imported, so that the command line can load this at start-up.
"""

from __future__ import annotations

import errno
import os
import re
from contextlib import suppress
from pathlib import Path


class OutputError(Exception):
    """An output folder that cannot be used (a file, not writable, read-only); the message is for the user."""


class StorageError(Exception):
    """A result could not be written (a full disk, an I/O error); the message is for the user."""


#: h5py files (and their holders) that HDF5 could not close after failed writes: freeing them would crash.
_unclosable: list = []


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
