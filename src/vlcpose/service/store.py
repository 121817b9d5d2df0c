"""The devices' last poses: the only state the service keeps (in memory, or in SQLite with --db).

A record is one located pose: {"id", "device", "time", "status", "reason", "position",
"rotation", "covariance"}, `id` increasing with each record (across processes that share a
database), `device` None for a request that named no device (fed live, never listed as a device).
A store keeps each device's last `KEEP` records (its trail is the last `TRAIL` of them) and answers
the records after an id, which is how the live feed follows it: from memory in one process, from
the database in every process that shares the file (several services behind a load balancer,
uvicorn's --workers), so that a pose located by one is shown by all.
"""

from __future__ import annotations

import collections
import json
import sqlite3
import threading
from pathlib import Path

# Records kept per device (and for the requests that named none): more than a trail needs, few
# enough that a device that reports for days does not grow the store.
KEEP = 200
# Positions in a device's trail, oldest first, the last one its current position.
TRAIL = 50
# Records the in-memory store keeps for the feed's catch-up (`since`) over every device.
RECENT = 2000


def record(number: int, device: str | None, time: float, pose: dict) -> dict:
    """The record of a located pose (`pose`: the locate answer's status, reason, position,
    rotation and covariance)."""
    return {
        "id": number,
        "device": device,
        "time": time,
        **{key: pose.get(key) for key in ("status", "reason", "position", "rotation", "covariance")},
    }


def _device_entry(last: dict, trail: list) -> dict:
    return {**last, "trail": trail}


class MemoryStore:
    """The records in this process's memory: lost at exit, unseen by another process."""

    persistent = False

    def __init__(self):
        self._lock = threading.Lock()
        self._next = 1
        self._devices: dict[str, collections.deque] = {}
        self._recent: collections.deque = collections.deque(maxlen=RECENT)

    def add(self, device: str | None, time: float, pose: dict) -> dict:
        with self._lock:
            entry = record(self._next, device, time, pose)
            self._next += 1
            if device is not None:
                self._devices.setdefault(device, collections.deque(maxlen=KEEP)).append(entry)
            self._recent.append(entry)
            return entry

    def since(self, after: int, limit: int = 500) -> list[dict]:
        """The records with an id above `after`, oldest first, at most `limit`."""
        with self._lock:
            return [r for r in self._recent if r["id"] > after][:limit]

    def last_id(self) -> int:
        with self._lock:
            return self._next - 1

    def devices(self) -> list[dict]:
        """Each device's last record with its trail (positions, oldest first), by device id."""
        with self._lock:
            return [
                _device_entry(records[-1], [r["position"] for r in list(records)[-TRAIL:]])
                for _, records in sorted(self._devices.items())
            ]

    def close(self) -> None:
        pass


_SCHEMA = """
CREATE TABLE IF NOT EXISTS poses (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    device TEXT,
    time REAL NOT NULL,
    record TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS poses_by_device ON poses (device, id);
"""


class SqliteStore:
    """The records in an SQLite file: kept across restarts, shared by every process that opens
    it (WAL journal: readers do not wait for a writer)."""

    persistent = True

    def __init__(self, path):
        self.path = Path(path)
        # One connection, used from the event loop's threads one call at a time.
        self._lock = threading.Lock()
        self._db = sqlite3.connect(self.path, timeout=10.0, check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.executescript(_SCHEMA)

    def add(self, device: str | None, time: float, pose: dict) -> dict:
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                entry = record(0, device, time, pose)
                # The row's id is the record's: the column holds the rest.
                rest = json.dumps({key: value for key, value in entry.items() if key != "id"})
                entry["id"] = self._db.execute(
                    "INSERT INTO poses (device, time, record) VALUES (?, ?, ?)", (device, time, rest)
                ).lastrowid
                self._db.execute("DELETE FROM poses WHERE device IS ? AND id <= ?", (device, self._oldest_kept(device)))
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            return entry

    def _oldest_kept(self, device: str | None) -> int:
        """The id below which `device`'s records go: all but its last KEEP (0 while it has fewer)."""
        row = self._db.execute(
            "SELECT id FROM poses WHERE device IS ? ORDER BY id DESC LIMIT 1 OFFSET ?", (device, KEEP)
        ).fetchone()
        return 0 if row is None else row[0]

    def since(self, after: int, limit: int = 500) -> list[dict]:
        with self._lock:
            rows = self._db.execute(
                "SELECT id, record FROM poses WHERE id > ? ORDER BY id LIMIT ?", (after, limit)
            ).fetchall()
        return [_row(number, text) for number, text in rows]

    def last_id(self) -> int:
        with self._lock:
            (number,) = self._db.execute("SELECT COALESCE(MAX(id), 0) FROM poses").fetchone()
        return number

    def devices(self) -> list[dict]:
        with self._lock:
            names = [
                name
                for (name,) in self._db.execute(
                    "SELECT DISTINCT device FROM poses WHERE device IS NOT NULL ORDER BY device"
                )
            ]
            entries = []
            for name in names:
                rows = self._db.execute(
                    "SELECT id, record FROM poses WHERE device = ? ORDER BY id DESC LIMIT ?", (name, TRAIL)
                ).fetchall()
                records = [_row(number, text) for number, text in reversed(rows)]
                entries.append(_device_entry(records[-1], [r["position"] for r in records]))
        return entries

    def close(self) -> None:
        with self._lock:
            self._db.close()


def _row(number: int, text: str) -> dict:
    return {"id": number, **json.loads(text)}


def open_store(db) -> MemoryStore | SqliteStore:
    """The store of `vlcpose serve --db FILE`, or in memory without one."""
    return MemoryStore() if db is None else SqliteStore(db)
