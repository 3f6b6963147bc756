"""The durable tombstone store: what was added survives a restart (and a SIGKILL), torn and foreign
files are handled, compaction and the bound keep the file small."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from vehicle_sdk.receiver import tombstones
from vehicle_sdk.receiver.tombstones import FORMAT, Tombstone, TombstoneStore, TombstoneStoreError

NOW_UTC_NS = 1_780_000_000_000_000_000
SECOND_NS = 1_000_000_000
RIDE_TAG = "5f1c" * 8
HEADER = b'{"format": "rendezvous-tombstones/1"}\n'


def tombstone(number: int, reason: str = "revoked", not_after_utc_ns: int = NOW_UTC_NS + 60 * SECOND_NS) -> Tombstone:
    return Tombstone(RIDE_TAG, f"{number:032x}", reason, not_after_utc_ns)


def data_lines(path: Path) -> list[bytes]:
    lines = path.read_bytes().splitlines()
    assert lines[0] + b"\n" == HEADER
    return lines[1:]


@pytest.fixture
def path(tmp_path: Path) -> Path:
    return tmp_path / "tombstones.jsonl"


def test_round_trip_across_a_reopen(path: Path) -> None:
    added = [tombstone(1), tombstone(2, "expired"), tombstone(3, "rendezvous_complete", NOW_UTC_NS)]
    with TombstoneStore.open(path) as store:
        for entry in added:
            store.add(entry)
    assert path.read_bytes().startswith(HEADER)
    assert json.loads(HEADER) == {"format": FORMAT}

    reopened = TombstoneStore.open(path)  # a new process would see exactly this
    assert reopened.entries() == added
    assert reopened.skipped_lines == 0
    assert tombstone(2).key in reopened
    assert tombstone(4).key not in reopened
    assert reopened.get(*tombstone(2).key) == added[1]
    assert reopened.get(*tombstone(4).key) is None
    reopened.add(tombstone(4))
    reopened.close()
    assert TombstoneStore.open(path).entries() == [*added, tombstone(4)]


def test_add_fsyncs_the_file_before_returning(path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    store = TombstoneStore.open(path)
    synced: list[tuple[int, int]] = []
    real_fsync = os.fsync

    def counting_fsync(fd: int) -> None:
        real_fsync(fd)
        info = os.fstat(fd)
        synced.append((info.st_ino, info.st_size))

    monkeypatch.setattr(os, "fsync", counting_fsync)
    store.add(tombstone(1))
    assert synced == [(path.stat().st_ino, path.stat().st_size)]  # the file, with the line in it

    synced.clear()
    store.add(tombstone(1))  # nothing new: nothing written, nothing to sync
    assert synced == []

    store.compact(NOW_UTC_NS + 3600 * SECOND_NS, 0)  # temp file and directory
    assert len(synced) == 2
    assert synced[1][0] == path.parent.stat().st_ino


def test_add_is_idempotent_per_grant_unless_the_reason_changes(path: Path) -> None:
    store = TombstoneStore.open(path)
    store.add(tombstone(1))
    store.add(tombstone(1))
    assert len(data_lines(path)) == 1

    store.add(tombstone(2))
    store.add(tombstone(1, "expired"))
    store.add(tombstone(1, "expired"))
    assert len(data_lines(path)) == 3
    assert store.entries() == [tombstone(2), tombstone(1, "expired")]
    store.close()
    # The latest line about a grant wins, and places it as the latest.
    assert TombstoneStore.open(path).entries() == [tombstone(2), tombstone(1, "expired")]


def test_a_torn_last_line_is_skipped_counted_and_appended_after(path: Path) -> None:
    with TombstoneStore.open(path) as store:
        store.add(tombstone(1))
        store.add(tombstone(2))
    whole = path.read_bytes()
    with path.open("ab") as handle:
        handle.write(b"\xff\xfe not json\n")  # garbage in the middle
        not_a_grant = {"ride_tag": RIDE_TAG, "grant_hex": "Z" * 32, "reason": "revoked", "not_after_utc_ns": 1}
        handle.write(json.dumps(not_a_grant).encode() + b"\n")  # JSON, but not a tombstone
        handle.write(whole.splitlines(keepends=True)[-1][:20])  # a crash mid-write: no newline

    store = TombstoneStore.open(path)
    assert store.skipped_lines == 3
    assert store.entries() == [tombstone(1), tombstone(2)]
    store.add(tombstone(3))
    store.close()

    reopened = TombstoneStore.open(path)
    assert reopened.entries() == [tombstone(1), tombstone(2), tombstone(3)]
    assert reopened.skipped_lines == 3

    reopened.compact(NOW_UTC_NS, 0)  # reclaims the lines that did not parse
    assert reopened.entries() == [tombstone(1), tombstone(2), tombstone(3)]
    assert TombstoneStore.open(path).skipped_lines == 0


@pytest.mark.parametrize(
    "content",
    [b'{"format": "rendezvous-tombstones/2"}\n', b"ride-42,revoked\n", b"\n", b'["rendezvous-tombstones/1"]\n'],
)
def test_a_file_that_is_not_a_tombstone_file_is_refused_untouched(path: Path, content: bytes) -> None:
    path.write_bytes(content)
    with pytest.raises(TombstoneStoreError, match="is not a tombstone file") as raised:
        TombstoneStore.open(path)
    assert str(path) in str(raised.value)
    assert isinstance(raised.value, ValueError)
    assert path.read_bytes() == content


def test_a_directory_is_refused(tmp_path: Path) -> None:
    with pytest.raises(TombstoneStoreError, match="is a directory") as raised:
        TombstoneStore.open(tmp_path)
    assert str(tmp_path) in str(raised.value)


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root reads any file")
def test_an_unreadable_file_is_refused(path: Path) -> None:
    TombstoneStore.open(path).close()
    path.chmod(0)
    with pytest.raises(TombstoneStoreError, match="cannot be used") as raised:
        TombstoneStore.open(path)
    assert str(path) in str(raised.value)


def test_an_empty_file_becomes_an_empty_store(path: Path) -> None:
    path.write_bytes(b"")
    store = TombstoneStore.open(path)
    assert store.entries() == []
    assert path.read_bytes() == HEADER


def test_file_mode_0600_and_new_parents_0700(tmp_path: Path) -> None:
    path = tmp_path / "state" / "receiver" / "tombstones.jsonl"
    store = TombstoneStore.open(path)
    store.add(tombstone(1))
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert stat.S_IMODE(path.parent.parent.stat().st_mode) == 0o700
    store.compact(NOW_UTC_NS + 3600 * SECOND_NS, 0)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert sorted(p.name for p in path.parent.iterdir()) == ["tombstones.jsonl"]  # no temp file left


def test_compact_drops_the_expired_keeps_the_rest_and_reopens_identically(path: Path) -> None:
    margin_ns = 10 * SECOND_NS
    store = TombstoneStore.open(path)
    expired = [
        tombstone(1, not_after_utc_ns=NOW_UTC_NS - margin_ns - 1),
        tombstone(2, "expired", NOW_UTC_NS - 3600 * SECOND_NS),
    ]
    kept = [
        tombstone(3, not_after_utc_ns=NOW_UTC_NS - margin_ns),  # exactly at the margin: still needed
        tombstone(4, "rendezvous_complete", NOW_UTC_NS),
        tombstone(5, not_after_utc_ns=NOW_UTC_NS + 3600 * SECOND_NS),
    ]
    for entry in [expired[0], kept[0], expired[1], kept[1], kept[2]]:
        store.add(entry)
    store.add(tombstone(5, "expired", NOW_UTC_NS + 3600 * SECOND_NS))  # a superseded line to reclaim
    kept[2] = tombstone(5, "expired", NOW_UTC_NS + 3600 * SECOND_NS)

    assert store.compact(NOW_UTC_NS, margin_ns) == 2
    assert store.entries() == kept
    assert [Tombstone(**json.loads(line)) for line in data_lines(path)] == kept
    store.add(tombstone(6))  # still appends, to the new file
    kept.append(tombstone(6))
    store.close()

    reopened = TombstoneStore.open(path)
    assert reopened.entries() == kept
    assert reopened.skipped_lines == 0
    inode = path.stat().st_ino
    assert reopened.compact(NOW_UTC_NS, margin_ns) == 0
    assert path.stat().st_ino == inode  # nothing to drop or reclaim: the file is left as it is


def test_stale_temp_files_of_a_crashed_rewrite_are_removed(path: Path) -> None:
    TombstoneStore.open(path).close()
    stale = path.parent / f".{path.name}.k2j4x9.tmp"
    stale.write_bytes(HEADER)
    TombstoneStore.open(path).close()
    assert not stale.exists()


def test_a_full_store_compacts_first_then_evicts_the_earliest_ending(path: Path) -> None:
    store = TombstoneStore.open(path, max_entries=3, clock=lambda: NOW_UTC_NS)
    old = tombstone(1, not_after_utc_ns=NOW_UTC_NS - 3600 * SECOND_NS)
    store.add(old)
    store.add(tombstone(2, not_after_utc_ns=NOW_UTC_NS + 20 * SECOND_NS))
    store.add(tombstone(3, not_after_utc_ns=NOW_UTC_NS + 10 * SECOND_NS))
    store.add(tombstone(4, not_after_utc_ns=NOW_UTC_NS + 40 * SECOND_NS))  # room made by dropping the expired one
    assert old.key not in store
    assert store.evicted == 0
    assert len(data_lines(path)) == 3

    store.add(tombstone(5, not_after_utc_ns=NOW_UTC_NS + 30 * SECOND_NS))  # nothing expired: evict
    assert store.evicted == 1
    assert [entry.grant_hex for entry in store.entries()] == [tombstone(n).grant_hex for n in (2, 4, 5)]
    store.add(tombstone(6, not_after_utc_ns=NOW_UTC_NS + 5 * SECOND_NS))  # ends first of all: itself evicted
    assert tombstone(6).key not in store
    assert store.evicted == 2
    store.add(tombstone(2, "expired", NOW_UTC_NS + 20 * SECOND_NS))  # not a new grant: no eviction
    assert store.evicted == 2
    held = store.entries()
    store.close()

    reopened = TombstoneStore.open(path, max_entries=3)  # the evicted lines are still in the file
    assert set(reopened.entries()) == set(held)


def test_the_file_stays_bounded_when_the_store_is_full(path: Path) -> None:
    store = TombstoneStore.open(path, max_entries=4, clock=lambda: NOW_UTC_NS)
    for number in range(50):
        store.add(tombstone(number, not_after_utc_ns=NOW_UTC_NS + number * SECOND_NS))
    assert [entry.grant_hex for entry in store.entries()] == [tombstone(n).grant_hex for n in range(46, 50)]
    assert store.evicted == 46
    assert len(data_lines(path)) <= 2 * 4


def test_a_failed_write_leaves_no_partial_line(path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    store = TombstoneStore.open(path)
    store.add(tombstone(1))
    before = path.read_bytes()

    def failing_fsync(fd: int) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", failing_fsync)
    with pytest.raises(OSError):
        store.add(tombstone(2))
    assert path.read_bytes() == before
    assert tombstone(2).key not in store
    monkeypatch.undo()
    store.add(tombstone(2))
    store.close()
    assert TombstoneStore.open(path).entries() == [tombstone(1), tombstone(2)]


def test_a_failed_rewrite_never_loses_an_add(path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    store = TombstoneStore.open(path)
    store.add(tombstone(1, not_after_utc_ns=NOW_UTC_NS - 3600 * SECOND_NS))
    store.add(tombstone(2))
    real_fsync = os.fsync

    def failing_fsync(fd: int) -> None:
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(os, "fsync", failing_fsync)  # the temp file cannot be synced: no replace
    with pytest.raises(OSError):
        store.compact(NOW_UTC_NS, 0)
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]
    monkeypatch.setattr(os, "fsync", real_fsync)
    store.add(tombstone(3))

    def failing_fsync_dir(directory: Path) -> None:
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(tombstones, "_fsync_dir", failing_fsync_dir)  # replaced, but not synced
    with pytest.raises(OSError):
        store.compact(NOW_UTC_NS + 3600 * SECOND_NS, 3600 * SECOND_NS)
    store.add(tombstone(4))  # to the file now at the path, not to the replaced one
    store.close()
    assert TombstoneStore.open(path).entries() == [tombstone(2), tombstone(3), tombstone(4)]


def test_closed_store_refuses_changes_but_reads(path: Path) -> None:
    with TombstoneStore.open(path) as store:
        store.add(tombstone(1))
    store.close()  # idempotent
    with pytest.raises(TombstoneStoreError, match="closed"):
        store.add(tombstone(2))
    with pytest.raises(TombstoneStoreError, match="closed"):
        store.compact(NOW_UTC_NS, 0)
    assert store.entries() == [tombstone(1)]


def test_concurrent_adds_are_all_kept(path: Path) -> None:
    store = TombstoneStore.open(path)
    def add_range(first: int) -> None:
        for number in range(first, first + 25):
            store.add(tombstone(number))

    threads = [threading.Thread(target=add_range, args=(first,)) for first in range(0, 100, 25)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    store.close()
    reopened = TombstoneStore.open(path)
    assert sorted(entry.grant_hex for entry in reopened.entries()) == [tombstone(n).grant_hex for n in range(100)]
    assert reopened.skipped_lines == 0


@pytest.mark.parametrize(
    "fields",
    [
        {"ride_tag": "ride-42"},  # a ride id, not a tag
        {"ride_tag": RIDE_TAG.upper()},
        {"grant_hex": "ab" * 15},
        {"reason": ""},
        {"reason": "Revoked!"},
        {"not_after_utc_ns": True},
        {"not_after_utc_ns": 1.5},
    ],
)
def test_tombstone_fields_are_checked(fields: dict[str, object]) -> None:
    values: dict[str, object] = {"ride_tag": RIDE_TAG, "grant_hex": "ab" * 16, "reason": "revoked"}
    values["not_after_utc_ns"] = 1
    values.update(fields)
    with pytest.raises(ValueError):
        Tombstone(**values)  # type: ignore[arg-type]


CHILD = """
import sys
from pathlib import Path
from vehicle_sdk.receiver.tombstones import Tombstone, TombstoneStore

