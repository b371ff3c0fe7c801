"""The result store: one SQLite row per case, written as the case finishes.

Rows are keyed by the case hash (`scenarios.case_hash`). The database runs in WAL mode with
``synchronous=NORMAL`` and each row is its own transaction, so a killed sweep loses at most
the cases still running; a resumed sweep skips every stored case. A row also records the
fingerprint of the code that computed it, so that a study can tell stale rows from current
ones. Results are JSON, never pickles.

A store that cannot be used (a directory, unreadable, read-only, not an SQLite file, damaged,
or another program's database) raises `StoreError` when it is opened, before any work.
"""

from __future__ import annotations

import json
import os
import sqlite3
import time
from pathlib import Path

_SCHEMA = """
CREATE TABLE IF NOT EXISTS results (
    hash TEXT PRIMARY KEY,
    study TEXT NOT NULL,
    status TEXT NOT NULL,          -- "ok", "failed" (a known failure, with its reason), "error"
    reason TEXT,
    seconds REAL,
    code TEXT,                     -- fingerprint of the code that computed the row
    written REAL NOT NULL,         -- UNIX time
    case_json TEXT NOT NULL,
    result_json TEXT
);
CREATE INDEX IF NOT EXISTS results_study ON results (study);
"""

STATUSES = ("ok", "failed", "error")
_COLUMNS = {"hash", "study", "status", "reason", "seconds", "code", "written", "case_json",
            "result_json"}


class StoreError(ValueError):
    """The result store cannot be used; the message names the file and what is wrong."""


