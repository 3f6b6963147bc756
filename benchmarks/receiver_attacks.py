"""What three attacks on a live ride cost the vehicle: a flood, silent peers and oversized puts.

    .venv/bin/python benchmarks/receiver_attacks.py [--grants 1000] [--garbage 20000] [--tokens 20]

Each scenario runs once with real processes on loopback, each with its own Zenoh session: the vehicle
(``python -m vehicle_sdk receive``), an honest phone (``python -m phone_sdk replay`` of an 8 s
simulated recording at ``--speed``) and ``tests/security/attacker.py``:

- ``none``: the honest ride alone (the baseline);
- ``flood``: ``--grants`` minted grants (a ticket of the attacker's own booking key) and ``--garbage``
  messages (random bytes, and well-formed envelopes with random insides) on the ride's keys the
  vehicle listens to, sent while the phone streams;
- ``silent``: ``--tokens`` liveliness tokens of random grant ids and queryables on the ride's
  grant/**, imu/** and clock/** that hold every query unanswered, up before the phone starts;
- ``oversized``: one connection puts 50 MB, then 200 KB, on the honest grant's imu key.

It prints one Markdown table: the vehicle's RSS (MB, /proc/PID/status VmRSS) just before the attack
and once it has counted it, the messages refused by reason, the time from the phone's grant to the
first status line that shows it held (the CLI prints one a second: read it to about 1 s), and the
honest samples held against the most the phone's batches can carry (batches_sent x 20; the first and
the last batch may be partial, so up to 38 fewer is intact).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _harness():
    """tests/security/harness.py (the attack suite's process helpers), loaded by path."""
    name = "security_harness_bench"
    spec = importlib.util.spec_from_file_location(name, ROOT / "tests" / "security" / "harness.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _scenario(h, name: str, root: Path, keys: Path, csv: Path, args) -> dict:
    world = h.World.create(root / name, csv, keys_dir=keys)
    procs = h.Processes(world)
    row = {"scenario": name}
    try:
        vehicle = procs.vehicle()
        attacker = None
        if name == "silent":
            attacker = procs.attacker("silent", f"--tokens={args.tokens}")
        rss_before = vehicle.rss_mb()
        phone = procs.replay(world.rider("honest"), speed=args.speed, linger_s=1.0)
        grant_event = phone.wait_event("grant")
        grant = grant_event["grant_id"]
        held = vehicle.wait_status(lambda s: grant in s["held"], timeout_s=30, since=0)
        row["held_after_s"] = held["_t"] - grant_event["_t"]
        if name in ("flood", "oversized", "none"):
            rss_before = vehicle.rss_mb()
        base = h.Vehicle.rejected_total(vehicle.statuses()[-1])
        started = time.monotonic()
        if name == "flood":
            attacker = procs.attacker("flood", f"--vehicle-key={world.vehicle_text}", f"--grants={args.grants}",
                                      f"--garbage={args.garbage}", f"--honest-grant={grant}")
            total = attacker.wait_event("attacked")["total"]
            h.wait_until(lambda: h.Vehicle.rejected_total(vehicle.statuses()[-1]) - base >= total, 120, 0.2)
        elif name == "oversized":
            attacker = procs.attacker("oversized", f"--grant={grant}", "--sizes=52428800,204800", "--pause-s=0.2")
            vehicle.wait_status(lambda s: s["rejected"].get("oversized", 0) >= 1, timeout_s=30)
        row["counted_s"] = time.monotonic() - started if name in ("flood", "oversized") else None
        row["rss_attack"] = vehicle.rss_mb()
        done = phone.wait_event("done", timeout_s=120)
        try:
            h.wait_honest_stream(vehicle, grant, done["batches_sent"], timeout_s=30)
        except AssertionError:
            pass
        final = vehicle.status()
        row.update(
            rss_before=rss_before,
            rss_after=vehicle.rss_mb(),
            rejected=final["rejected"],
            grants_held=h.Vehicle.granted(final),
            samples=final["held"].get(grant, {}).get("samples", 0),
            batches=done["batches_sent"],
            pending_max=max(s["pending_queries"] for s in vehicle.statuses()),
        )
        if attacker is not None and name == "silent":
            attacker.send("report")
            row["silent"] = attacker.wait_event("silent_queries", since=attacker.mark())
        row["intact"] = row["grants_held"] == [grant] and h.stream_bounds(row["batches"])[0] <= row["samples"] <= row["batches"] * 20
    finally:
        procs.close()
    return row


def _table(rows: list[dict]) -> str:
    lines = [
        "| scenario | vehicle RSS before → under attack → after (MB) | refused, by reason | honest grant held after | honest samples held / most possible | grants held | max pending queries |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        refused = ", ".join(f"{reason} {count}" for reason, count in sorted(row["rejected"].items())) or "none"
        total = sum(row["rejected"].values())
        if total:
            refused = f"{total}: {refused}"
        if row.get("counted_s") is not None:
            refused += f" (all counted {row['counted_s']:.1f} s after the attack began)"
        rss = f"{row['rss_before']:.1f} → {row['rss_attack']:.1f} → {row['rss_after']:.1f} ({row['rss_after'] - row['rss_before']:+.1f})"
        samples = f"{row['samples']} / {row['batches'] * 20} ({row['batches']} batches){'' if row['intact'] else ' NOT INTACT'}"
        lines.append(f"| {row['scenario']} | {rss} | {refused} | {row['held_after_s']:.1f} s | {samples} | "
                     f"{len(row['grants_held'])} | {row['pending_max']} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 2)[2],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grants", type=int, default=1000, help="minted grants in the flood (default: %(default)s)")
    parser.add_argument("--garbage", type=int, default=20_000, help="garbage messages in the flood (default: %(default)s)")
    parser.add_argument("--tokens", type=int, default=20, help="silent peers' liveliness tokens (default: %(default)s)")
    parser.add_argument("--speed", type=float, default=2.0, help="replay speed of the honest phone (default: %(default)s)")
    parser.add_argument("--scenarios", default="none,flood,silent,oversized", help="comma-separated (default: %(default)s)")
    parser.add_argument("--keep", type=Path, help="keep the processes' logs in this folder (default: a temporary one)")
    args = parser.parse_args(argv)

    h = _harness()
    with tempfile.TemporaryDirectory(prefix="receiver-attacks-") as scratch:
        root = args.keep or Path(scratch)
        csv = h.simulate_recording(root / "scene", seconds=8.0, seed=1)
        rows = [_scenario(h, name, root, root / "keys", csv, args) for name in args.scenarios.split(",") if name]
    print(_table(rows))
    silent = next((row["silent"] for row in rows if "silent" in row), None)
    if silent:
        print(f"\nsilent peers took and never answered: {silent['grant']} grant, {silent['imu']} history and "
              f"{silent['clock']} clock queries of the vehicle.")
    return 0 if all(row["intact"] for row in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
