"""Issue a private CA and the TLS certificates of a Rendezvous Zenoh deployment.

    python examples/deploy/make_certs.py --out certs --router-host 127.0.0.1 vehicle-7 rider-ride-A

writes ``ca.pem`` (+ ``ca.key``), ``router.pem``/``router.key`` (server certificate for the router's
host names) and ``<name>.pem``/``<name>.key`` for every client name given; the client certificate's
common name is the name, which is what the router's ACL matches (``make_router_config.py``). Keys are
written with mode 0600. For production, use your own PKI; this is for trials and tests.
"""

from __future__ import annotations

import argparse
import datetime
import ipaddress
import os
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(descriptor, "wb") as handle:
        handle.write(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()))


def _certificate(subject: str, key, issuer_name: x509.Name, issuer_key, days: int, *, ca: bool = False, usages=(), hosts=()) -> x509.Certificate:
    now = datetime.datetime.now(datetime.timezone.utc)
    builder = (
        x509.CertificateBuilder()
        .subject_name(_name(subject))
        .issuer_name(issuer_name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True)
    )
    if usages:
        builder = builder.add_extension(x509.ExtendedKeyUsage(list(usages)), critical=False)
    if hosts:
        names = []
        for host in hosts:
            try:
                names.append(x509.IPAddress(ipaddress.ip_address(host)))
            except ValueError:
                names.append(x509.DNSName(host))
        builder = builder.add_extension(x509.SubjectAlternativeName(names), critical=False)
    if ca:
        builder = builder.add_extension(
            x509.KeyUsage(False, False, False, False, False, True, True, False, False), critical=True
        )
    return builder.sign(issuer_key, hashes.SHA256())


def make_certs(out: Path, clients: list[str], router_hosts: list[str], days: int = 30) -> None:
    """Write the CA, the router's server certificate and one client certificate per name into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_cert = _certificate("rendezvous-trial-ca", ca_key, _name("rendezvous-trial-ca"), ca_key, days, ca=True)
    _write_key(out / "ca.key", ca_key)
    (out / "ca.pem").write_bytes(ca_cert.public_bytes(serialization.Encoding.PEM))
    issued = [("router", [ExtendedKeyUsageOID.SERVER_AUTH], router_hosts)]
    issued += [(name, [ExtendedKeyUsageOID.CLIENT_AUTH], []) for name in clients]
    for name, usages, hosts in issued:
        key = ec.generate_private_key(ec.SECP256R1())
        cert = _certificate(name, key, ca_cert.subject, ca_key, days, usages=usages, hosts=hosts)
        _write_key(out / f"{name}.key", key)
        (out / f"{name}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("clients", nargs="*", help="client certificate common names (vehicle ids, rider-<ride>)")
    parser.add_argument("--out", type=Path, default=Path("certs"), help="folder to write (default: %(default)s)")
    parser.add_argument("--router-host", action="append", default=None, help="router host name or IP (repeatable; default 127.0.0.1 and localhost)")
    parser.add_argument("--days", type=int, default=30, help="validity of every certificate (default: %(default)s)")
    args = parser.parse_args(argv)
    make_certs(args.out, args.clients, args.router_host or ["127.0.0.1", "localhost"], args.days)
    print(f"wrote CA, router and {len(args.clients)} client certificates to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
