"""An outsider against REAL processes on loopback (docs/protocol.md, "What an outsider can and cannot do").

Every test runs the vehicle (``python -m vehicle_sdk receive``, or ``vehicle.py`` where it must publish
results or count clock replies), an honest phone (``python -m phone_sdk replay``, or ``phone.py`` where
it must revoke or report match results) and ``attacker.py``, each with its own Zenoh session, and
asserts three things: the attack is refused, the refusal is counted under its reason, and the honest
stream is intact (exactly one grant held, the honest one, with every sample its stream implies).
"""

from __future__ import annotations

import base64
import re
import signal
import struct
import time

import numpy as np
import pytest
from shared_proto.imu.recording import read_recording_csv
from shared_proto.imu.samples import STANDARD_GRAVITY_MPS2
from rendezvous.v1 import imu_pb2
from shared_proto.contract import PADDED_BATCH_BYTES, TAG_BYTES
from shared_proto.keys import PREFIX, ride_tag, vehicle_tag

from ..waiting import wait_until
from .harness import (
    Vehicle,
    check_honest_status,
    log_events,
    random_ride_id,
    read_capture,
    wait_honest_stream,
)

pytestmark = pytest.mark.slow

GRANT_REASONS = {"unbooked", "wrong_ride"}


def _grant_of(phone) -> str:
    return phone.wait_event("grant", timeout_s=30)["grant_id"]


def _ever_granted(vehicle: Vehicle) -> set[str]:
    return {grant for status in vehicle.statuses() for grant in Vehicle.granted(status)}


def _rejections_by_item(vehicle: Vehicle) -> dict[str, set[str]]:
    """Grant hex -> the reasons the vehicle logged refusing messages under it."""
    found: dict[str, set[str]] = {}
    for record in log_events(vehicle, "rejected"):
        if "item" in record:
            found.setdefault(record["item"], set()).add(record["reason"])
    return found


# -- 1. minted grants ---------------------------------------------------------------------------


def test_minted_grants_are_never_held(world, procs):
    """Grants the attacker makes itself, sealed to the vehicle's public key, put, served and announced:
    (a) without a ticket, (b) with a ticket of its own booking key, (c) with the real booking's ticket
    of another ride copied in, and (c') the grant it could really make for that other ride, put on
    this ride's key. (a)-(c) are ``unbooked``, (c') is ``wrong_ride``; none is ever held."""
    other_ride = random_ride_id()
    booked_elsewhere = world.rider("attacker", ride=other_ride)
    vehicle = procs.vehicle()
    attacker = procs.attacker(
        "minted", f"--vehicle-key={world.vehicle_text}", "--variants=no_ticket,own_booking,other_ride_ticket,other_ride_grant",
        f"--ride-key={booked_elsewhere.ride_key}", f"--other-ride={other_ride}", f"--other-ticket={booked_elsewhere.ticket}",
    )
    minted = {event["grant_id"]: event["variant"] for event in attacker.of("minted")}
    assert len(minted) == 4
    phone = procs.replay(world.rider("honest"), speed=4, linger_s=1.0)
    grant = _grant_of(phone)
    done = phone.wait_event("done", timeout_s=60)
    expected = {"no_ticket": "unbooked", "own_booking": "unbooked", "other_ride_ticket": "unbooked",
                "other_ride_grant": "wrong_ride"}
    assert wait_until(lambda: all(expected[v] in _rejections_by_item(vehicle).get(g, ()) for g, v in minted.items()), 20), \
        (_rejections_by_item(vehicle), minted)

    status = wait_honest_stream(vehicle, grant, done["batches_sent"])
    status = vehicle.status()
    check_honest_status(status, grant, done["batches_sent"])
    assert not _ever_granted(vehicle) & set(minted)
    by_item = _rejections_by_item(vehicle)
    for grant_hex, variant in minted.items():
        assert by_item[grant_hex] == {expected[variant]}, (variant, by_item[grant_hex])
    # Each minted grant was refused at least once (its put; the served copy when the vehicle asked).
    assert status["rejected"].get("unbooked", 0) >= 3 and status["rejected"].get("wrong_ride", 0) >= 1
    assert set(status["rejected"]) <= GRANT_REASONS, status["rejected"]


