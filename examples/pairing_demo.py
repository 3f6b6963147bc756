"""The Rendezvous demo: a simulated pickup, end to end, on this machine (README's first command).

What it shows: a rider's phone streams its motion, sealed for one vehicle, over Zenoh; the vehicle's
dashcam tracks every person in view and, window after window, decides which of them carries that
phone — or says the rider is not in view — and sends each signed decision back to the phone. Other
people's phones stream for other rides and other vehicles on the same network; this vehicle never
reads them.

What is simulated: the street scene, the people, their phones' IMU and the dashcam video all come
from the project's simulator (training.sim), so every accuracy figure it prints is about simulated
data. What is real: the separate phone processes (phone_sdk replay, real time), the Zenoh sessions on
loopback, the consent grants and encryption, the vehicle's receiver, perception (OpenCV flow,
temporal superpixels, tracking on the scene's recorded detections) and the ONNX encoders in models/.

With ``--standing`` the scene is the hard case a show request is for: everyone stands, the vehicle asks
the rider's phone for a rhythm (the request the simulator recorded), the rider raises the phone on the
beats, bystanders may wave or answer another vehicle, and the vehicle matches the person who moved on the
beats at the phone's reaction time.

    python examples/pairing_demo.py [--people 4] [--seconds 20] [--seed 3] [--out DIR]
    python examples/pairing_demo.py --standing --seconds 16 --seed 7
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import secrets
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from phone_sdk.consent import DeviceKey
from shared_proto.booking import BookingKey, ticket_to_text
from vehicle_sdk.encoders import ModelCardError, ModelsMissingError, default_models_dir
from vehicle_sdk.ensemble import read_models_card
from vehicle_sdk.evaluate_command import NOT_IN_VIEW, Truth, score_folder, seconds_to_first_match
from vehicle_sdk.matching import Decision
from vehicle_sdk.results_file import read_results
from vehicle_sdk.show_requests_file import read_show_requests
from vehicle_sdk.visualize import draw_caption, draw_timeline, write_png

PYTHON = sys.executable
# Below this simulated mean accuracy (N = 2..5) the demo calls the models weak, out loud.
WEAK_ACCURACY = 0.6


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def say(text: str = "") -> None:
    print(text, flush=True)


def choose_rider(truth_path: Path) -> tuple[str, int]:
    """The phone whose carrier stays longest under one track id (the clearest pickup), and that id."""
    document = json.loads(truth_path.read_text())
    best = None
    for device, spans in document.get("carrier_tracks", {}).items():
        for span in spans:
            length = span["last_frame"] - span["first_frame"]
            if best is None or length > best[0]:
                best = (length, device, int(span["id"]))
    if best is None:
        device, track = sorted(document["carriers"].items())[0]
        return device, int(track)
    return best[1], best[2]


def asked_rider(scene: Path) -> tuple[str, int]:
    """The phone the recorded show request went to, and its carrier's track id."""
    (request,) = read_show_requests(scene)
    return request.device, int(json.loads((scene / "truth.json").read_text())["carriers"][request.device])


def describe_models(folder: Path) -> tuple[bool, str]:
    """(usable, one honest sentence about what is in ``folder``)."""
    try:
        card = read_models_card(folder)
    except ModelsMissingError:
        return False, (f"NO MODELS: {folder} holds no exported encoders (python -m training export). The demo "
                       "runs every other part and reports every window 'uncertain': nothing is matched.")
    except ModelCardError as error:
        return False, f"NO USABLE MODELS: {folder}/model_card.json is invalid ({error}); every window will be 'uncertain'."
    accuracy = card["accuracy"].get(card["default_precision"], {}).get("mean_n2_to_n5")
    line = f"models: {folder} ({card['default_precision']}), trained on {card['training'].get('data')}"
    if accuracy is None:
        return True, line + "; the card records no accuracy."
    verdict = "WEAK: expect wrong or undecided windows" if accuracy < WEAK_ACCURACY else "as measured"
    return True, line + f"; simulated test accuracy (mean over N=2..5 candidates) {accuracy:.2f} — {verdict}."


