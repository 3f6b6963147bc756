"""Pictures of the front end's output: boxes, track ids, shoulders and superpixel boundaries on a frame."""

from __future__ import annotations

import cv2
import numpy as np

from vehicle_sdk.perception.pipeline import FrameResult


def track_colour(track_id: int) -> tuple[int, int, int]:
    """A stable, distinct BGR colour per track id."""
    hue = (track_id * 47) % 180
    bgr = cv2.cvtColor(np.uint8([[[hue, 220, 255]]]), cv2.COLOR_HSV2BGR)[0, 0]
    return int(bgr[0]), int(bgr[1]), int(bgr[2])


def draw_superpixel_boundaries(image: np.ndarray, xyxy: np.ndarray, labels: np.ndarray, colour: tuple[int, int, int]) -> None:
    """In place: the boundaries of a track's superpixel grid ``labels`` [h, w], stretched over box ``xyxy``."""
    height, width = image.shape[:2]
    x0, y0, x1, y1 = np.round(xyxy).astype(int)
    box_w, box_h = x1 - x0, y1 - y0
    if box_w < 2 or box_h < 2:
        return
    grid = cv2.resize(labels.astype(np.int32), (box_w, box_h), interpolation=cv2.INTER_NEAREST)
    edge = np.zeros_like(grid, bool)
    edge[:, 1:] |= grid[:, 1:] != grid[:, :-1]
    edge[1:, :] |= grid[1:, :] != grid[:-1, :]
    ys, xs = np.nonzero(edge)
    xs, ys = xs + x0, ys + y0
    inside = (xs >= 0) & (xs < width) & (ys >= 0) & (ys < height)
    image[ys[inside], xs[inside]] = (0.4 * image[ys[inside], xs[inside]] + 0.6 * np.array(colour)).astype(np.uint8)


def draw_front_end(result: FrameResult) -> np.ndarray:
    """BGR copy of the result's working-size frame with every track drawn."""
    image = result.image_bgr.copy()
    for row, track in enumerate(result.tracks.track_id):
        track = int(track)
        colour = track_colour(track)
        xyxy = result.tracks.xyxy_px[row]
        labels = result.superpixels.labels.get(track)
        if labels is not None:
            draw_superpixel_boundaries(image, xyxy, labels, colour)
        x0, y0, x1, y1 = np.round(xyxy).astype(int)
        cv2.rectangle(image, (x0, y0), (x1, y1), colour, 2)
        cv2.putText(image, f"id {track}", (x0 + 2, max(y0 - 5, 12)), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv2.LINE_AA)
        for side, (x, y, confidence) in enumerate(result.tracks.shoulders_px[row]):
            if confidence > 0:
                centre = (int(round(x)), int(round(y)))
                cv2.circle(image, centre, 5, (255, 255, 255), -1, cv2.LINE_AA)
                cv2.circle(image, centre, 4, (0, 0, 255) if side == 0 else (255, 0, 0), -1, cv2.LINE_AA)
    cv2.putText(image, f"frame {result.frame_index}  people {len(result.tracks)}", (8, image.shape[0] - 10),
                cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return image
