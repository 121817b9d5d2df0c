"""The devices' poses (vlcpose/service/store.py): in memory and in SQLite, alike; SQLite's kept
across a reopening and shared between two stores of one file (two processes of the service)."""

from __future__ import annotations

import pytest

from vlcpose.service.store import KEEP, TRAIL, MemoryStore, SqliteStore


def pose(k: int) -> dict:
    return {
        "status": "ok" if k % 3 else "uncertain",
        "reason": f"photo {k}",
        "position": [k, 2.0 * k, 0.5],
        "rotation": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        "covariance": [[float(k == j) for j in range(6)] for _ in range(6)],
        "beacons": ["not kept"],
    }


@pytest.fixture(params=["memory", "sqlite"])
def store(request, tmp_path):
    made = MemoryStore() if request.param == "memory" else SqliteStore(tmp_path / "poses.db")
    yield made
    made.close()


def test_each_device_has_its_last_pose_and_its_trail_and_the_anonymous_none(store):
    records = [store.add("robot" if k % 2 else "phone", 100.0 + k, pose(k)) for k in range(7)]
    anonymous = store.add(None, 200.0, pose(99))
    assert [r["id"] for r in records + [anonymous]] == list(range(1, 9))
    assert records[0] == {
        "id": 1,
        "device": "phone",
        "time": 100.0,
        "status": "uncertain",
        "reason": "photo 0",
        **{key: pose(0)[key] for key in ("position", "rotation", "covariance")},
    }
    devices = store.devices()
    assert [d["device"] for d in devices] == ["phone", "robot"]
    phone, robot = devices
    assert {k: v for k, v in robot.items() if k != "trail"} == records[5]
    assert robot["trail"] == [pose(k)["position"] for k in (1, 3, 5)]
    assert phone["trail"] == [pose(k)["position"] for k in (0, 2, 4, 6)]
    assert store.last_id() == 8


def test_the_feed_reads_the_records_after_an_id_in_order(store):
    for k in range(5):
        store.add(f"d{k % 2}", float(k), pose(k))
    assert [r["id"] for r in store.since(2)] == [3, 4, 5]
    assert [r["id"] for r in store.since(0, limit=2)] == [1, 2]
    assert store.since(5) == []


def test_a_device_keeps_its_last_records_and_a_trail_of_the_last_few(store):
    for k in range(KEEP + 30):
        store.add("busy", float(k), pose(k))
    store.add("quiet", 0.0, pose(1))
    (busy, quiet) = store.devices()
    assert busy["trail"] == [pose(k)["position"] for k in range(KEEP + 30 - TRAIL, KEEP + 30)]
    assert quiet["trail"] == [pose(1)["position"]]
    assert busy["id"] == KEEP + 30 and quiet["id"] == KEEP + 31


def test_sqlite_keeps_the_records_across_a_reopening_and_shares_them(tmp_path):
    first = SqliteStore(tmp_path / "poses.db")
    second = SqliteStore(tmp_path / "poses.db")
    added = first.add("robot", 1.0, pose(1))
    assert second.devices()[0]["id"] == added["id"] and second.since(0) == [added]
    other = second.add("phone", 2.0, pose(2))
    assert first.last_id() == other["id"] == added["id"] + 1
    first.close()
    second.close()
    reopened = SqliteStore(tmp_path / "poses.db")
    assert [d["device"] for d in reopened.devices()] == ["phone", "robot"]
    assert reopened.add("robot", 3.0, pose(3))["id"] == other["id"] + 1
    reopened.close()
    assert MemoryStore().devices() == []