def run_demo(args: argparse.Namespace) -> int:
    say(__doc__.strip().split("\n\n")[0])
    say()
    say("Everything in this scene is SIMULATED (training.sim): people, phones, video and accuracy.")
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="rendezvous-demo-"))
    out.mkdir(parents=True, exist_ok=True)
    models = Path(args.models) if args.models else default_models_dir()
    usable, models_line = describe_models(models)
    say(models_line)

    clock = time.monotonic()
    scene = out / "scene"
    what = "standing people (the vehicle will ask its rider for a gesture)" if args.standing else \
        "people carrying phones"
    say(f"\n[1/4] simulating a {args.seconds:g} s street scene with {args.people} {what} -> {scene}")
    standing = ["--standing", "--rider-answer", "answers"] if args.standing else []
    subprocess.run([PYTHON, "-m", "training.sim", "scene", "--seed", str(args.seed), "--people", str(args.people),
                    "--seconds", str(args.seconds), *standing, "--out", str(scene)], check=True, stdout=subprocess.DEVNULL)
    rider, rider_track = asked_rider(scene) if args.standing else choose_rider(scene / "truth.json")
    devices = sorted(p.stem for p in (scene / "imu").glob("*.csv"))

    say("[2/4] keys: this vehicle and another one; the booking's key; per phone a ride id, a fresh ride key and "
        "the booking's ticket for it")
    keys = out / "vehicle.keys"
    other_keys = out / "other-vehicle.keys"
    vehicle_key = _keygen("demo-vehicle", keys)
    other_key = _keygen("other-vehicle", other_keys)
    # Stands in for the booking backend: it knows its riders and vouches for each one's ride key.
    booking = BookingKey.generate("demo-booking")
    rides = {device: secrets.token_urlsafe(16) for device in devices}
    credentials = {device: _ride_credentials(out, device, rides[device], booking,
                                             "demo-vehicle" if device == rider else "other-vehicle")
                   for device in devices}
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"

    say(f"[3/4] starting the vehicle (listening on {endpoint}) for ride {rides[rider][:6]}… of the rider ({rider})")
    vehicle_cmd = [PYTHON, "-m", "vehicle_sdk", "run", "--keys", str(keys), "--booking-key", booking.public_text,
                   f"--ride={rides[rider]}", "--listen", endpoint,
                   "--recording", str(scene), "--align-to", rider, "--models", str(models), "--allow-missing-models",
                   "--results-out", str(out / "results.jsonl"), "--annotated-out", str(out / "annotated.mp4"),
                   "--timeline-png", str(out / "vehicle_timeline.png"), "--quiet"]
    vehicle = subprocess.Popen(vehicle_cmd, stdout=subprocess.PIPE, stderr=open(out / "vehicle.log", "w"), text=True)
    listening = threading.Event()
    truth = Truth.read(scene)
    reader = threading.Thread(target=_follow_vehicle, args=(vehicle, listening, truth, rider), daemon=True)
    reader.start()
    if not listening.wait(90):
        vehicle.kill()
        say(f"the vehicle did not start; see {out / 'vehicle.log'}")
        return 1

    say(f"[4/4] {len(devices)} phone processes replay their IMU in real time over Zenoh: {rider} for this vehicle, "
        f"{', '.join(d for d in devices if d != rider) or 'no others'} for other rides (another vehicle's key)")
    set_up_s = time.monotonic() - clock
    phones = []
    for device in devices:
        # The rider's phone waits for its vehicle as an app would; the others' vehicles are not here.
        own = ["--vehicle-key", vehicle_key, "--wait-for-vehicle", "20"] if device == rider else ["--vehicle-key", other_key]
        phones.append(subprocess.Popen(
            # --ride=ID: a base64url ride id may start with "-", which argparse would take for an option.
            [PYTHON, "-m", "phone_sdk", "replay", str(scene / "imu" / f"{device}.csv"), f"--ride={rides[device]}",
             *own, *credentials[device], "--connect", endpoint, "--linger", "2", "--no-progress"],
            stdout=open(out / f"phone-{device}.log", "w"), stderr=subprocess.STDOUT))
    say("\ndecision timeline (vehicle side; truth from the simulator, shown for you, unknown to the vehicle):")
    try:
        code = vehicle.wait(timeout=args.seconds + 120)
    except subprocess.TimeoutExpired:
        vehicle.kill()
        code = -1
    reader.join(timeout=5)
    for phone in phones:
        try:
            phone.wait(timeout=15)
        except subprocess.TimeoutExpired:
            phone.terminate()
    if code != 0:
        say(f"the vehicle process ended with {code}; see {out / 'vehicle.log'}")
        return 1
    return _summarise(out, scene, rider, rider_track, truth, usable, set_up_s, time.monotonic() - clock, models_line)


