"""Run a Zenoh router from a config file with the Python wheel (a stand-in for ``zenohd -c FILE``,
which is on crates.io, not PyPI, and takes long to build). Stops cleanly on Ctrl-C or SIGTERM.

    python examples/deploy/run_router.py router.json5
"""

from __future__ import annotations

import argparse
import signal
import threading

import zenoh


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("config", help="Zenoh JSON5 config with mode router")
    args = parser.parse_args(argv)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    session = zenoh.open(zenoh.Config.from_file(args.config))
    print(f"router {session.zid()} up", flush=True)
    stop.wait()
    session.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
