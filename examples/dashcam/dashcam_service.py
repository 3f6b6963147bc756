"""The dashcam computer's service, written on ``vehicle_sdk.Vehicle``: one JSON config, one camera, the rides a
booking agent keeps in a file, and one JSON line per event on stdout (systemd's journal keeps them).

    python examples/dashcam/dashcam_service.py --config /etc/rendezvous/dashcam.json [--check]

This is what an integrator writes around the SDK (docs/vehicle_sdk.md): map the config onto ``VehicleOptions``,
make the vehicle, feed it the camera's frames. The vehicle does the rest: it follows the rides file, decides every
stride for each phone that granted it its IMU, publishes each decision to the phone, deletes what it held of a
rider when the rider revokes, the grant expires or the rendezvous is done. SIGTERM and Ctrl-C stop it cleanly.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from dataclasses import asdict
from pathlib import Path
from typing import Iterator

from vehicle_sdk import (CameraSource, DeletionReason, Frame, FrameSourceError, FrontEndConfig, GrantId,
                         LiveDecision, ModelCardError, ModelsMissingError, RidesCallback, RidesChange, Vehicle,
                         VehicleOptions, VideoFileSource)
from vehicle_sdk.live import paced

REQUIRED = ("keys", "booking_keys")
OPTIONAL = ("tombstones", "rides", "rides_file", "rides_poll_s", "listen", "connect", "zenoh_config", "camera",
            "video", "models", "precision", "detector", "detect_every", "pose_every", "settle_ms", "seconds",
            "allow_missing_models", "comment")


class ConfigError(ValueError):
    """The config names an unknown key, misses a required one, or has a value of the wrong kind."""


def _line(event: str, **fields: object) -> None:
    print(json.dumps({"event": event, **fields}), flush=True)


def _on_decision(decision: LiveDecision) -> None:
    _line("decision", device=decision.device, decision=decision.decision.value, track_id=decision.track_id,
          box_px=decision.box_px, confidence=round(decision.confidence, 3),
          latency_ms=round(decision.latency_s * 1e3, 1), published=decision.published)


def _on_deleted(ride_id: str, grant_id: GrantId, reason: DeletionReason) -> None:
    _line("deleted", ride_id=ride_id, grant=grant_id.hex(), reason=reason.value)


def vehicle_options(config: dict, on_rides: RidesCallback | None = None) -> VehicleOptions:
    """The :class:`VehicleOptions` of a service config (raises :class:`ConfigError`; the options' own checks
    raise ValueError)."""
    unknown = sorted(set(config) - set(REQUIRED) - set(OPTIONAL))
    if unknown:
        raise ConfigError(f"unknown config keys: {', '.join(unknown)}")
    missing = [key for key in REQUIRED if not config.get(key)]
    if missing:
        raise ConfigError(f"the config needs {', '.join(repr(k) for k in missing)} (booking_keys: the booking "
                          "service's public keys, rdzv-booking-v1:...)")
    if "rides" not in config and "rides_file" not in config:
        raise ConfigError("the config needs 'rides_file' (rides booked while running) or 'rides' (fixed)")
    if "camera" in config and "video" in config:
        raise ConfigError("give 'camera' or 'video', not both")
    defaults = FrontEndConfig()
    front_end = FrontEndConfig(detector=config.get("detector", defaults.detector),
                               detect_every=int(config.get("detect_every", defaults.detect_every)),
                               pose_every=int(config.get("pose_every", defaults.pose_every)))
    return VehicleOptions(
        key_file=config["keys"], booking_keys=tuple(config["booking_keys"]), tombstones_file=config.get("tombstones"),
        rides=tuple(config.get("rides", ())), rides_file=config.get("rides_file"),
        rides_poll_s=float(config.get("rides_poll_s", 1.0)), listen_endpoints=tuple(config.get("listen", ())),
        connect_endpoints=tuple(config.get("connect", ())), zenoh_config_file=config.get("zenoh_config"),
        models=config.get("models"), precision=config.get("precision"),
        allow_missing_models=bool(config.get("allow_missing_models", False)), front_end=front_end,
        settle_ms=float(config.get("settle_ms", 500.0)), on_decision=_on_decision, on_deleted=_on_deleted,
        on_rides=on_rides)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, required=True, help="JSON config (see dashcam.json)")
    parser.add_argument("--check", action="store_true", help="check the config and print its options, then exit")
    args = parser.parse_args(argv)
    try:
        config = json.loads(args.config.read_text())
        if not isinstance(config, dict):
            raise ConfigError("the config is not a JSON object")
        options = vehicle_options(config, on_rides=lambda change: _on_rides(vehicle, change))
    except (OSError, json.JSONDecodeError, ConfigError, ValueError, TypeError) as error:
        print(f"dashcam: {args.config}: {error}", file=sys.stderr)
        return 2
    if args.check:
        print(json.dumps({"key_file": str(options.key_file), "booking_keys": options.booking_keys,
                          "rides": options.rides, "rides_file": options.rides_file and str(options.rides_file),
                          "listen": options.listen_endpoints, "models": options.models and str(options.models),
                          "front_end": asdict(options.front_end),
                          "source": config.get("video", config.get("camera", "0"))}, indent=2))
        return 0
    try:
        vehicle = Vehicle.create_from_options(options)
        source, frames = _frames(config)
    except (ModelsMissingError, ModelCardError) as error:
        print(f"dashcam: {error}", file=sys.stderr)
        return 3
    except (FrameSourceError, ValueError, OSError, RuntimeError) as error:
        print(f"dashcam: {error}", file=sys.stderr)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    started = time.monotonic()
    with vehicle, source:
        _line("started", models=vehicle.describe_models(), calibrated=vehicle.calibrated,
              endpoints=list(options.listen_endpoints))
        for frame in frames:
            if stop.is_set() or ("seconds" in config and time.monotonic() - started > float(config["seconds"])):
                break
            vehicle.process(frame)
        if not stop.is_set():
            vehicle.finish()
        _line("done", frames=vehicle.frames_processed, decisions=len(vehicle.decisions),
              rejected=vehicle.rejection_counts())
    return 0


def _frames(config: dict) -> tuple[CameraSource | VideoFileSource, Iterator[Frame]]:
    """The camera (a device index or a GStreamer/URL string), or for a bench test a video file played in real time."""
    if "video" in config:
        video = VideoFileSource(config["video"])
        return video, paced(video, time.time_ns())
    device = str(config.get("camera", "0"))
    camera = CameraSource(int(device) if device.isdigit() else device)
    return camera, iter(camera)


def _on_rides(vehicle: Vehicle, change: RidesChange) -> None:
    _line("rides", followed=list(change.added), unfollowed=list(change.removed), now=sorted(vehicle.rides()),
          invalid_lines=list(change.invalid_lines), error=change.error)


if __name__ == "__main__":
    sys.exit(main())
