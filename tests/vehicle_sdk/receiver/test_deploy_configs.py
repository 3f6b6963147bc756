from shared_proto.grant_id import GrantId
"""examples/deploy: a router (the Python wheel in router mode, its own process) with mTLS and the
rendered ACL; each vehicle sees its own ride's keys and nothing of the others, and a client without a
certificate cannot connect at all."""

import importlib.util
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import zenoh
from phone_sdk.consent import DeviceKey
from phone_sdk.sender import PhoneSender, PhoneSenderOptions
from shared_proto.batch import BATCH_SAMPLES
from shared_proto.keys import PREFIX, grant_key, imu_key, ride_tag

from vehicle_sdk.receiver import VehicleReceiver, VehicleReceiverOptions

pytestmark = pytest.mark.slow
# Every wait ends as soon as its condition holds; the limit only bounds a hang on a loaded machine.
DEADLINE_S = 30.0
DEPLOY = Path(__file__).resolve().parents[3] / "examples" / "deploy"


def _module(name):
    spec = importlib.util.spec_from_file_location(name, DEPLOY / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


make_certs = _module("make_certs")
make_router_config = _module("make_router_config")


def test_the_committed_examples_are_what_the_script_renders():
    assignments = {"vehicle-7": ["ride-A"], "vehicle-9": ["ride-B"]}
    certs = Path("certs")
    expected = {
        "router.json5": make_router_config.render(
            make_router_config.router_config(["tls/0.0.0.0:7447"], certs, assignments),
            "Rendezvous router: mTLS, ACL by certificate common name, one rule per ride",
        ),
        "vehicle-7.json5": make_router_config.render(
            make_router_config.client_config(["tls/127.0.0.1:7447"], certs, "vehicle-7"),
            "Zenoh client config of vehicle-7 (mTLS to the router)",
        ),
    }
    for name, text in expected.items():
        assert (DEPLOY / name).read_text() == text, name


def _write(path, config, title="test"):
    path.write_text(make_router_config.render(config, title))
    return path


@pytest.fixture
def deployment(tmp_path, net):
    certs = tmp_path / "certs"
    names = ["vehicle-7", "vehicle-9", "rider-ride-A", "rider-ride-B"]
    make_certs.make_certs(certs, names, ["127.0.0.1", "localhost"], days=1)
    endpoint = f"tls/127.0.0.1:{net.free_port()}"
    assignments = {"vehicle-7": ["ride-A"], "vehicle-9": ["ride-B"]}
    router_file = _write(tmp_path / "router.json5", make_router_config.router_config([endpoint], certs, assignments))
    router = subprocess.Popen(
        [sys.executable, str(DEPLOY / "run_router.py"), str(router_file)], stdout=subprocess.PIPE, text=True
    )
    assert "up" in router.stdout.readline()
    clients = {
        name: _write(tmp_path / f"{name}.json5", make_router_config.client_config([endpoint], certs, name))
        for name in names
    }
    yield endpoint, certs, clients
    router.terminate()
    # Closing the TLS router's session took over 10 s once on the loaded 2-core machine (the whole suite and
    # two other jobs beside it), and once over 60 s (1 run in about 20 of these three Zenoh files in a row):
    # a hang of the router's own shutdown, which these tests do not examine. It is bounded, reported, killed.
    try:
        router.wait(timeout=60)
    except subprocess.TimeoutExpired:
        router.kill()
        router.wait(timeout=10)
        warnings.warn("the router did not stop within 60 s of SIGTERM and was killed", RuntimeWarning, stacklevel=1)


def test_a_vehicle_sees_only_its_rides_keys(deployment, wire, net, vehicle, other_vehicle):
    endpoint, certs, clients = deployment
    rider_a = zenoh.open(zenoh.Config.from_file(str(clients["rider-ride-A"])))
    rider_b = zenoh.open(zenoh.Config.from_file(str(clients["rider-ride-B"])))
    spy_9 = zenoh.open(zenoh.Config.from_file(str(clients["vehicle-9"])))
    seen_by_9 = []
    spy_9.declare_subscriber(f"{PREFIX}/{ride_tag('ride-A')}/**", lambda sample: seen_by_9.append(sample))
    own_b = []
    spy_9.declare_subscriber(f"{PREFIX}/{ride_tag('ride-B')}/**", lambda sample: own_b.append(sample))

    now = time.time_ns()
    grant_a = wire.make_grant(vehicle.public_key, "ride-A", not_before_utc_ns=now - now % wire.PERIOD_NS)
    rider_a.declare_queryable(
        grant_key("ride-A", grant_a.grant_id), lambda q: q.reply(grant_key("ride-A", grant_a.grant_id), grant_a.consent_message)
    )
    options = VehicleReceiverOptions(keys=vehicle, booking_keys=wire.BOOKING_KEYS, rides=("ride-A",),
                                     zenoh_config_file=clients["vehicle-7"])
    with VehicleReceiver(options) as receiver:
        assert net.wait_until(lambda: receiver.grants("ride-A") == [GrantId(grant_a.grant_id)], DEADLINE_S), \
            "grant fetched through the router"
        # Vehicle-9 may not write into ride A either (from a second session of its own: a session's puts reach
        # its own subscribers locally): its junk never reaches vehicle-7, nothing is refused below.
        intruder_9 = zenoh.open(zenoh.Config.from_file(str(clients["vehicle-9"])))
        intruder_9.put(grant_key("ride-A", bytes(16)), b"junk from vehicle-9")
        intruder_9.put(imu_key("ride-A", grant_a.grant_id), b"junk from vehicle-9")
        publisher = rider_a.declare_publisher(imu_key("ride-A", grant_a.grant_id))
        assert net.wait_until(lambda: publisher.matching_status.matching, DEADLINE_S)
        for first in range(0, 100, 10):
            publisher.put(grant_a.batch(first))
            rider_b.put(imu_key("ride-B", bytes(16)), b"ride B traffic")
        held = lambda: len(receiver.core.buffered_samples("ride-A", grant_a.grant_id)[0])
        assert net.wait_until(lambda: held() == 100, DEADLINE_S)
        assert net.wait_until(lambda: len(own_b) == 10, DEADLINE_S), "vehicle-9 does get its own ride"
        assert seen_by_9 == [], "vehicle-9 saw ride A's keys"
        assert receiver.rejection_counts() == {}
    for session in (rider_a, rider_b, spy_9, intruder_9):
        session.close()


def test_the_phone_sdk_streams_to_its_vehicle_through_the_tls_router(deployment, wire, net, vehicle):
    """The product path: phone_sdk's sender with the rider's client config (mTLS, ACL for ride A) and the
    vehicle's receiver with its own, both through the router; the grant and the stream arrive."""
    endpoint, certs, clients = deployment
    options = VehicleReceiverOptions(keys=vehicle, booking_keys=wire.BOOKING_KEYS, rides=("ride-A",),
                                     zenoh_config_file=clients["vehicle-7"])
    ride_key = DeviceKey.generate()  # the rider's key for this ride, which the booking's ticket names
    ticket = wire.BOOKING.issue("ride-A", ride_key.public_bytes, vehicle.vehicle_id)
    with VehicleReceiver(options) as receiver:
        phone_options = PhoneSenderOptions(ride_id="ride-A", vehicle_key=vehicle.public_text, device_key=ride_key,
                                           ticket=ticket, mode=None, zenoh_config_file=clients["rider-ride-A"])
        with PhoneSender(phone_options) as phone:
            # 2 s of walking-like motion at 100 Hz, delivered as Core Motion would: 20 samples every 0.2 s.
            for _ in range(10):
                time.sleep(0.2)
                seconds_since_boot = time.monotonic() - 0.2 + np.arange(1, 21) * 0.01
                walking = np.sin(2 * np.pi * 1.9 * seconds_since_boot)[:, None] * np.array([0.1, 0.2, 0.15])
                phone.push_core_motion(seconds_since_boot, walking, 2 * walking)
            grant_id = GrantId.of(phone.grant.grant_id)
            assert net.wait_until(lambda: receiver.grants("ride-A") == [grant_id], DEADLINE_S), "grant through the router"
            # The phone's pipeline holds its newest samples back (filter, whole batches): most of the 2 s arrive.
            assert net.wait_until(lambda: len(receiver.core.buffered_samples("ride-A", grant_id)[0]) >= 150, DEADLINE_S)
            assert phone.stats.batches_sent >= 200 // BATCH_SAMPLES - 1 and not phone.stats.rejections
        assert receiver.rejection_counts() == {}


def test_a_client_without_a_certificate_is_refused(deployment, tmp_path):
    endpoint, certs, _ = deployment
    config = make_router_config.client_config([endpoint], certs, "nobody")
    del config["transport"]["link"]["tls"]["connect_certificate"], config["transport"]["link"]["tls"]["connect_private_key"]
    with pytest.raises(zenoh.ZError):
        zenoh.open(zenoh.Config.from_file(str(_write(tmp_path / "nobody.json5", config))))
