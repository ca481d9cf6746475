"""Progress lines on stderr: redrawn in place on a terminal; in a log (stderr piped or redirected)
a few plain lines instead, so that the log does not become one line of twenty carriage returns.
"""

from __future__ import annotations

import sys

# On a pipe, a line is printed when the work passes each of these fractions.
PLAIN_MARKS = (0.25, 0.5, 0.75)


class ProgressLine:
    """Shows `text` for a fraction `done` of the work. `stream` defaults to sys.stderr (looked up
    at each call, so pytest's capture and redirections are seen)."""

    def __init__(self, stream=None):
        self._stream = stream
        self._marks = list(PLAIN_MARKS)

    @property
    def stream(self):
        return self._stream or sys.stderr

    def interactive(self) -> bool:
        isatty = getattr(self.stream, "isatty", None)
        return bool(isatty and isatty())

    def show(self, done: float, text: str):
        if self.interactive():
            print(f"\r{text}", end="", file=self.stream, flush=True)
        elif self._marks and done >= self._marks[0]:
            while self._marks and done >= self._marks[0]:
                self._marks.pop(0)
            print(text, file=self.stream, flush=True)

    def finish(self, text: str):
        print(f"\r{text}" if self.interactive() else text, file=self.stream, flush=True)
