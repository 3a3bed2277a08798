"""A text progress bar on stderr for long command-line work."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    def __init__(self, label: str, width: int = 30, stream=sys.stderr):
        self.label, self.width, self.stream = label, width, stream
        self.started = time.monotonic()
        self.shown = -1.0

    def __call__(self, stage: str, fraction: float) -> None:
        fraction = min(max(fraction, 0.0), 1.0)
        if fraction < 1.0 and fraction - self.shown < 0.01:
            return
        self.shown = fraction
        filled = int(round(self.width * fraction))
        elapsed = time.monotonic() - self.started
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {100 * fraction:5.1f}% "
                          f"{stage:<12} {elapsed:6.1f} s")
        self.stream.flush()
        if fraction >= 1.0:
            self.stream.write("\n")
