r"""The campaign ledger: ``DIR/campaign.sqlite``, one row per job, committed as each finishes.

SQLite (the standard library's ``sqlite3``) in WAL mode with ``synchronous = FULL``: a
committed row survives a ``kill -9`` of the driver (and a power cut), and readers never block
the writer. Table ``jobs`` has one row per finished job keyed by :attr:`~safewing.campaign.jobs.Job.key` (the primary
key: a job can never be recorded twice), with its parameters (class, grid point, draw, seed,
filtered, the drawn generator parameters as JSON), its status (``done`` or ``failed`` with the
error), the main summary metrics as columns, every metric of
:func:`safewing.metrics.flat_summary` as JSON text, and timestamps (UTC, ISO 8601). Table
``meta`` records the schema version, the campaign's name and :attr:`~safewing.campaign.spec.CampaignSpec.digest`, the
engine version and the job count. A ``done`` row is never replaced; a ``failed`` one is replaced
when the job is tried again on a resumed run.

Nothing is stored as a pickle, and the readers refuse what is not this schema: a file that is
not SQLite, a ledger of another schema version, or one whose tables differ
(:class:`~safewing.errors.RunFolderError`, one line). A ledger of another campaign (another
digest) is refused by :func:`check_ledger` before anything is written.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import secrets
import sqlite3
import stat
from collections.abc import Iterable, Iterator, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from ..errors import RunFolderError

__all__ = [
    "LEDGER_NAME",
    "METRIC_COLUMNS",
    "SCHEMA_VERSION",
    "Ledger",
    "check_ledger",
    "create_ledger",
    "export",
    "read_rows",
    "utc_now",
]

LEDGER_NAME = "campaign.sqlite"
SCHEMA_VERSION = "1"
_SQLITE_HEADER = b"SQLite format 3\x00"

#: Summary metrics kept as their own columns (all of them are also in ``metrics``), with type.
METRIC_COLUMNS: dict[str, str] = {
    "min_separation_m": "REAL",
    "min_barrier": "REAL",
    "separation_violations": "INTEGER",
    "pairs_below_d_safe": "INTEGER",
    "fallback_steps": "INTEGER",
    "infeasible_steps": "INTEGER",
    "constrained_steps": "INTEGER",
    "actuator_violations": "INTEGER",
    "aircraft": "INTEGER",
    "steps": "INTEGER",
    "dt": "REAL",
    "d_safe_m": "REAL",
    "max_command_step_v": "REAL",
    "max_command_step_omega": "REAL",
    "max_command_step_zeta": "REAL",
    "filter_bound_flips_omega": "INTEGER",
    "bound_flips_omega": "INTEGER",
}
#: Columns that depend on when and where a job ran (left out when comparing two ledgers).
TIMING_COLUMNS = ("wall_time_s", "started_at", "finished_at", "worker")
PARAMETER_COLUMNS: dict[str, str] = {
    "class": "TEXT NOT NULL",
    "point": "INTEGER NOT NULL",
    "point_label": "TEXT NOT NULL",
    "draw": "INTEGER NOT NULL",
    "seed": "INTEGER NOT NULL",
    "filtered": "INTEGER NOT NULL",
    "parameters": "TEXT NOT NULL",
}
COLUMNS = (
    "key",
    *PARAMETER_COLUMNS,
    "status",
    "error",
    *METRIC_COLUMNS,
    "metrics",
    *TIMING_COLUMNS,
)

_JOBS_SQL = (
    "CREATE TABLE jobs (key TEXT PRIMARY KEY NOT NULL, "
    + ", ".join(f'"{name}" {kind}' for name, kind in PARAMETER_COLUMNS.items())
    + ", status TEXT NOT NULL CHECK (status IN ('done', 'failed')), error TEXT, "
    + ", ".join(f'"{name}" {kind}' for name, kind in METRIC_COLUMNS.items())
    + ", metrics TEXT, wall_time_s REAL, started_at TEXT, finished_at TEXT, worker TEXT)"
)
_META_SQL = "CREATE TABLE meta (name TEXT PRIMARY KEY NOT NULL, value TEXT NOT NULL)"
_EXPECTED_TABLES = {"jobs": _JOBS_SQL, "meta": _META_SQL}
_UPSERT_SQL = (
    "INSERT INTO jobs (" + ", ".join(f'"{c}"' for c in COLUMNS) + ") " + f"VALUES ({', '.join('?' for _ in COLUMNS)}) "
    "ON CONFLICT(key) DO UPDATE SET "
    + ", ".join(f'"{c}" = excluded."{c}"' for c in COLUMNS if c != "key")
    + " WHERE jobs.status = 'failed'"
)


def utc_now() -> str:
    """The time now, UTC, ISO 8601 with milliseconds."""
    return datetime.now(UTC).isoformat(timespec="milliseconds")


#: Seconds a writer waits for another one's lock on the ledger before giving up (one line).
BUSY_TIMEOUT_S = 10.0
#: The SQLite types each column may hold (NULL aside: where NULL is allowed, the table says).
_COLUMN_TYPES: dict[str, tuple[str, ...]] = {
    "key": ("text",),
    "class": ("text",),
    "point": ("integer",),
    "point_label": ("text",),
    "draw": ("integer",),
    "seed": ("integer",),
    "filtered": ("integer",),
    "parameters": ("text",),
    "status": ("text",),
    "error": ("text", "null"),
    **{
        name: ("integer", "null") if kind == "INTEGER" else ("real", "integer", "null")
        for name, kind in METRIC_COLUMNS.items()
    },
    "metrics": ("text", "null"),
    "wall_time_s": ("real", "integer", "null"),
    "started_at": ("text", "null"),
    "finished_at": ("text", "null"),
    "worker": ("text", "null"),
}


def _check_regular(path: Path) -> None:
    """Refuse, without opening it, a ledger path that is not a regular file (a FIFO, a device, a folder)."""
    try:
        mode = path.stat().st_mode
    except OSError as exc:
        raise RunFolderError(f"{path}: cannot read the campaign ledger ({exc.strerror or exc})") from None
    if not stat.S_ISREG(mode):
        raise RunFolderError(f"{path}: expected a campaign ledger (a regular file), got another kind of file")


def _connect(path: Path, read_only: bool = False, immutable: bool = False) -> sqlite3.Connection:
    if immutable:
        uri = f"{path.absolute().as_uri()}?immutable=1"
    elif read_only:
        uri = f"{path.absolute().as_uri()}?mode=ro"
    else:
        uri = f"{path.absolute().as_uri()}?mode=rw"
    try:
        return sqlite3.connect(uri, uri=True, timeout=BUSY_TIMEOUT_S, isolation_level=None)
    except sqlite3.Error as exc:
        raise RunFolderError(f"{path}: cannot open the campaign ledger ({exc})") from None


def _check_header(path: Path) -> None:
    _check_regular(path)
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(_SQLITE_HEADER))
    except OSError as exc:
        raise RunFolderError(f"{path}: cannot read the campaign ledger ({exc})") from None
    if head != _SQLITE_HEADER:
        raise RunFolderError(f"{path}: expected a safewing campaign ledger (SQLite), got another kind of file")


def _check_schema(connection: sqlite3.Connection, path: Path) -> dict[str, str]:
    try:
        tables = dict(connection.execute("SELECT name, sql FROM sqlite_master WHERE type = 'table'").fetchall())
        tables = {name: sql for name, sql in tables.items() if not name.startswith("sqlite_")}
        if tables != _EXPECTED_TABLES:
            raise RunFolderError(
                f"{path}: expected a safewing campaign ledger (tables jobs and meta of schema {SCHEMA_VERSION}), "
                f"got tables {', '.join(sorted(tables)) or 'none'} of another layout"
            )
        meta = dict(connection.execute("SELECT name, value FROM meta").fetchall())
        blobs = connection.execute(
            "SELECT count(*) FROM jobs WHERE "
            + " OR ".join(f"typeof(\"{c}\") = 'blob'" for c in COLUMNS)
        ).fetchone()[0]  # fmt: skip
        wrong = connection.execute(
            "SELECT count(*) FROM jobs WHERE "
            + " OR ".join(
                f'typeof("{c}") NOT IN ({", ".join(repr(t) for t in kinds)})' for c, kinds in _COLUMN_TYPES.items()
            )
        ).fetchone()[0]
        negative = connection.execute("SELECT count(*) FROM jobs WHERE point < 0 OR draw < 0 OR seed < 0").fetchone()[0]
    except sqlite3.Error as exc:
        raise RunFolderError(f"{path}: damaged campaign ledger ({_first_line(exc)})") from None
    if meta.get("schema") != SCHEMA_VERSION:
        raise RunFolderError(f"{path}: expected campaign ledger schema {SCHEMA_VERSION}, got {meta.get('schema')!r}")
    if blobs:
        raise RunFolderError(f"{path}: expected text and numbers only, got {blobs} rows holding binary data")
    if wrong:
        raise RunFolderError(f"{path}: damaged campaign ledger ({wrong} rows hold a value of the wrong type)")
    if negative:
        raise RunFolderError(f"{path}: damaged campaign ledger ({negative} rows with a negative point, draw or seed)")
    _check_meta(meta, path)
    return meta


def _first_line(exc: BaseException) -> str:
    text = str(exc).splitlines()
    return text[0] if text else type(exc).__name__


def _check_meta(meta: Mapping[str, str], path: Path) -> None:
    """Refuse meta values that are not what :func:`create_ledger` writes."""
    digest, jobs, name = meta.get("digest"), meta.get("jobs"), meta.get("campaign")
    if not isinstance(digest, str) or len(digest) != 64 or any(c not in "0123456789abcdef" for c in digest):
        raise RunFolderError(f"{path}: damaged campaign ledger (meta digest: expected 64 hex digits, got {digest!r})")
    if jobs is not None and not (isinstance(jobs, str) and jobs.isdigit() and len(jobs) <= 12):
        raise RunFolderError(f"{path}: damaged campaign ledger (meta jobs: expected a job count, got {jobs!r})")
    if not isinstance(name, str):
        raise RunFolderError(f"{path}: damaged campaign ledger (meta campaign: expected a name, got {name!r})")


def check_ledger(path: str | Path, digest: str | None = None) -> dict[str, str]:
    """Check a ledger without changing it (read through SQLite's ``immutable`` mode); its meta.

    Parameters
    ----------
    path : path
        ``DIR/campaign.sqlite``.
    digest : str, optional
        The campaign's :attr:`~safewing.campaign.spec.CampaignSpec.digest`; a ledger of another campaign is refused.

    Raises
    ------
    RunFolderError
        Not a ledger of this schema, or of another campaign.
    """
    path = Path(path)
    _check_header(path)
    connection = _connect(path, immutable=True)
    try:
        meta = _check_schema(connection, path)
    finally:
        connection.close()
    if digest is not None and meta.get("digest") != digest:
        raise RunFolderError(
            f"--out: {path.parent} holds the ledger of campaign {meta.get('campaign')!r} "
            f"(digest {meta.get('digest', '?')[:12]}), expected this campaign's {digest[:12]}; choose another --out"
        )
    return meta


def create_ledger(path: str | Path, meta: Mapping[str, str]) -> None:
    """Create an empty ledger atomically (a temporary file renamed into place).

    ``meta`` holds at least ``campaign`` and ``digest``; ``schema`` is added.
    """
    path = Path(path)
    partial = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.partial")
    try:
        connection = sqlite3.connect(partial, isolation_level=None)
        try:
            connection.execute("BEGIN")
            connection.execute(_META_SQL)
            connection.execute(_JOBS_SQL)
            connection.executemany(
                "INSERT INTO meta (name, value) VALUES (?, ?)",
                [("schema", SCHEMA_VERSION), *((str(k), str(v)) for k, v in meta.items())],
            )
            connection.execute("COMMIT")
        finally:
            connection.close()
        os.replace(partial, path)  # complete (rollback journal, no WAL beside it) before it is renamed
    except sqlite3.Error as exc:
        raise RunFolderError(f"{path}: cannot create the campaign ledger ({exc})") from None
    finally:
        for leftover in (partial, Path(f"{partial}-journal")):
            leftover.unlink(missing_ok=True)


def _encode(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _plain(value: Any) -> Any:
    """JSON-ready: numpy scalars to Python numbers, NaN and infinities to None (JSON has neither)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    return _encode(value)


def _json(value: Any) -> str:
    return json.dumps(_plain(value), sort_keys=True, allow_nan=False)


@contextlib.contextmanager
def _said(path: Path) -> Iterator[None]:
    """SQLite's errors as one line naming the ledger (locked by another writer, read-only, full disk)."""
    try:
        yield
    except sqlite3.OperationalError as exc:
        text = _first_line(exc)
        if "locked" in text or "busy" in text:
            text = f"locked by another writer for more than {BUSY_TIMEOUT_S:g} s"
        elif "readonly" in text or "read-only" in text:
            text = "read-only (the file or its folder): a ledger is written beside it (WAL)"
        raise RunFolderError(f"{path}: cannot write the campaign ledger ({text})") from None
    except sqlite3.Error as exc:
        raise RunFolderError(f"{path}: damaged campaign ledger ({_first_line(exc)})") from None


class Ledger:
    """An open ledger (checked on opening) that records finished jobs.

    Parameters
    ----------
    path : path
        ``DIR/campaign.sqlite``, created before with :func:`create_ledger`.
    digest : str, optional
        Refuse a ledger of another campaign.
    """

    def __init__(self, path: str | Path, digest: str | None = None):
        self.path = Path(path)
        self.meta = check_ledger(self.path, digest)
        self.connection = _connect(self.path)
        try:
            with _said(self.path):
                self.connection.execute("PRAGMA journal_mode = WAL")
                self.connection.execute("PRAGMA synchronous = FULL")
                self.connection.execute("BEGIN IMMEDIATE")  # can it be written? (read-only file or folder, locked)
                self.connection.execute("ROLLBACK")
            _check_schema(self.connection, self.path)
        except BaseException:
            self.connection.close()
            raise

    def __enter__(self) -> Ledger:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the connection (the WAL is checkpointed by SQLite)."""
        self.connection.close()

    def done_keys(self) -> set[str]:
        """Keys of the jobs that finished (``done``); failed ones are tried again."""
        with _said(self.path):
            return {row[0] for row in self.connection.execute("SELECT key FROM jobs WHERE status = 'done'")}

    def counts(self) -> dict[str, int]:
        """Rows by status."""
        with _said(self.path):
            return dict(self.connection.execute("SELECT status, count(*) FROM jobs GROUP BY status").fetchall())

    def record(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Commit finished jobs in one transaction (a ``done`` row already there is kept).

        Each row has ``key``, the parameter columns, ``status``, ``error``, ``metrics`` (the
        flat summary, a mapping) and the timing columns.
        """
        values = []
        for row in rows:
            metrics = dict(row.get("metrics") or {})
            wall = metrics.pop("wall_time_s", row.get("wall_time_s"))
            record = {
                **{name: row[name] for name in ("key", *PARAMETER_COLUMNS, "status")},
                "error": row.get("error"),
                **{name: _plain(metrics.get(name)) for name in METRIC_COLUMNS},
                "metrics": _json(metrics) if metrics else None,
                "wall_time_s": wall,
                "started_at": row.get("started_at"),
                "finished_at": row.get("finished_at"),
                "worker": row.get("worker"),
            }
            record["filtered"] = int(bool(record["filtered"]))
            if not isinstance(record["parameters"], str):
                record["parameters"] = _json(record["parameters"])
            values.append(tuple(record[c] for c in COLUMNS))
        with _said(self.path), self.connection:
            self.connection.execute("BEGIN IMMEDIATE")
            self.connection.executemany(_UPSERT_SQL, values)


def read_rows(path: str | Path) -> tuple[dict[str, str], list[dict[str, Any]]]:
    """The meta and every row of a ledger (checked), ordered by class, point, draw, filtered.

    ``parameters`` and ``metrics`` are decoded from JSON (never unpickled).
    """
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        raise RunFolderError(f"{path}: expected a campaign ledger, there is no such file")
    _check_header(path)
    connection = _connect(path, read_only=True)
    try:
        meta = _check_schema(connection, path)
        cursor = connection.execute(
            "SELECT " + ", ".join(f'"{c}"' for c in COLUMNS) + " FROM jobs ORDER BY class, point, draw, filtered DESC"
        )
        rows = [dict(zip(COLUMNS, values, strict=True)) for values in cursor.fetchall()]
    except sqlite3.Error as exc:
        raise RunFolderError(f"{path}: damaged campaign ledger ({exc})") from None
    finally:
        connection.close()
    for row in rows:
        try:
            row["parameters"] = json.loads(row["parameters"])
            row["metrics"] = json.loads(row["metrics"]) if row["metrics"] else {}
        except (TypeError, ValueError) as exc:
            raise RunFolderError(f"{path}: row {row['key'][:12]} holds damaged JSON ({exc})") from None
        row["filtered"] = bool(row["filtered"])
    return meta, rows


def _table_rows(rows: Sequence[Mapping[str, Any]]) -> tuple[list[str], list[dict[str, Any]]]:
    parameter_names = sorted({name for row in rows for name in row["parameters"]})
    metric_names = sorted({name for row in rows for name in row["metrics"]} - set(METRIC_COLUMNS))
    columns = [
        *(c for c in COLUMNS if c not in ("parameters", "metrics")),
        *(f"param_{name}" for name in parameter_names),
        *metric_names,
    ]
    flat = []
    for row in rows:
        item = {c: row[c] for c in COLUMNS if c not in ("parameters", "metrics")}
        item.update({f"param_{name}": row["parameters"].get(name) for name in parameter_names})
        item.update({name: row["metrics"].get(name) for name in metric_names})
        flat.append(item)
    return columns, flat


def export(directory: str | Path, into: str | Path | None = None) -> list[Path]:
    """Write ``results.csv`` (always) and ``results.parquet`` (when pyarrow imports) from the ledger.

    One row per job; generator parameters as ``param_NAME`` columns, every flat metric as a
    column. Files are written to a temporary name of their own and renamed into place (into
    ``into`` instead of ``directory`` when given: a report stages its files).
    """
    directory = Path(directory)
    target_dir = directory if into is None else Path(into)
    _, rows = read_rows(directory / LEDGER_NAME)
    columns, flat = _table_rows(rows)
    written = []
    target = target_dir / "results.csv"
    partial = target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.partial")
    try:
        with open(partial, "w", newline="", encoding="utf-8") as handle:
            writer = csv.DictWriter(handle, fieldnames=columns)
            writer.writeheader()
            writer.writerows(flat)
        os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)
    written.append(target)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    target = target_dir / "results.parquet"
    partial = target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.partial")
    table = pa.Table.from_pylist(flat) if flat else pa.table({c: [] for c in columns})
    try:
        pq.write_table(table, partial)
        os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)
    written.append(target)
    return written