# -- 2. flood -----------------------------------------------------------------------------------


def test_flood_of_minted_grants_and_garbage_is_counted_in_bounded_memory(world, procs, record_property):
    """1000 minted grants and 20 000 garbage messages (random bytes, and well-formed envelopes with
    random insides) on the ride's keys the vehicle listens to: every one counted, RSS within +25 MB
    (the real figure is recorded), the honest stream intact."""
    vehicle = procs.vehicle()
    phone = procs.replay(world.rider("honest"), speed=2, linger_s=1.0)
    grant = _grant_of(phone)
    before = vehicle.wait_status(lambda s: grant in s["held"], timeout_s=20)
    rss_before = vehicle.rss_mb()
    base = Vehicle.rejected_total(before)

    attacker = procs.attacker("flood", f"--vehicle-key={world.vehicle_text}", "--grants=1000", "--garbage=20000",
                              f"--honest-grant={grant}")
    sent = attacker.wait_event("attacked")
    assert sent["total"] == 21_000
    counted = wait_until(lambda: Vehicle.rejected_total(vehicle.statuses()[-1]) - base >= sent["total"], 90, 0.2)
    after = vehicle.statuses()[-1]
    rss_after = vehicle.rss_mb()
    record_property("vehicle_rss_before_mb", round(rss_before, 1))
    record_property("vehicle_rss_after_mb", round(rss_after, 1))
    print(f"flood: vehicle RSS {rss_before:.1f} -> {rss_after:.1f} MB ({rss_after - rss_before:+.1f}); "
          f"refused {after['rejected']}")
    assert counted, (sent, after["rejected"], base)
    assert Vehicle.rejected_total(after) - base == sent["total"], (sent, after["rejected"])
    assert after["rejected"]["unbooked"] == sent["sent"]["grant_minted"]
    assert rss_after - rss_before < 25, (rss_before, rss_after)

    done = phone.wait_event("done", timeout_s=60)
    wait_honest_stream(vehicle, grant, done["batches_sent"])
    check_honest_status(vehicle.status(), grant, done["batches_sent"])
    assert grant not in _rejections_by_item(vehicle) or _rejections_by_item(vehicle)[grant] <= {
        "garbage", "bad_key", "tampered", "replayed", "reordered_beyond_tolerance"}


# -- 3. silent peers ----------------------------------------------------------------------------


def test_silent_peers_delay_nothing(world, procs):
    """20 liveliness tokens of random grant ids and queryables on the ride's grant/**, imu/** and
    clock/** that take every query and never answer: the honest grant is held within seconds, its
    samples keep growing, the queries in flight stay bounded and its clock offset settles."""
    vehicle = procs.vehicle()
    attacker = procs.attacker("silent", "--tokens=20")
    tokens = attacker.wait_event("attacked")["tokens"]
    phone = procs.replay(world.rider("honest"), speed=2, linger_s=3.0)
    grant_event = phone.wait_event("grant")
    grant = grant_event["grant_id"]
    first_held = vehicle.wait_status(lambda s: grant in s["held"], timeout_s=20, since=0)
    done = phone.wait_event("done", timeout_s=60)
    wait_honest_stream(vehicle, grant, done["batches_sent"])
    attacker.send("report")
    silent = attacker.wait_event("silent_queries", since=attacker.mark())

    held_after_s = first_held["_t"] - grant_event["_t"]
    assert held_after_s < 6.0, held_after_s
    statuses = [s for s in vehicle.statuses() if grant in s["held"]]
    samples = [s["held"][grant]["samples"] for s in statuses]
    assert samples == sorted(samples) and len(set(samples)) >= 3, samples
    # One grant query for the ride, one history query and one clock probe for the one grant held.
    assert max(s["pending_queries"] for s in vehicle.statuses()) <= 3
    clocks = [s["held"][grant] for s in statuses if s["held"][grant]["clock_offset_ns"] is not None]
    assert clocks, "no clock estimate while the phone was there"
    settled = clocks[-1]
    assert settled["clock_uncertainty_ns"] < 5_000_000, settled
    assert abs(settled["clock_offset_ns"]) <= settled["clock_uncertainty_ns"] + 1_000, settled
    # The silent queryables really took (and held) the vehicle's grant, history and clock queries.
    assert silent["grant"] >= 1 and silent["imu"] >= 1 and silent["clock"] >= 1, silent
    check_honest_status(vehicle.status(), grant, done["batches_sent"])
    # The vehicle tracked the attacker's tokens and the phone as phones, not its own token.
    present = {record["grant"] for record in log_events(vehicle, "phone_present")}
    assert present == set(tokens) | {grant}, present - set(tokens)
    assert vehicle_tag(world.ride, world.vehicle_id) not in present