class ResultStore:
    """An SQLite store of case results.

    Parameters
    ----------
    path : str or Path
        The database file (created with its folder if missing, unless `readonly`).
    readonly : bool
        Open an existing store for reading only (the report); no write permission needed.

    Raises
    ------
    StoreError
        If the store cannot be used: `path` is a directory, cannot be read or (unless
        `readonly`) written, or is not a rodload result store (not SQLite, damaged, another
        schema). Checked here, before any case is computed.
    """

    def __init__(self, path: str | Path, *, readonly: bool = False) -> None:
        self.path = Path(path)
        advice = "move it away or give another --store"
        if self.path.is_dir():
            raise StoreError(f"{self.path}: expected a result store file (SQLite), got a "
                             f"directory; give a file's path, e.g. {self.path}/results.sqlite")
        if readonly:
            if not self.path.is_file():
                raise StoreError(f"{self.path}: no result store there")
            if not os.access(self.path, os.R_OK):
                raise StoreError(f"{self.path}: cannot read the result store (no permission)")
        else:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise StoreError(f"{self.path}: cannot create its folder ({exc.strerror})") \
                    from None
            if self.path.exists() and not os.access(self.path, os.R_OK | os.W_OK):
                raise StoreError(f"{self.path}: the result store is read-only or unreadable; "
                                 f"expected a file this user can read and write ({advice}, or "
                                 f"use `rodload report`, which only reads)")
            if not os.access(self.path.parent, os.W_OK | os.X_OK):
                raise StoreError(f"{self.path}: cannot write in its folder {self.path.parent} "
                                 f"(the store keeps its journal beside it)")
        try:
            if readonly:
                self._db = sqlite3.connect(f"{self.path.resolve().as_uri()}?mode=ro", uri=True,
                                           timeout=60, isolation_level=None)
            else:
                self._db = sqlite3.connect(self.path, timeout=60, isolation_level=None)
        except sqlite3.Error as exc:
            raise StoreError(f"{self.path}: cannot open the result store ({exc})") from None
        created = [f for f in (Path(f"{self.path}-wal"), Path(f"{self.path}-shm"))
                   if not f.exists()]
        try:
            self._check(readonly)
        except (sqlite3.DatabaseError, StoreError) as exc:
            self._db.close()
            for f in created:  # the journal files SQLite made for a file it could not use
                f.unlink(missing_ok=True)
            if isinstance(exc, StoreError):
                raise
            raise StoreError(f"{self.path}: expected a rodload result store (SQLite), got a "
                             f"file SQLite cannot use ({exc}): it is damaged or not a store; "
                             f"{advice}") from None

    def _check(self, readonly: bool) -> None:
        """Check that the file is a usable store (before creating anything in it)."""
        tables = {r[0] for r in self._db.execute("SELECT name FROM sqlite_master WHERE "
                                                 "type = 'table'")}
        problems = [r[0] for r in self._db.execute("PRAGMA quick_check")]
        if problems != ["ok"]:
            raise StoreError(f"{self.path}: the result store is damaged (SQLite's check: "
                             f"{'; '.join(problems[:3])}); move it away or give another --store")
        columns = {r[1] for r in self._db.execute("PRAGMA table_info(results)")}
        if (tables or readonly) and not _COLUMNS <= columns:
            raise StoreError(f"{self.path}: expected a rodload result store, got an SQLite "
                             f"database without its table (results with columns "
                             f"{sorted(_COLUMNS)}); give another --store")
        if not readonly:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.executescript(_SCHEMA)  # a write lock now, not after the cases are computed
            self._db.execute("BEGIN IMMEDIATE")
            self._db.execute("ROLLBACK")

    def close(self) -> None:
        """Close the connection."""
        self._db.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def put(self, key: str, case: dict, status: str, result: dict | None = None,
            reason: str | None = None, seconds: float | None = None,
            code: str | None = None) -> None:
        """Write (or replace) the row of one case in its own transaction."""
        if status not in STATUSES:
            raise ValueError(f"status: expected one of {list(STATUSES)}, got {status!r}")
        try:
            self._write(key, case, status, result, reason, seconds, code)
        except sqlite3.Error as exc:
            raise StoreError(f"{self.path}: cannot write a result ({exc})") from None

    def _write(self, key, case, status, result, reason, seconds, code) -> None:
        self._db.execute(
            "INSERT OR REPLACE INTO results (hash, study, status, reason, seconds, code, "
            "written, case_json, result_json) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (key, case["study"], status, reason, seconds, code, time.time(),
             json.dumps(case, sort_keys=True), None if result is None else json.dumps(result)))

    def done_keys(self, code: str | None = None) -> set[str]:
        """Hashes of the rows that need no recomputation.

        Rows with status "ok" or "failed"; an "error" row (an unexpected exception) is
        recomputed. With `code`, only rows computed by that code fingerprint count.
        """
        if code is None:
            rows = self._db.execute("SELECT hash FROM results WHERE status != 'error'")
        else:
            rows = self._db.execute(
                "SELECT hash FROM results WHERE status != 'error' AND code = ?", (code,))
        return {r[0] for r in rows}

    def get(self, keys) -> dict[str, dict]:
        """Rows by hash: ``{hash: {status, reason, seconds, code, written, case, result}}``."""
        out = {}
        keys = list(keys)
        for start in range(0, len(keys), 500):
            chunk = keys[start:start + 500]
            marks = ",".join("?" * len(chunk))
            for row in self._db.execute(
                    "SELECT hash, status, reason, seconds, code, written, case_json, result_json"
                    f" FROM results WHERE hash IN ({marks})", chunk):
                out[row[0]] = {"status": row[1], "reason": row[2], "seconds": row[3],
                               "code": row[4], "written": row[5], "case": json.loads(row[6]),
                               "result": None if row[7] is None else json.loads(row[7])}
        return out

    def count(self, study: str | None = None) -> int:
        """Number of rows (of one study)."""
        if study is None:
            return self._db.execute("SELECT COUNT(*) FROM results").fetchone()[0]
        return self._db.execute("SELECT COUNT(*) FROM results WHERE study = ?",
                                (study,)).fetchone()[0]

    def keys(self) -> list[str]:
        """Every stored hash."""
        return [r[0] for r in self._db.execute("SELECT hash FROM results")]
