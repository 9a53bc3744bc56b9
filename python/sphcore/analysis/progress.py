"""A dependency-free progress bar for the study's stages."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """``total`` units of work in named stages. On a terminal one line is redrawn; elsewhere
    (a log, CI) each stage prints once when it starts. ``enabled=False`` prints nothing."""

    def __init__(
        self, total: int, stream: TextIO | None = None, enabled: bool = True, width: int = 30
    ) -> None:
        self.total = max(total, 1)
        self.done = 0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.width = width
        self.stage = ""
        self.started = time.perf_counter()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def begin(self, stage: str) -> None:
        self.stage = stage
        if self.enabled and not self._tty:
            self.stream.write(f"[{self.done}/{self.total}] {stage}\n")
            self.stream.flush()
        self._draw()

    def advance(self, units: int = 1) -> None:
        self.done = min(self.done + units, self.total)
        self._draw()

    def _draw(self) -> None:
        if not (self.enabled and self._tty):
            return
        filled = int(self.width * self.done / self.total)
        elapsed = time.perf_counter() - self.started
        bar = "#" * filled + "." * (self.width - filled)
        self.stream.write(f"\r[{bar}] {self.done}/{self.total} {elapsed:6.1f}s  {self.stage[:50]:<50}")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            elapsed = time.perf_counter() - self.started
            if self._tty:
                self.stream.write("\n")
            self.stream.write(f"done in {elapsed:.1f}s\n")
            self.stream.flush()