def _ride_credentials(out: Path, device: str, ride_id: str, booking: BookingKey, vehicle_id: str) -> list[str]:
    """A fresh ride key file for ``device`` and the booking's ticket for it, as replay arguments."""
    path = out / f"ride-{device}.key"
    path.unlink(missing_ok=True)
    ride_key = DeviceKey.generate()
    ride_key.save(path)
    ticket = ticket_to_text(booking.issue(ride_id, ride_key.public_bytes, vehicle_id))
    return ["--ride-key", str(path), "--ticket", ticket]


def _keygen(vehicle_id: str, path: Path) -> str:
    done = subprocess.run([PYTHON, "-m", "vehicle_sdk", "keygen", "--vehicle-id", vehicle_id, "--out", str(path), "--force"],
                          check=True, capture_output=True, text=True)
    return next(line for line in done.stdout.split() if line.startswith("rdzv-vehicle-v1:"))


def _follow_vehicle(vehicle: subprocess.Popen, listening: threading.Event, truth: Truth, rider: str) -> None:
    """Print the vehicle's decisions as they come, with the simulator's truth beside them."""
    for line in vehicle.stdout:
        try:
            event = json.loads(line)
        except json.JSONDecodeError:
            continue
        if event.get("event") == "listening":
            listening.set()
        elif event.get("event") == "decision":
            start, end = event["window_frames"]
            probe = read_results_line(event, rider)
            carrier = truth.carrier_in(probe)
            visible = carrier in probe.distances
            named = f"#{event['track_id']}" if event["track_id"] is not None else "—"
            if event["decision"] == Decision.MATCH.value:
                mark = "correct" if event["track_id"] == carrier else "WRONG"
            else:
                mark = ""
            rider_at = f"rider is #{carrier}" if visible else "rider not in view"
            if event.get("crossing"):
                rider_at += f"; #{event['track_id']} crossed another person"
            if event.get("still_phone"):
                rider_at += "; the phone is still"
            distances = " ".join(f"#{t}:{d:.2f}" for t, d in event["distances"].items())
            say(f"  t={event['t_s']:5.1f}s  frames {start:3d}-{end:3d}  {event['decision']:19s} {named:4s} "
                f"p={event['confidence']:.2f}  {mark:7s} ({rider_at}; {event['latency_ms']:.0f} ms after window)  {distances}")
            if event.get("asked"):
                beats = ", ".join(f"{b / 1000:.1f}" for b in event["asked"]["beats_ms"])
                say(f"           -> asked the phone to raise it on the beats {beats} s ({event['asked']['because']})")
            if event.get("answer"):
                answer = event["answer"]
                who = f"#{answer['track_id']} moved on the beats" if answer["track_id"] is not None else "nobody in view matched it"
                say(f"           <- answer: the phone {'followed' if answer['phone_followed'] else 'did not follow'} "
                    f"the rhythm (fit {answer['phone_score']:.2f}, {answer['phone_lag_s']:.1f} s reaction); {who}")


def read_results_line(event: dict, device: str):
    """A decision line as a WindowResult of ``device`` (for looking up the truth of its window)."""
    from vehicle_sdk.results_file import WindowResult

    return WindowResult(device, event["window_frames"][0], event["window_frames"][1], Decision(event["decision"]),
                        event["track_id"], None, event["confidence"], {int(t): d for t, d in event["distances"].items()})


