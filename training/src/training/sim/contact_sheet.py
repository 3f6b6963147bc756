"""A contact sheet of a recording folder: evenly spaced frames in a grid, boxes and ids drawn on.

Carriers (truth.json) are boxed in red with their device name; everyone else in green.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
from vehicle_sdk.perception.recording import Recording


def contact_sheet(folder: str | Path, out_png: str | Path, tiles: int = 8, columns: int = 4) -> Path:
    """Write a PNG of ``tiles`` frames of the recording at ``folder``; returns its path."""
    recording = Recording.open(folder)
    truth_path = Path(folder) / "truth.json"
    carrier_of: dict[int, str] = {}
    if truth_path.is_file():
        truth = json.loads(truth_path.read_text())
        for device, spans in truth.get("carrier_tracks", {}).items():
            for span in spans:
                carrier_of[int(span["id"])] = device
    wanted = set(np.linspace(0, recording.frame_count - 1, tiles).round().astype(int).tolist())
    images = []
    for frame in recording.frames():
        if frame.index not in wanted:
            continue
        image = frame.image_bgr.copy()
        found = (recording.detections or {}).get(frame.index)
        if found is not None:
            for (x0, y0, x1, y1), track in zip(found.xyxy_px.astype(int), found.track_id):
                device = carrier_of.get(int(track))
                colour = (40, 40, 230) if device else (60, 200, 60)
                cv2.rectangle(image, (x0, y0), (x1, y1), colour, 1)
                label = f"{track}" + (f" {device}" if device else "")
                cv2.putText(image, label, (x0, max(y0 - 3, 10)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv2.LINE_AA)
        cv2.putText(image, f"frame {frame.index}", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        images.append(image)
    if not images:
        raise ValueError(f"{folder} has no readable frames")
    while len(images) % columns:
        images.append(np.zeros_like(images[0]))
    rows = [np.hstack(images[i : i + columns]) for i in range(0, len(images), columns)]
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), np.vstack(rows))
    return out
