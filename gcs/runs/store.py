"""Where a campaign's runs go as they finish (gcs.runs.campaign, gcs.runs.sensitivity): the
run records DIR/runs.jsonl and DIR/runs.parquet (`Store`), and the progress line (`Progress`)."""
from __future__ import annotations

import json
import math
import os
import sys
import time

from fc.common.files import FileError, open_append, open_regular, replace_with
from gcs.errors import ConfigError

PARQUET_EVERY = 5.0          # s between rewrites of runs.parquet while the campaign runs


class Store:
    """DIR/runs.jsonl (appended per run: the record a resume reads) and DIR/runs.parquet. Both
    are files: a symbolic link, FIFO, device or directory at either path is refused
    (ConfigError), never written or read through; runs.parquet is replaced in one step by a
    temporary file of an unpredictable name; a line of runs.jsonl that is not a run's record
    (cut short by a kill, binary, another shape) is skipped and counted (`skipped`), and its run
    flies again."""

    NEEDED = ("id", "point", "controller", "seed", "flags")

    def __init__(self, out_dir: str):
        self.jsonl = os.path.join(out_dir, "runs.jsonl")
        self.parquet = os.path.join(out_dir, "runs.parquet")
        self.rows = {}
        self.skipped = 0
        self.last_parquet = 0.0
        for p in (self.jsonl, self.parquet):
            if os.path.islink(p):
                raise ConfigError(f"{p}: a symbolic link (refused: a run record is written to the file itself)")
        try:
            if os.path.lexists(self.jsonl):
                with open_regular(self.jsonl, "run record", follow=False) as f:
                    for line in f:
                        r = self._row(line)
                        if r is None:
                            self.skipped += line.strip() != b""
                        else:
                            self.rows[r["id"]] = r
            self.f = open_append(self.jsonl, "run record")
        except FileError as e:
            raise ConfigError(str(e)) from None
        except OSError as e:
            raise ConfigError(f"{self.jsonl}: {e.strerror or e}") from None
        if self.f.tell() > 0:
            with open(self.jsonl, "rb") as g:
                g.seek(-1, os.SEEK_END)
                if g.read(1) != b"\n":
                    self.f.write("\n")         # a line cut short stays alone: the next one is whole

    @classmethod
    def _row(cls, line: bytes):
        """A run's record from one line, or None (not one: skipped, the run flies again)."""
        try:
            r = json.loads(line.decode("utf-8"))
        except (ValueError, UnicodeDecodeError, RecursionError):
            return None
        if not isinstance(r, dict) or not all(k in r for k in cls.NEEDED) or not isinstance(r["id"], str) \
                or not isinstance(r["seed"], int) or isinstance(r["seed"], bool):
            return None
        return r

    def add(self, row: dict):
        self.rows[row["id"]] = row
        self.f.write(json.dumps(row) + "\n")
        self.f.flush()
        if time.monotonic() - self.last_parquet >= PARQUET_EVERY:
            self.write_parquet()

    def write_parquet(self):
        import pandas as pd         # (heavy, and only here)
        if self.rows:
            frame = pd.DataFrame(list(self.rows.values()))
            replace_with(self.parquet, lambda f: frame.to_parquet(f, index=False))
        self.last_parquet = time.monotonic()

    def close(self):
        self.write_parquet()
        self.f.close()


class Progress:
    """A progress bar on stderr: runs done, rate and ETA (one line per tenth when not a terminal)."""

    def __init__(self, total: int, log=None, stream=sys.stderr, name="gcs campaign"):
        self.total, self.done, self.t0 = total, 0, time.monotonic()
        self.name = name
        self.stream = stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.next = 0
        self.log = log

    def line(self) -> str:
        el = time.monotonic() - self.t0
        rate = self.done / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        n = 30
        fill = int(n * self.done / self.total) if self.total else n
        return (f"{self.name}: [{'#' * fill}{'.' * (n - fill)}] {self.done}/{self.total} runs, "
                f"{rate:.2f} runs/s, ETA {eta:.0f} s" if math.isfinite(eta) else
                f"{self.name}: [{'#' * fill}{'.' * (n - fill)}] {self.done}/{self.total} runs")

    def step(self):
        self.done += 1
        if self.tty:
            self.stream.write("\r" + self.line())
            if self.done == self.total:
                self.stream.write("\n")
            self.stream.flush()
        elif self.done >= self.next or self.done == self.total:
            (self.log or (lambda s: print(s, file=self.stream, flush=True)))(self.line())
            self.next = self.done + max(1, self.total // 10)