# -- 4. clock forger ----------------------------------------------------------------------------


def test_clock_forger_cannot_move_the_offset(world, procs):
    """A queryable on the ride's clock keys answers every probe twice: with the probe's own sealed bytes
    reflected, and with a ClockReply shifting the phone clock +3 s sealed under a random key. Every
    forgery is counted as ``bad_clock_reply``, none is taken, the offset stays within its uncertainty
    of the true 0 (both clocks are this machine's), and honest replies are still taken after it leaves."""
    vehicle = procs.vehicle(script=True)
    phone = procs.phone(world.rider("honest"), speed=4)
    grant = _grant_of(phone)
    phone.send("stream")

    def exchanges(status) -> int:
        held = status["held"].get(grant)
        return 0 if held is None else held["clock_exchanges"]

    before = vehicle.wait_status(lambda s: exchanges(s) >= 2, timeout_s=20, since=0)
    forger = procs.attacker("clock-forger")
    during = vehicle.wait_status(lambda s: s["rejected"].get("bad_clock_reply", 0) >= 6 and exchanges(s) >= exchanges(before) + 3,
                                 timeout_s=20)
    forger.send("quit")
    forger.wait_event("closed", timeout_s=20)
    forged = forger.of("forged")[-1]
    assert forged["replies"] >= 6 and forged["probes"] >= 3
    settled = vehicle.wait_status(lambda s: s["rejected"].get("bad_clock_reply", 0) == forged["replies"], timeout_s=10)
    after = vehicle.wait_status(lambda s: s["clock_replies_accepted"] >= settled["clock_replies_accepted"] + 2, timeout_s=15)
    streamed = phone.wait_event("streamed", timeout_s=60)

    assert after["rejected"] == {"bad_clock_reply": forged["replies"]}, after["rejected"]
    for status in vehicle.statuses():
        clock = status["held"].get(grant)
        if clock is not None and clock["clock_offset_ns"] is not None:
            assert abs(clock["clock_offset_ns"]) <= clock["clock_uncertainty_ns"] + 1_000, clock
    for status in (before, during, after):
        print(f"clock offset {status['held'][grant]['clock_offset_ns'] / 1e6:+.3f} ms "
              f"± {status['held'][grant]['clock_uncertainty_ns'] / 1e6:.3f} ms, {status['rejected']}")
    phone.send("stats")
    stats = phone.wait_event("stats")
    assert stats["clock_replies"] >= after["clock_replies_accepted"]
    check_honest_status(vehicle.status(), grant, streamed["batches_sent"], streamed["samples_sent"])


# -- 5. durable revocation ----------------------------------------------------------------------


