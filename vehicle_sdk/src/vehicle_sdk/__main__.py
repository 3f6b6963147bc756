"""``python -m vehicle_sdk <command>``: a thin dispatcher; each command lives in its own module,
which exposes ``register(subparsers)`` and sets ``run`` on its parser's defaults."""

from __future__ import annotations

import argparse
import importlib
import sys

COMMAND_MODULES = (
    "vehicle_sdk.receiver.cli",
    "vehicle_sdk.perception.features_command",
    "vehicle_sdk.locate",
    "vehicle_sdk.evaluate_command",
    "vehicle_sdk.run_command",
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vehicle_sdk", description="Rendezvous vehicle SDK commands.")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    args = parser.parse_args(argv)
    return int(args.run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
