"""The study's file: Optuna's journal (an append-only log of the study's operations, one JSON line
each), written a trial at a time. Optuna appends every operation on its own, with a lock and an
fsync: a trial of the worked example is 27 of them (its 18 parameters, its scores, the sampler's
state), and their fsyncs alone took 17 ms a trial in the client (7 % of a trial's time, profiled
on 40 trials), which shares the 2 cores with the workers. Here the operations wait in memory
until `flush`, which the study calls once a trial is told: then they go to the file in one
append, so a trial is in the file whole or not at all (a trial asked but not yet told is lost
with a killed client, and asked anew on --resume; a power cut in the middle of an append, as
with Optuna's own backend, can leave a last line the journal cannot read)."""

from __future__ import annotations

import fcntl
from pathlib import Path

from optuna.storages.journal import BaseJournalBackend, JournalFileBackend


class TrialJournal(BaseJournalBackend):
    """A JournalFileBackend whose appends wait for `flush`; reads see the waiting ones after the
    file's (one client writes a study: `armsim tune`)."""

    def __init__(self, path: Path):
        # One writer: an exclusive lock on the file for this process's life (a second `armsim
        # tune` on the same study would read the other's lines where it counts its own).
        self.held = open(path, "ab")  # noqa: SIM115 - kept open: the lock lives with it
        try:
            fcntl.flock(self.held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self.held.close()
            raise ValueError(f"{path}: another armsim tune is running this study") from None
        self.file = JournalFileBackend(str(path))
        self.written = sum(1 for _ in self.file.read_logs(0))
        self.pending: list[dict] = []

    def read_logs(self, log_number_from: int) -> list[dict]:
        on_disk = list(self.file.read_logs(log_number_from)) if log_number_from < self.written else []
        return on_disk + self.pending[max(0, log_number_from - self.written) :]

    def append_logs(self, logs: list[dict]) -> None:
        self.pending.extend(logs)

    def flush(self) -> None:
        """Writes the waiting operations to the file, in one append."""
        if self.pending:
            self.file.append_logs(self.pending)
            self.written += len(self.pending)
            self.pending = []
