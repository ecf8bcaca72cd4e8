"""The one atomic write of sweeps: write a temporary sibling, then os.replace.

A file or folder written this way is either whole under its name or absent, so a
run killed at any moment leaves nothing half-written that a resume would trust.

In a run over several processes (sweeps.distributed) the files are written by
process 0 alone (``atomic_path``), except a folder that every process writes its
part of, an orbax checkpoint (``collective_path``).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sweeps.distributed import is_main, is_multiprocess, shared_pid, sync


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary sibling of ``path`` to write (a file or a folder); when
    the block ends without an error it is renamed to ``path``.

    The name is '.' + stem + '.tmp-PID' + suffix: it keeps the suffix (np.savez
    appends '.npz' to a name without it) and the stem ('.chunk_*' finds the
    leftovers of a killed attempt).
    """
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    yield tmp
    os.replace(tmp, path)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


@contextmanager
def collective_path(path: Path) -> Iterator[Path]:
    """atomic_path for a folder that every process writes its part of (orbax
    saves collectively): the same temporary name on every process, renamed by
    process 0 once all have written, and a barrier after. Alone: atomic_path.

    Every process must enter it, in the same order.
    """
    if not is_multiprocess():
        with atomic_path(path) as tmp:
            yield tmp
        return
    tmp = path.with_name(f".{path.stem}.tmp-{shared_pid()}{path.suffix}")
    yield tmp
    sync(f"written {path}")
    if is_main():
        os.replace(tmp, path)
    sync(f"renamed {path}")
