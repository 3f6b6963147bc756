"""The dashcam computer's service: ``python -m vehicle_sdk run`` driven by a JSON config file.

The service is the live command itself (same code path, same JSON lines on stdout, which systemd's
journal keeps); this file only turns the config into its arguments, so operators edit one file.

    python examples/dashcam/dashcam_service.py --config /etc/rendezvous/dashcam.json [--print-args]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vehicle_sdk.__main__ import main as vehicle_main

# config key → the run command's option; lists repeat the option.
OPTIONS = {
    "keys": "--keys", "booking_keys": "--booking-key", "tombstones": "--tombstones", "rides": "--ride", "rides_file": "--rides-file", "rides_poll_s": "--rides-poll-s",
    "listen": "--listen", "connect": "--connect", "zenoh_config": "--zenoh-config",
    "camera": "--camera", "video": "--video", "recording": "--recording", "models": "--models",
    "precision": "--precision", "detector": "--detector", "detect_every": "--detect-every",
    "pose_every": "--pose-every", "settle_ms": "--settle-ms", "seconds": "--seconds", "results_out": "--results-out",
}
FLAGS = {"allow_missing_models": "--allow-missing-models"}


class ConfigError(ValueError):
    """The config names an unknown key or misses a required one."""


def run_arguments(config: dict) -> list[str]:
    """The ``python -m vehicle_sdk run`` arguments of a config (raises :class:`ConfigError`)."""
    unknown = sorted(set(config) - set(OPTIONS) - set(FLAGS) - {"comment"})
    if unknown:
        raise ConfigError(f"unknown config keys: {', '.join(unknown)}")
    if "keys" not in config:
        raise ConfigError("the config needs 'keys'")
    if not config.get("booking_keys"):
        raise ConfigError("the config needs 'booking_keys': the booking service's public keys (rdzv-booking-v1:...)")
    if "rides" not in config and "rides_file" not in config:
        raise ConfigError("the config needs 'rides_file' (rides booked while running) or 'rides' (fixed)")
    argv = ["run"]
    for key, option in OPTIONS.items():
        value = config.get(key)
        for item in value if isinstance(value, list) else ([] if value is None else [value]):
            argv += [option, str(item)]
    argv += [flag for key, flag in FLAGS.items() if config.get(key)]
    return argv


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, required=True, help="JSON config (see dashcam.json)")
    parser.add_argument("--print-args", action="store_true", help="print the run command it amounts to, and exit")
    args = parser.parse_args(argv)
    try:
        run_argv = run_arguments(json.loads(args.config.read_text()))
    except (OSError, json.JSONDecodeError, ConfigError) as error:
        print(f"dashcam: {args.config}: {error}", file=sys.stderr)
        return 2
    if args.print_args:
        print("python -m vehicle_sdk " + " ".join(run_argv))
        return 0
    return vehicle_main(run_argv)


if __name__ == "__main__":
    sys.exit(main())