store = TombstoneStore.open(Path(sys.argv[1]))
number = 0
while True:
    store.add(Tombstone("5f1c" * 8, f"{number:032x}", "revoked", 1_780_000_000_000_000_000 + number))
    print(number, flush=True)
    number += 1
"""


def test_every_tombstone_a_killed_process_reported_is_there_on_reopen(path: Path) -> None:
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    reported: list[int] = []
    try:
        assert child.stdout is not None
        for line in child.stdout:
            reported.append(int(line))
            if len(reported) == 200:
                child.send_signal(signal.SIGKILL)  # mid-loop, possibly mid-write
        returncode = child.wait(timeout=10)
    finally:
        child.kill()
        child.wait()
    assert returncode == -signal.SIGKILL, child.stderr.read() if child.stderr else ""
    assert len(reported) >= 200

    store = TombstoneStore.open(path)
    held = {int(entry.grant_hex, 16) for entry in store.entries()}
    assert set(reported) <= held
    assert held == set(range(len(held)))  # at most the one not yet reported besides
    assert store.skipped_lines <= 1


def test_the_same_grant_id_on_two_rides_keeps_two_tombstones(tmp_path: Path) -> None:
    """Grant ids are the phones' choice: a booked rider of another ride who copies an id must not overwrite
    (and so, after a restart, lift) this ride's tombstone of it."""
    other_ride = "cd" * 16
    with TombstoneStore.open(tmp_path / "t") as store:
        store.add(Tombstone(RIDE_TAG, "ab" * 16, "revoked", 10**18))
        store.add(Tombstone(other_ride, "ab" * 16, "expired", 10**18))
    with TombstoneStore.open(tmp_path / "t") as reopened:
        assert reopened.get(RIDE_TAG, "ab" * 16).reason == "revoked"
        assert reopened.get(other_ride, "ab" * 16).reason == "expired"
        assert (RIDE_TAG, "ab" * 16) in reopened and (RIDE_TAG, "cd" * 16) not in reopened
