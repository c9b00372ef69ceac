"""Progress for runs that take more than a few seconds (rich; never imported by robot processes)."""

from __future__ import annotations

import sys
import time


class Progress:
    """Shows a bar on a terminal once ``delay`` seconds have passed; on a pipe, a line every 10 s."""

    def __init__(self, label: str, total: float, unit: str = "s", delay: float = 2.0):
        self.label, self.total, self.unit, self.delay = label, total, unit, delay
        self.digits = 0 if isinstance(total, int) else 1  # counts (runs) as counts, times to 0.1 s
        self.t0 = time.monotonic()
        self._bar = None
        self._task = None
        self._last_line = self.t0
        self.tty = sys.stderr.isatty()

    def update(self, done: float, note: str = "") -> None:
        now = time.monotonic()
        if now - self.t0 < self.delay:
            return
        if self.tty:
            if self._bar is None:
                from rich.progress import BarColumn, TextColumn, TimeRemainingColumn
                from rich.progress import Progress as RichProgress

                d = self.digits
                count = f"{{task.completed:.{d}f}}/{{task.total:.{d}f}} {self.unit}"
                self._bar = RichProgress(TextColumn("{task.description}"), BarColumn(),
                                         TextColumn(count),
                                         TextColumn("{task.fields[note]}"), TimeRemainingColumn(),
                                         transient=True)
                self._bar.start()
                self._task = self._bar.add_task(self.label, total=self.total, note=note)
            self._bar.update(self._task, completed=done, note=note)
        elif now - self._last_line >= 10.0:
            self._last_line = now
            d = self.digits
            print(f"{self.label}: {done:.{d}f}/{self.total:.{d}f} {self.unit} {note}", file=sys.stderr,
                  flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