def test_revoked_grant_replayed_after_a_vehicle_restart_stays_refused(world, procs):
    """The attacker captures the sealed grant and batches; the rider revokes; the vehicle is SIGKILLed
    and restarted with the same tombstones file; the replayed grant (put, served and announced) and
    batches are refused as ``revoked`` and nothing is held. A vehicle without that file takes the same
    replayed grant: the tombstone is what stops it."""
    capture_path = world.root / "capture.jsonl"
    tombstones = world.root / "vehicle.tombstones"
    vehicle = procs.vehicle(tombstones)
    procs.attacker("capture", f"--out={capture_path}", "--query-kinds=grant,imu", "--query-seconds=20")
    phone = procs.phone(world.rider("honest"), speed=4)
    grant = _grant_of(phone)
    phone.send("stream")
    streamed = phone.wait_event("streamed", timeout_s=60)
    status = vehicle.wait_status(lambda s: s["held"].get(grant, {}).get("samples") == streamed["samples_sent"], 20, since=0)
    check_honest_status(status, grant, streamed["batches_sent"], streamed["samples_sent"])

    def captured(kind: str) -> list[dict]:
        return [r for r in read_capture(capture_path) if r["key"].endswith(f"/{kind}/{grant}") and r["payload"]]

    assert wait_until(lambda: captured("grant") and len(captured("imu")) >= streamed["batches_sent"] // 2, 20), \
        (len(captured("grant")), len(captured("imu")))
    phone.send("revoke")
    phone.wait_event("revoked")
    vehicle.wait_status(lambda s: not s["held"] and not Vehicle.granted(s), timeout_s=20)
    assert wait_until(lambda: grant in tombstones.read_text() and "revoked" in tombstones.read_text(), 10)
    phone.send("quit")
    phone.wait_event("closed", timeout_s=30)
    # The capture holds the revocation too (the phone serves it instead of the grant): replay all.
    replay_args = (f"--source={capture_path}", "--kinds=grant,imu", "--serve")
    before = vehicle.statuses()[-1]["rejected"].get("revoked", 0)
    replay = procs.attacker("replay", *replay_args)
    assert replay.wait_event("attacked")["unique"]["imu"] >= 1
    vehicle.wait_status(lambda s: s["rejected"].get("revoked", 0) > before, timeout_s=20)
    replay.stop()

    vehicle.kill(signal.SIGKILL)
    vehicle.wait_exit(10)
    restarted = procs.vehicle(tombstones)
    second = procs.attacker("replay", *replay_args)
    refused = restarted.wait_status(lambda s: s["rejected"].get("revoked", 0) >= 1, timeout_s=20, since=0)
    restarted.wait_status(lambda s: s["_t"] >= refused["_t"] + 2.0, timeout_s=10)  # and it stays so
    for status in restarted.statuses():
        assert not status["held"] and not Vehicle.granted(status), status
    assert set(restarted.statuses()[-1]["rejected"]) == {"revoked"}, restarted.statuses()[-1]["rejected"]
    restarted.kill(signal.SIGKILL)
    restarted.wait_exit(10)
    second.stop()

    # Control: the same replayed grant, alone (a vehicle that sees the revocation too refuses the grant
    # even without the file), to a vehicle that never saw the revocation, is taken.
    forgetful = procs.vehicle(world.root / "fresh.tombstones")
    procs.attacker("replay", f"--source={capture_path}", "--kinds=grant", "--consent=sealed_grant", "--serve")
    forgetful.wait_status(lambda s: grant in Vehicle.granted(s), timeout_s=20, since=0)


# -- 6. replayed results ------------------------------------------------------------------------


def test_replayed_results_reach_the_app_once(world, procs):
    """The attacker captures the vehicle's sealed results on match/** and replays each twice after the
    phone got the originals: the app's on_match sees every result once and the phone counts the
    replays as ``match_stale``; a new result, also from a restarted vehicle, is still delivered."""
    capture_path = world.root / "capture.jsonl"
    vehicle = procs.vehicle(script=True)
    procs.attacker("capture", f"--out={capture_path}", "--query-kinds=")
    phone = procs.phone(world.rider("honest"))
    grant = _grant_of(phone)
    vehicle.wait_status(lambda s: grant in s["held"], timeout_s=20, since=0)

    sequences = []
    for _ in range(3):
        mark = vehicle.mark()
        vehicle.send("result")
        sequences.append(vehicle.wait_event("results", since=mark)["sequences"][grant])
        phone.wait_event("match", sequence=sequences[-1], timeout_s=20)

    def captured() -> list[dict]:
        return [r for r in read_capture(capture_path) if r["kind"] == "put" and r["key"].endswith(f"/match/{grant}")]

    assert wait_until(lambda: len(captured()) == 3, 20), len(captured())
    replay = procs.attacker("replay", f"--source={capture_path}", "--kinds=match", "--times=2")
    assert replay.wait_event("attacked")["puts"] == 6

    def stats() -> dict:
        mark = phone.mark()
        phone.send("stats")
        return phone.wait_event("stats", since=mark)

    assert wait_until(lambda: stats()["rejections"].get("match_stale", 0) == 6, 20), stats()
    assert [event["sequence"] for event in phone.of("match")] == sequences

    vehicle.kill(signal.SIGKILL)
    vehicle.wait_exit(10)
    restarted = procs.vehicle(script=True)
    restarted.wait_status(lambda s: grant in s["held"], timeout_s=20, since=0)
    restarted.send("result")
    newer = restarted.wait_event("results")["sequences"][grant]
    phone.wait_event("match", sequence=newer, timeout_s=20)
    again = procs.attacker("replay", f"--source={capture_path}", "--kinds=match").wait_event("attacked")["puts"]
    assert again >= 3  # the three old results (and the newer one, if the capture saw it)
    assert wait_until(lambda: stats()["rejections"].get("match_stale", 0) == 6 + again, 20), stats()["rejections"]
    final = stats()
    assert [event["sequence"] for event in phone.of("match")] == [*sequences, newer]
    assert final["matches_delivered"] == 4
    assert set(final["rejections"]) == {"match_stale"}, final["rejections"]


# -- 6b. show requests ---------------------------------------------------------------------------


def test_show_requests_prompt_once_and_forged_replayed_and_too_frequent_ones_are_counted(world, procs):
    """The vehicle asks the phone twice in a row: the app's on_show_request gets the first request once (its nonce and
    rhythm), the second is refused as ``too_frequent``; an attacker replays both twice (``replayed``) and puts
    requests of its own making (``forged``): none of them reaches the app."""
    capture_path = world.root / "capture.jsonl"
    vehicle = procs.vehicle(script=True)
    procs.attacker("capture", f"--out={capture_path}", "--query-kinds=")
    phone = procs.phone(world.rider("honest"))
    grant = _grant_of(phone)
    vehicle.wait_status(lambda s: grant in s["held"], timeout_s=20, since=0)
    mark = vehicle.mark()
    vehicle.send("show")
    first = vehicle.wait_event("shows", since=mark)["shows"][grant]
    shown = phone.wait_event("show", nonce=first["nonce"], timeout_s=20)
    assert shown["beats_ms"] == first["beats_ms"] and shown["text"] == "Raise your phone and move it to the beat"
    mark = vehicle.mark()
    vehicle.send("show")
    second = vehicle.wait_event("shows", since=mark)["shows"][grant]
    assert second["sequence"] > first["sequence"] and second["nonce"] != first["nonce"]

    def stats() -> dict:
        mark = phone.mark()
        phone.send("stats")
        return phone.wait_event("stats", since=mark)

    assert wait_until(lambda: stats()["rejections"].get("show_too_frequent", 0) == 1, 20), stats()

    def captured() -> list[dict]:
        return [r for r in read_capture(capture_path) if r["kind"] == "put" and r["key"].endswith(f"/show/{grant}")]

    assert wait_until(lambda: len(captured()) == 2, 20), len(captured())
    replay = procs.attacker("replay", f"--source={capture_path}", "--kinds=show", "--times=2")
    assert replay.wait_event("attacked")["puts"] == 4
    forger = procs.attacker("show-forger", f"--grant={grant}", "--count=3")
    assert forger.wait_event("attacked")["puts"] == 6
    assert wait_until(lambda: stats()["rejections"].get("show_replayed", 0) == 4
                      and stats()["rejections"].get("show_forged", 0) == 6, 20), stats()["rejections"]
    final = stats()
    assert [event["nonce"] for event in phone.of("show")] == [first["nonce"]]
    assert final["prompts_shown"] == 1
    assert {name: n for name, n in final["rejections"].items() if name.startswith("show_")} == {
        "show_too_frequent": 1, "show_replayed": 4, "show_forged": 6}


# -- 7. metadata --------------------------------------------------------------------------------


def _float_needles(csv_path, rows: int = 40) -> list[bytes]:
    """Raw sample values as they would appear unencrypted: float64/float32 bytes and decimal text."""
    recording = read_recording_csv(csv_path)
    values = np.concatenate([recording.user_acceleration_g[:rows].ravel(), recording.rotation_rate_radps[:rows].ravel(),
                             (recording.user_acceleration_g[:rows] * -STANDARD_GRAVITY_MPS2).ravel()])
    needles = []
    for value in values:
        if abs(value) < 1e-3:
            continue
        needles += [struct.pack("<d", value), struct.pack("<f", value), repr(float(value))[:9].encode()]
    return needles


def test_an_eavesdropper_learns_no_ids_keys_fields_or_samples(world, procs):
    """A ``**`` subscriber, a ``**`` liveliness subscriber, a ``**`` queryable and gets on the ride's
    keys during a normal ride: no ride id, vehicle id, rider public key, booking id, vehicle public
    key, field name or plaintext sample value in any key or payload; batches are sealed and padded,
    the payloads of all but the stream's first and last (partial: their sequences say so in the clear)
    take at most 2 sizes."""
    capture_path = world.root / "capture.jsonl"
    vehicle = procs.vehicle()
    procs.attacker("capture", f"--out={capture_path}", "--queryable", "--query-kinds=grant,imu", "--query-seconds=15")
    honest = world.rider("honest")
    phone = procs.replay(honest, speed=4, linger_s=2.5)
    grant = _grant_of(phone)
    done = phone.wait_event("done", timeout_s=60)
    wait_honest_stream(vehicle, grant, done["batches_sent"])
    records = read_capture(capture_path)

    from shared_proto.identity import vehicle_key_from_text

    vehicle_public = vehicle_key_from_text(world.vehicle_text)
    rider_public = base64.urlsafe_b64decode(honest.public_text + "=" * (-len(honest.public_text) % 4))
    texts = [world.ride, world.vehicle_id, honest.public_text, "sec-booking", "acceleration", "rotation_rate",
             "IMU_FIELD", "rendezvous/v1/ride/" + world.ride]
    needles = [text.encode() for text in texts]
    needles += [rider_public, vehicle_public.encryption_key_x25519, vehicle_public.signing_key_ed25519,
                base64.b64encode(rider_public)[:40], base64.urlsafe_b64encode(vehicle_public.signing_key_ed25519)[:40]]
    needles += _float_needles(world.csv)
    key_pattern = re.compile(rf"^{re.escape(PREFIX)}/{ride_tag(world.ride)}/(grant|imu|match|show|clock|alive)/(v?[0-9a-f]{{32}}|\*)(\?.*)?$")
    for record in records:
        assert key_pattern.match(record["key"]) or not record["key"].startswith("rendezvous/"), record["key"]
        blob = record["key"].encode() + b"\0" + (record["payload"] or b"")
        for needle in needles:
            assert needle not in blob, (record["kind"], record["key"], needle)

    kinds = {record["kind"] for record in records}
    assert {"put", "token", "reply", "query"} <= kinds, kinds
    batches = [r for r in records if r["kind"] in ("put", "reply") and r["key"].endswith(f"/imu/{grant}")]
    live = [r for r in batches if r["kind"] == "put"]
    assert len({imu_pb2.SealedBatch.FromString(r["payload"]).sequence for r in batches}) >= done["batches_sent"] // 2
    by_sequence = sorted(live, key=lambda r: imu_pb2.SealedBatch.FromString(r["payload"]).sequence)
    sizes = {len(r["payload"]) for r in by_sequence[1:-1]}
    print(f"metadata: {len(records)} records, {len(live)} live batches, payload sizes {sorted({len(r['payload']) for r in live})}")
    # Two sizes: the outer sequence's varint grows by a byte at 128.
    assert len(sizes) <= 2, sorted(sizes)
    for record in batches:
        sealed = imu_pb2.SealedBatch.FromString(record["payload"])
        assert len(sealed.ciphertext) - TAG_BYTES in PADDED_BATCH_BYTES, len(sealed.ciphertext)
        assert b"\0" * 24 not in sealed.ciphertext  # the zero padding travels encrypted
    tokens = {r["key"].rsplit("/", 1)[-1] for r in records if r["kind"] == "token"}
    assert tokens == {grant, "v" + vehicle_tag(world.ride, world.vehicle_id)}, tokens
    probes = [r for r in records if r["kind"] == "query" and f"/clock/{grant}" in r["key"]]
    assert probes and all(r["payload"] and b"\0" * 8 not in r["payload"] for r in probes)


# -- 8. oversized messages ----------------------------------------------------------------------


def test_oversized_puts_are_dropped_in_bounded_memory(world, procs, record_property):
    """A 50 MB put on the honest grant's imu key (Zenoh drops it while reassembling: it never reaches
    the SDK) and a 200 KB put there and on its grant key (``oversized``, dropped unread), each from
    a connection of its own: vehicle RSS within a few MB, the honest stream continues."""
    vehicle = procs.vehicle()
    phone = procs.replay(world.rider("honest"), speed=1.5, linger_s=1.0)
    grant = _grant_of(phone)
    vehicle.wait_status(lambda s: grant in s["held"], timeout_s=20, since=0)
    rss_before = vehicle.rss_mb()
    samples_before = vehicle.status()["held"][grant]["samples"]
    for options in (["--sizes=52428800"], ["--sizes=204800"], ["--sizes=204800", "--kind=grant"]):
        attacker = procs.attacker("oversized", f"--grant={grant}", "--pause-s=0.1", *options)
        assert attacker.wait_event("attacked")["matched"]
        attacker.stop()
    counted = vehicle.wait_status(lambda s: s["rejected"].get("oversized", 0) >= 2, timeout_s=20)
    rss_after = vehicle.rss_mb()
    record_property("vehicle_rss_before_mb", round(rss_before, 1))
    record_property("vehicle_rss_after_mb", round(rss_after, 1))
    print(f"oversized: vehicle RSS {rss_before:.1f} -> {rss_after:.1f} MB ({rss_after - rss_before:+.1f})")
    assert rss_after - rss_before < 6, (rss_before, rss_after)  # the honest ride alone adds 1-2 MB
    assert counted["rejected"] == {"oversized": 2}, counted["rejected"]
    assert counted["held"][grant]["samples"] > samples_before  # it kept streaming meanwhile
    done = phone.wait_event("done", timeout_s=60)
    wait_honest_stream(vehicle, grant, done["batches_sent"])
    check_honest_status(vehicle.status(), grant, done["batches_sent"])


@pytest.mark.xfail(strict=True, reason=(
    "eclipse-zenoh 1.10.2: a receiving session keeps about 16 MB per remote session that delivered two "
    "fragmented messages (over ~64 KB, within the 1 MiB limit or not), also after that session closed; "
    "the oversized message that follows a dropped one is even reassembled past "
    "transport/link/rx/max_message_size. An outsider reconnecting grows the vehicle without bound."))
def test_reconnecting_peers_with_fragmented_puts_grow_vehicle_memory(world, procs, record_property):
    """The brief's 50 MB + 200 KB puts from ONE connection, three connections in turn: RSS must stay
    within a few MB (it grows by about 16-20 MB per connection: a Zenoh 1.10.2 bug, reproduced with plain
    Zenoh outside the SDKs, BENCHMARKS.md "Under attack"; not yet filed upstream, as github.com is unreachable here)."""
    vehicle = procs.vehicle()
    phone = procs.replay(world.rider("honest"), speed=1.0, linger_s=1.0)
    grant = _grant_of(phone)
    vehicle.wait_status(lambda s: grant in s["held"], timeout_s=20, since=0)
    rss_before = vehicle.rss_mb()
    for _ in range(3):
        attacker = procs.attacker("oversized", f"--grant={grant}", "--sizes=52428800,204800", "--pause-s=0.1")
        attacker.stop()
    vehicle.wait_status(lambda s: s["rejected"].get("oversized", 0) >= 3, timeout_s=20)
    rss_after = vehicle.rss_mb()
    record_property("vehicle_rss_growth_mb", round(rss_after - rss_before, 1))
    print(f"reconnecting oversized: vehicle RSS {rss_before:.1f} -> {rss_after:.1f} MB")
    assert rss_after - rss_before < 10, (rss_before, rss_after)


# -- 9. junk under a rider's grant id -----------------------------------------------------------


def test_junk_under_the_honest_grant_id_does_not_block_it(world, procs):
    """The moment the honest phone's token shows, the attacker puts junk "sealed grants" under its grant
    id and serves junk there: the junk is ``foreign``, the real grant is still taken and streams."""
    vehicle = procs.vehicle()
    squatter = procs.attacker("squat", "--puts=3")
    phone = procs.replay(world.rider("honest"), speed=4, linger_s=1.0)
    grant = _grant_of(phone)
    squatter.wait_event("squatted", grant_id=grant, timeout_s=20)
    done = phone.wait_event("done", timeout_s=60)
    wait_honest_stream(vehicle, grant, done["batches_sent"])
    squatted = len(squatter.of("squatted"))  # the phone's grant id and the vehicle's tag (it cannot tell them apart)
    status = vehicle.wait_status(lambda s: s["rejected"].get("foreign", 0) >= 3 * squatted, timeout_s=20)
    check_honest_status(status, grant, done["batches_sent"])
    assert set(status["rejected"]) == {"foreign"}, status["rejected"]
    assert "foreign" in _rejections_by_item(vehicle).get(grant, ()), _rejections_by_item(vehicle)
    order = [r["event"] for r in log_events(vehicle) if r.get("grant", r.get("item")) == grant and r["event"] in ("granted", "rejected")]
    print(f"squat: the vehicle's log for the honest grant id: {order}")


def test_junk_first_then_the_real_grant_on_the_core():
    """The order the network race above cannot force: junk under the grant id strictly before the real
    grant (ReceiverCore directly). The junk is ``foreign``; the real grant is still taken."""
    from phone_sdk.consent import DeviceKey, create_grant
    from rendezvous.v1 import consent_pb2
    from shared_proto.booking import BookingKey

    from vehicle_sdk.receiver.core import ReceiverCore
    from vehicle_sdk.vehicle_keys import VehicleKeys

    ride = random_ride_id()
    vehicle, booking, rider = VehicleKeys.generate("vehicle-1"), BookingKey.generate("booking"), DeviceKey.generate()
    grant = create_grant(rider, ride, vehicle.public_key, booking.issue(ride, rider.public_bytes, "vehicle-1"))
    core = ReceiverCore(vehicle, [booking.public_key])
    core.follow(ride)
    now = time.time_ns()
    real = consent_pb2.ConsentMessage.FromString(grant.consent_message()).sealed_grant
    flipped = real[:40] + bytes([real[40] ^ 1]) + real[41:]
    for junk in (b"\0", bytes(200), real[:-1], flipped):
        message = consent_pb2.ConsentMessage(sealed_grant=junk).SerializeToString()
        assert core.handle_consent(ride, grant.grant_id.hex(), message, now) is None
    assert core.handle_consent(ride, grant.grant_id.hex(), grant.consent_message(), now) == "granted"
    assert core.rejections.counts() == {"foreign": 4}
