"""Render a zenohd-style router config: TLS with client certificates (mTLS) and an ACL that lets
each vehicle, and each ride's rider, see only the keys of its own rides (under each ride's tag).

    python examples/deploy/make_router_config.py --listen tls/0.0.0.0:7447 --certs certs \\
        --assign vehicle-7=ride-A --assign vehicle-9=ride-B > router.json5

Subjects are matched by certificate common name: a vehicle's certificate carries its ``vehicle_id``,
a rider's the name ``rider-<ride_id>`` (issued by the booking with the ride, see ``make_certs.py``).
Zenoh ACLs are static: when rides change, the booking re-renders the config and restarts the router
(or runs one router per pickup zone). Time-limited, per-field consent is enforced by the SDKs, not here.
The same file works for ``zenohd -c router.json5`` and for ``run_router.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from shared_proto.zenoh_config import MAX_ZENOH_MESSAGE_BYTES
from shared_proto.keys import PREFIX, check_id, ride_tag

# Everything the SDKs do on their ride's keys: pub/sub, queries and replies, liveliness.
RIDE_MESSAGES = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
]


def router_config(listen: list[str], certs: Path, assignments: dict[str, list[str]], lease_ms: int = 2000) -> dict:
    """The router's config as a dict: ``assignments`` maps a vehicle id to the ride ids it serves."""
    rides = sorted({ride for ride_ids in assignments.values() for ride in ride_ids})
    for vehicle_id, ride_ids in assignments.items():
        check_id(vehicle_id, "vehicle id")
        for ride_id in ride_ids:
            check_id(ride_id, "ride id")
    rules = [
        {
            "id": f"ride-{ride}",
            "messages": RIDE_MESSAGES,
            "flows": ["ingress", "egress"],
            "permission": "allow",
            "key_exprs": [f"{PREFIX}/{ride_tag(ride)}/**"],
        }
        for ride in rides
    ]
    subjects = [{"id": vehicle_id, "cert_common_names": [vehicle_id]} for vehicle_id in sorted(assignments)]
    subjects += [{"id": f"rider-{ride}", "cert_common_names": [f"rider-{ride}"]} for ride in rides]
    policies = [
        {
            "id": f"ride-{ride}",
            "rules": [f"ride-{ride}"],
            "subjects": [f"rider-{ride}"] + sorted(v for v, ride_ids in assignments.items() if ride in ride_ids),
        }
        for ride in rides
    ]
    return {
        "mode": "router",
        "listen": {"endpoints": listen},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {
            "unicast": {"open_timeout": 1000},
            "link": {
                "tx": {"lease": lease_ms},
                # A message far over the protocol's limit is never reassembled in the router's memory.
                "rx": {"max_message_size": MAX_ZENOH_MESSAGE_BYTES},
                "tls": {
                    "root_ca_certificate": str(certs / "ca.pem"),
                    "listen_certificate": str(certs / "router.pem"),
                    "listen_private_key": str(certs / "router.key"),
                    "enable_mtls": True,
                },
            },
        },
        "access_control": {
            "enabled": True,
            "default_permission": "deny",
            "rules": rules,
            "subjects": subjects,
            "policies": policies,
        },
    }


def client_config(connect: list[str], certs: Path, name: str, lease_ms: int = 2000) -> dict:
    """A vehicle's or rider's client config for the router (its certificate is ``certs/<name>.pem``)."""
    return {
        "mode": "client",
        "connect": {"endpoints": connect, "timeout_ms": 3000, "exit_on_failure": True},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {
            "unicast": {"open_timeout": 1000},
            "link": {
                "tx": {"lease": lease_ms},
                "tls": {
                    "root_ca_certificate": str(certs / "ca.pem"),
                    "connect_certificate": str(certs / f"{name}.pem"),
                    "connect_private_key": str(certs / f"{name}.key"),
                    "enable_mtls": True,
                    "verify_name_on_connect": True,
                },
            },
        },
    }


def render(config: dict, title: str) -> str:
    """JSON5 text (JSON is JSON5) with a comment saying what made it."""
    return f"// {title}\n// Rendered by examples/deploy/make_router_config.py; edit the assignments there, not here.\n" + json.dumps(config, indent=2) + "\n"


def _assignments(pairs: list[str]) -> dict[str, list[str]]:
    assignments: dict[str, list[str]] = {}
    for pair in pairs:
        vehicle_id, _, ride_id = pair.partition("=")
        if not ride_id:
            raise SystemExit(f"--assign takes VEHICLE=RIDE, got {pair!r}")
        assignments.setdefault(vehicle_id, []).append(ride_id)
    return assignments


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--listen", action="append", default=None, help="router endpoint (default tls/0.0.0.0:7447)")
    parser.add_argument("--certs", type=Path, default=Path("certs"), help="folder of make_certs.py (default: %(default)s)")
    parser.add_argument("--assign", action="append", default=[], metavar="VEHICLE=RIDE", help="repeatable")
    parser.add_argument("--client", metavar="NAME", help="render NAME's client config instead of the router's")
    parser.add_argument("--connect", action="append", default=None, help="for --client: router endpoint")
    args = parser.parse_args(argv)
    if args.client:
        config = client_config(args.connect or ["tls/127.0.0.1:7447"], args.certs, args.client)
        sys.stdout.write(render(config, f"Zenoh client config of {args.client} (mTLS to the router)"))
    else:
        config = router_config(args.listen or ["tls/0.0.0.0:7447"], args.certs, _assignments(args.assign))
        sys.stdout.write(render(config, "Rendezvous router: mTLS, ACL by certificate common name, one rule per ride"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
