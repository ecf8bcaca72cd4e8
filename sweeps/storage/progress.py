"""A dependency-free progress bar with an ETA, written to stderr."""

from __future__ import annotations

import sys
import time


def _clock(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    minutes, sec = divmod(seconds, 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{sec:02d}" if hours else f"{minutes}:{sec:02d}"


class Progress:
    """``Progress(total, label)``; ``update(done, note)`` redraws the bar.

    The ETA extrapolates the mean time per unit since the first update, so the
    first (compiling) chunk does not distort it once a second has been timed.
    Over several processes only process 0 draws it (the default stream).
    """

    def __init__(self, total: int, label: str, stream=None, width: int = 30):
        from sweeps.distributed import is_main

        self.total, self.label, self.width = max(total, 1), label, width
        self.stream = stream if stream is not None else (
            sys.stderr if is_main() else None)
        self.start = time.perf_counter()
        self.first: tuple[float, int] | None = None

    def update(self, done: int, note: str = "") -> None:
        if self.stream is None:  # not process 0
            return
        now = time.perf_counter()
        if self.first is None:
            self.first = (now, done)
        t0, d0 = self.first
        rate = (done - d0) / (now - t0) if done > d0 and now > t0 else None
        eta = "--:--" if rate is None else _clock((self.total - done) / rate)
        filled = int(self.width * done / self.total)
        bar = "#" * filled + "." * (self.width - filled)
        line = (f"\r{self.label:<10} [{bar}] {done}/{self.total} "
                f"elapsed {_clock(now - self.start)} ETA {eta} {note}")
        self.stream.write(line[:160])
        if done >= self.total:
            self.stream.write("\n")
        self.stream.flush()
