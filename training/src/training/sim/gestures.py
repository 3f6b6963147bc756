"""Raised hands in the studio world: riders answering a show request, bystanders waving or answering another.

A show request (docs/protocol.md, "Show requests") asks a rider to raise the phone on each beat of a rhythm
(:func:`vehicle_sdk.gesture.random_rhythm`). Here a person's right hand is raised by a weight in [0, 1] over
time (:func:`training.sim.skeleton.articulate`'s ``raise_right``), and the phone held in front follows the
hand, so the IMU and the video both show what the person did. What people do (:data:`ANSWERS`):

- the rider ``answers`` after a human reaction time (0.5–3 s), each beat a raise and lower of 0.6–0.9 s with a
  timing error of ±80 ms; or answers ``partly`` (one beat missed, a weaker raise), ``late`` (3.5–5 s after
  the start: past what the vehicle searches), or not at all (``none``);
- a bystander ``waves`` (the hand swung 7–17 cm at 1–2 Hz for 2–5 s), ``raises`` the phone once to look at it, or
  ``answers another`` vehicle's request (a rhythm of its own at its own time), or does nothing (``none``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from vehicle_sdk.gesture import MAX_LAG_S, random_rhythm

ANSWERS = ("answers", "partly", "late", "none", "waves", "raises", "answers_another")
RIDER_ANSWERS = {"answers": 0.7, "partly": 0.1, "late": 0.1, "none": 0.1}
BYSTANDER_ANSWERS = {"none": 0.45, "waves": 0.25, "raises": 0.15, "answers_another": 0.15}


@dataclass(frozen=True)
class GestureAnswer:
    """What one person does with their right hand.

    Attributes:
        kind: one of :data:`ANSWERS`.
        beats_s: when each raise peaks, seconds since the scene's start (empty for ``none``).
        raise_s: how long each raise and lower takes, seconds.
        amplitude: the raise's weight at its peak, in (0, 1].
        wave_hz: the steady waving rate (``waves`` only), else 0.
        wave_span_s: (start, end) of the wave, seconds since the scene's start (``waves`` only).
    """

    kind: str
    beats_s: tuple[float, ...] = ()
    raise_s: float = 0.75
    amplitude: float = 1.0
    wave_hz: float = 0.0
    wave_span_s: tuple[float, float] = (0.0, 0.0)

    def raise_weight(self, t_s: np.ndarray) -> np.ndarray:
        """[T] the right hand's raise weight in [0, 1] at ``t_s`` [T] (seconds since the scene's start)."""
        t_s = np.asarray(t_s, dtype=np.float64)
        weight = np.zeros_like(t_s)
        for peak_s in self.beats_s:
            u = np.clip((t_s - peak_s) / self.raise_s + 0.5, 0.0, 1.0)  # 0 → 1 over the raise, peak at 0.5
            weight = np.maximum(weight, self.amplitude * (0.5 - 0.5 * np.cos(2.0 * np.pi * u)))
        if self.wave_hz > 0:
            start_s, end_s = self.wave_span_s
            inside = (t_s >= start_s) & (t_s <= end_s)
            wave = 0.5 - 0.5 * np.cos(2.0 * np.pi * self.wave_hz * (t_s - start_s))
            weight = np.where(inside, np.maximum(weight, self.amplitude * wave), weight)
        return weight

    def as_json(self) -> dict[str, object]:
        """For truth.json."""
        out: dict[str, object] = {"kind": self.kind, "beats_s": [round(b, 3) for b in self.beats_s],
                                  "raise_s": round(self.raise_s, 3), "amplitude": round(self.amplitude, 3)}
        if self.wave_hz > 0:
            out.update(wave_hz=round(self.wave_hz, 3), wave_span_s=[round(v, 3) for v in self.wave_span_s])
        return out


@dataclass(frozen=True)
class ShowRequestPlan:
    """The vehicle's request in a scene: its start (s since the scene's start) and rhythm (s after the start)."""

    start_s: float
    beats_s: tuple[float, ...]


def plan_request(rng: np.random.Generator, seconds: float) -> ShowRequestPlan:
    """A request at a random time that leaves the longest answer room before the scene ends."""
    beats = random_rhythm(rng)
    latest_s = seconds - (MAX_LAG_S + float(beats[-1]) + 2.0)
    if latest_s < 1.0:
        raise ValueError(f"a {seconds} s scene is too short for a show request and its answer")
    return ShowRequestPlan(float(rng.uniform(1.0, latest_s)), tuple(float(b) for b in beats))


def _answered(rng: np.random.Generator, kind: str, start_s: float, beats_s: tuple[float, ...], lag_s: float,
              amplitude: float) -> GestureAnswer:
    timing = rng.normal(0.0, 0.08, len(beats_s))
    peaks = tuple(float(start_s + lag_s + beat + error) for beat, error in zip(beats_s, timing))
    return GestureAnswer(kind, peaks, float(rng.uniform(0.6, 0.9)), amplitude)


def rider_answer(rng: np.random.Generator, request: ShowRequestPlan, kind: str | None = None) -> GestureAnswer:
    """How the rider answers ``request`` (``kind`` drawn by :data:`RIDER_ANSWERS` when None)."""
    kind = kind or str(rng.choice(list(RIDER_ANSWERS), p=list(RIDER_ANSWERS.values())))
    if kind == "none":
        return GestureAnswer("none")
    if kind == "late":
        return _answered(rng, kind, request.start_s, request.beats_s, float(rng.uniform(3.5, 5.0)),
                         float(rng.uniform(0.6, 1.0)))
    answer = _answered(rng, kind, request.start_s, request.beats_s, float(rng.uniform(0.5, 3.0)),
                       float(rng.uniform(0.6, 1.0) if kind == "answers" else rng.uniform(0.3, 0.5)))
    if kind == "partly":
        missed = int(rng.integers(len(answer.beats_s)))
        answer = GestureAnswer(kind, answer.beats_s[:missed] + answer.beats_s[missed + 1:], answer.raise_s,
                               answer.amplitude)
    return answer


def bystander_answer(rng: np.random.Generator, seconds: float, kind: str | None = None) -> GestureAnswer:
    """What a bystander does with their hand (``kind`` drawn by :data:`BYSTANDER_ANSWERS` when None)."""
    kind = kind or str(rng.choice(list(BYSTANDER_ANSWERS), p=list(BYSTANDER_ANSWERS.values())))
    if kind == "waves":
        duration_s = float(rng.uniform(2.0, 5.0))
        start_s = float(rng.uniform(0.0, max(0.0, seconds - duration_s)))
        # A wave is a hand swung 7-17 cm at 1-2 Hz (a third of a full raise at most): a phone waved harder
        # would read over 2 g, which no hand-held phone in the real recordings comes near.
        return GestureAnswer(kind, amplitude=float(rng.uniform(0.15, 0.35)), wave_hz=float(rng.uniform(1.0, 2.0)),
                             wave_span_s=(start_s, start_s + duration_s))
    if kind == "raises":
        return GestureAnswer(kind, (float(rng.uniform(0.5, seconds - 0.5)),), float(rng.uniform(1.0, 2.5)),
                             float(rng.uniform(0.5, 1.0)))
    if kind == "answers_another":
        other = plan_request(rng, seconds)
        return _answered(rng, kind, other.start_s, other.beats_s, float(rng.uniform(0.5, 3.0)),
                         float(rng.uniform(0.6, 1.0)))
    return GestureAnswer("none")
