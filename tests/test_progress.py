"""Progress output: redrawn in place on a terminal, a few plain lines when stderr is piped (a log
must not become one line of twenty carriage returns)."""

import io
import os
import pty
import subprocess
import tempfile

from armsim.cosim import Progress
from armsim.paths import NATIVE_MASTER
from armsim.progress import PLAIN_MARKS, ProgressLine


class Terminal(io.StringIO):
    def isatty(self):
        return True


def run_bar(stream):
    bar = Progress(True, 1000, 1.0)
    bar.line = ProgressLine(stream)
    for k in range(1000):
        bar.update(k, k * 1e-3)
    bar.done()
    return stream.getvalue()


def test_on_a_terminal_the_line_is_redrawn_in_place():
    out = run_bar(Terminal())
    assert out.count("\r") == 21, "twenty updates and the final line, each returning to the start"
    assert out.count("\n") == 1 and out.endswith("(100 %) in " + out.rsplit("in ", 1)[1])


def test_in_a_log_a_few_plain_lines():
    out = run_bar(io.StringIO())
    lines = out.splitlines()
    assert "\r" not in out
    assert len(lines) == len(PLAIN_MARKS) + 1, lines
    assert [line.split("(")[1].split("%")[0].strip() for line in lines] == ["25", "50", "75", "100"]


def native_progress(stderr_is_terminal: bool) -> str:
    """arm-master --progress on a short run, its stderr a pipe or a pseudo-terminal."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [str(NATIVE_MASTER), "--stop-time", "0.2", "--progress", "--out", f"{tmp}/run.csv"]
        if not stderr_is_terminal:
            return subprocess.run(cmd, capture_output=True, text=True, check=True).stderr
        leader, follower = pty.openpty()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=follower)
        os.close(follower)
        chunks = []
        while True:
            try:
                data = os.read(leader, 4096)
            except OSError:  # the pseudo-terminal closed with the process
                break
            if not data:
                break
            chunks.append(data)
        os.close(leader)
        assert proc.wait() == 0
        return b"".join(chunks).decode()


def test_the_native_master_draws_in_place_only_on_a_terminal():
    piped = native_progress(False)
    progress = [line for line in piped.splitlines() if "t =" in line]
    assert "\r" not in piped and len(progress) == len(PLAIN_MARKS) + 1, piped
    on_terminal = native_progress(True)
    assert on_terminal.count("\r") >= 20, repr(on_terminal)
