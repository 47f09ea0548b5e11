"""Exclusive ownership of a sweep's outputs: one process writes ``<out>/<name>.h5`` at a time.

The claim is an ``flock`` on ``<out>/<name>.h5.lock``, taken before any work and held for the
whole session. The kernel releases it when its process ends however it ends (SIGKILL
included), so a second sweep into the same outputs is refused whatever the timing, and a lock
file left by a process that died is stale by definition and taken over. The file names its
owner (pid, host, start time, command) for the refusal's message.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import time
from pathlib import Path

from ..results import utc_now
from ..storage import storage_reason
from .spec import SweepError

#: How long a sweep waits for the workers of a dead client to release its outputs' lock, s.
ORPHAN_WAIT = 3.0


class OutputLock:
    """Exclusive ownership of a sweep's outputs: ``<out>/<name>.h5.lock``, locked while this process works on them.

    The claim is an ``flock`` on the lock file, which the kernel releases when its process
    ends however it ends (even SIGKILL), so a second sweep into the same outputs is refused
    whatever the timing, and a lock file left by a process that died is stale by definition:
    it is taken over (:attr:`previous` says whose it was). The file says who holds it (pid,
    host, start time, command) for the refusal's message. Forked workers share the lock, so a
    sweep counts as running until its last worker is gone.
    """

    def __init__(self, final: Path):
        self.final = Path(final)
        self.path = self.final.with_name(self.final.name + ".lock")
        #: The owner record of a stale lock this process took over, else None.
        self.previous: dict | None = None
        self._fd: int | None = None

    def __enter__(self) -> OutputLock:
        import fcntl

        deadline = time.monotonic() + ORPHAN_WAIT
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                owner = _owner(os.pread(fd, 4096, 0))
                os.close(fd)
                if _orphaned(owner) and time.monotonic() < deadline:
                    time.sleep(0.05)  # its client died; its workers end within a moment and release the lock
                    continue
                gone = " (its client is gone, its workers still run)" if _orphaned(owner) else ""
                raise SweepError(
                    f"{self.final}: another sweep is writing it ({_owner_text(owner)}{gone}); "
                    "wait for it to end, or use another --out"
                ) from None
            except OSError as exc:
                os.close(fd)
                raise SweepError(f"{self.path}: cannot lock it ({storage_reason(exc)}); use another --out") from None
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
                "started_utc": utc_now().isoformat(),
                "argv": sys.argv,
            }
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(record).encode(), 0)
        except OSError as exc:
            self.__exit__()
            raise SweepError(f"{self.path}: cannot write it ({storage_reason(exc)}); use another --out") from None
        self.previous = _owner(previous)
        return self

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
        return f"took over the lock {self.path} of a sweep that is no longer running ({_owner_text(self.previous)})"


def _orphaned(owner: dict | None) -> bool:
    """Whether the lock's recorded owner was a process of this host that no longer runs."""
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
