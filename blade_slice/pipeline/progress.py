"""A one-line progress bar on stderr, drawn only when stderr is a terminal (not in logs and pipes)."""

from __future__ import annotations

import sys


class ProgressBar:
    WIDTH = 30

    def __init__(self, label: str, total: int, unit: str = "cuts", enabled: bool = True):
        self.label, self.total, self.unit = label, max(total, 1), unit
        self.done = 0
        self.enabled = enabled and sys.stderr is not None and sys.stderr.isatty()
        self.update(0)

    def update(self, done: int, total: int | None = None) -> None:
        self.done = done
        if not self.enabled:
            return
        filled = round(self.WIDTH * done / self.total)
        bar = "#" * filled + "." * (self.WIDTH - filled)
        sys.stderr.write(f"\r{self.label}: [{bar}] {done}/{self.total} {self.unit}")
        sys.stderr.flush()

    def print(self, line: str) -> None:
        """Print `line` on its own line above the bar (always, terminal or not)."""
        if self.enabled:
            sys.stderr.write("\r\033[K")
        print(line, file=sys.stderr, flush=True)
        self.update(self.done)

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
