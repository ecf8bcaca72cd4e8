"""One command at a time in a run folder: an exclusive lock on ``RUN_DIR/.lock``.

``hold(folder)`` takes ``fcntl.flock(LOCK_EX | LOCK_NB)`` on the folder's lock file
and keeps it for the rest of the process: the operating system drops it when the
process ends, however it ends (an exception, SIGKILL; on a network filesystem,
once a lost host's lease runs out), so a crashed holder leaves no stale lock; the
pid, host and command line written into the file only name the holder in the
refusal. A second process that asks for a held folder gets a UsageError (one line,
exit status 2) naming the folder and the holder, before it has compiled or written
anything. The same process may ask again (a second command run in-process, as the
tests do): it already holds it.

Several processes of one run (sweeps.distributed): process 0 alone takes the lock,
as it alone writes the run's files but the checkpoints; it tells the others the
outcome (a collective), so that every process of a refused run stops with the same
line. The lock file stays in the folder (removing it would let two processes lock
two different files of one name); its content is the last holder's.
"""

from __future__ import annotations

import fcntl
import json
import os
import shlex
import socket
import sys
import time
from pathlib import Path

from sweeps.distributed import is_main, is_multiprocess
from sweeps.errors import UsageError
from sweeps.storage.schema import RUN_LOCK

LOCK = RUN_LOCK

#: The lock files this process holds, by (device, inode): their descriptors.
_HELD: dict[tuple[int, int], int] = {}


def _command_line() -> str:
    """This process's command line, 'glider-sweep ...' for the command line's."""
    name = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "python"
    if name in ("__main__.py", "glider-sweep"):
        name = "glider-sweep"
    return shlex.join([name, *sys.argv[1:]])


def _holder(fd: int) -> str:
    """The holder as its lock file names it ('pid N on host H since T:
    COMMAND'), or 'another process' while it has not written itself yet."""
    for _ in range(20):
        try:
            who = json.loads(os.pread(fd, 4096, 0).decode())
            return (f"pid {who['pid']} on host {who['host']} since {who['since']}: "
                    f"{who['command']}")
        except (ValueError, KeyError, TypeError):
            time.sleep(0.025)
    return "another process"


def _open(folder: Path) -> int:
    """A descriptor of ``folder``'s lock file (made if missing)."""
    try:
        return os.open(folder / LOCK, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as err:
        raise UsageError(f"run folder {folder}: its lock file cannot be opened "
                         f"({err}); allowed: a folder this user may write") from err


def _take(folder: Path) -> str | None:
    """Lock ``folder`` for this process; None when done, else the holder."""
    fd = _open(folder)
    st = os.fstat(fd)
    if (st.st_dev, st.st_ino) in _HELD:
        os.close(fd)
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = _holder(fd)
        os.close(fd)
        return holder
    me = {"pid": os.getpid(), "host": socket.gethostname(),
          "command": _command_line(), "since": time.strftime("%Y-%m-%d %H:%M:%S")}
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps(me).encode(), 0)
    _HELD[(st.st_dev, st.st_ino)] = fd
    return None


def _refused_everywhere(refused: bool) -> bool:
    """Process 0's outcome on every process (a collective with several)."""
    if not is_multiprocess():
        return refused
    import numpy as np
    from jax.experimental import multihost_utils

    return bool(multihost_utils.broadcast_one_to_all(np.int32(refused)))


def hold(folder: Path) -> None:
    """Hold ``folder``'s lock until this process ends (process 0 of a run of
    several); UsageError naming the holder when another process has it. Every
    process of the run calls it."""
    folder = Path(folder)
    holder = _take(folder) if is_main() else None
    if not _refused_everywhere(holder is not None):
        return
    if holder is None:  # the other processes read the holder as 0 did
        fd = _open(folder)
        holder = _holder(fd)
        os.close(fd)
    raise UsageError(
        f"run folder {folder} is in use by {holder}; allowed: one command at a "
        "time per run folder: wait for that one to end (or stop it), then "
        f"--resume {folder}")


def release(folder: Path) -> None:
    """Let go of ``folder``'s lock if this process holds it (the end of the
    process does that too)."""
    try:
        st = os.stat(Path(folder) / LOCK)
    except FileNotFoundError:
        return
    fd = _HELD.pop((st.st_dev, st.st_ino), None)
    if fd is not None:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