def _summarise(out: Path, scene: Path, rider: str, rider_track: int, truth: Truth, usable: bool,
               set_up_s: float, total_s: float, models_line: str) -> int:
    results = [dataclasses.replace(r, device=rider) for r in read_results(out / "results.jsonl")]
    score = score_folder(results, truth)
    fps = float(json.loads((scene / "scene.json").read_text())["fps"])
    first = seconds_to_first_match(results, truth, fps).get(rider)
    frame_count = sum(1 for _ in open(scene / "frames.csv")) - 1
    timeline = draw_timeline({f"rider {rider}": results}, frame_count, carriers={f"rider {rider}": rider_track})
    panels = [timeline]
    snapshot = _snapshot(out / "annotated.mp4", results, truth)
    if snapshot is not None:
        width = timeline.shape[1]
        panels.append(cv2.resize(snapshot, (width, int(snapshot.shape[0] * width / snapshot.shape[1]))))
    write_png(out / "summary.png", np.vstack(panels))
    counts = {d.value: sum(r.decision is d for r in results) for d in Decision}
    say("\nsummary (SIMULATED scene):")
    say(f"  windows decided: {len(results)}  " + ", ".join(f"{k}: {v}" for k, v in counts.items()))
    if usable:
        say(f"  match decisions naming the rider: {score.correct_match_decisions} of {score.match_decisions}; "
            f"match while the rider was out of view: {score.false_matches_when_absent} of "
            f"{score.carrier_absent_windows} windows")
        say(f"  nearest candidate was the rider in {sum(score.correct.values())} of {sum(score.total.values())} "
            "windows with the rider among 2 or more people")
        say(f"  rider in view to first correct match: {'never, in this run' if first is None else f'{first:.1f} s'}")
        say("  (the vehicle says 'match' only once its evidence reaches the threshold fitted on validation scenes to"
            " keep matches 95 % right and rare with the rider absent; before that it names the nearest person as"
            " 'uncertain', or says 'not_visible' while everyone's distance says the rider is not among them; a person"
            " whose box crossed another's in the window stays 'uncertain' however sure, as the tracker may have swapped"
            " the two, and so does every window in which the phone is still among several people)")
    say(f"  {models_line}")
    if not usable:
        say("  no matching happened (no models): the phones, Zenoh, consent, receiver and perception ran end to end.")
    say(f"  set-up {set_up_s:.0f} s, whole demo {total_s:.0f} s")
    say(f"outputs in {out}: annotated.mp4 (boxes, ids, distances, the vehicle's pick), summary.png, results.jsonl, "
        "vehicle.log, phone-*.log")
    return 0


def _snapshot(video: Path, results, truth: Truth) -> np.ndarray | None:
    """The annotated frame at the end of the first correct match (else of the last window)."""
    if not results or not video.is_file():
        return None
    hit = next((r for r in results if r.decision is Decision.MATCH and r.track_id == truth.carrier_in(r)), results[-1])
    capture = cv2.VideoCapture(str(video))
    capture.set(cv2.CAP_PROP_POS_FRAMES, hit.window_end_frame + 1)
    ok, image = capture.read()
    capture.release()
    if not ok:
        return None
    carrier = truth.carrier_in(hit)
    rider = f"track #{carrier}" if carrier not in (None, NOT_IN_VIEW) else "out of view"
    return draw_caption(image, f"simulator truth (unknown to the vehicle): the rider is {rider}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--people", type=int, default=4, help="people in the scene, each with a phone")
    parser.add_argument("--seconds", type=float, default=20.0, help="scene length")
    parser.add_argument("--seed", type=int, default=3, help="the simulator's seed")
    parser.add_argument("--out", help="folder for the scene and outputs (default: a new temporary folder)")
    parser.add_argument("--models", help="models folder (default: models/)")
    parser.add_argument("--standing", action="store_true",
                        help="everyone stands; the vehicle asks the rider for a gesture and matches who answers")
    return run_demo(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
