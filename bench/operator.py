"""Operator-signal decoders: speed as a multiple of real time, and latency from signal to event.

Prints JSON lines ``{"bench": "operator", "signal": "emg" | "gesture", "realtime_factor": ...,
"event_latency_ms": ...}`` with extra fields. EMG: a 2-channel 1500 Hz synthetic session decoded
in 10 ms chunks (envelope, 0.5 s classifier, event filter; synthesis not timed); latency from a
step in activation (at random phases of the window grid) to the event, for the default rule
(``confirm``: undecided windows settled by the 0.1 s after them) and the two-half-window rule it
replaced (``halves``), each also with contraction strengths spread +-50 % around calibration.
Gesture: the recogniser
on 30 Hz frames with tracker noise; latency from the noise-free feature crossing its threshold to
the event. Targets: EMG at least 100x real time; gesture at least 1,000 frames/s.
"""

from __future__ import annotations

import itertools
import json
import time
from dataclasses import replace
from typing import Any

import numpy as np

from drivers.operator.emg_synthetic import calibrate_synthetic
from drivers.operator.gesture_events import to_skeleton
from drivers.operator.skeleton_timeline import (
    ScriptedSkeletonSource,
    SkeletonKeyframe,
    keyframe,
)
from skills.operator.emg_accuracy import contraction_session, score_session
from skills.operator.emg_calibration import EmgThresholds
from skills.operator.emg_classes import EmgClass
from skills.operator.emg_classifier import EmgClassifier, EmgClassifierParams, EmgEventFilter
from skills.operator.emg_envelope import EmgEnvelope
from skills.operator.emg_synthesis import ActivationProfile, EmgSynthesizer
from skills.operator.gestures import (
    GestureParams,
    GestureRecogniser,
    compute_hand_distance,
    compute_kick_feature,
)

RATE_HZ = 1500.0
CHUNK = 15  # 10 ms at 1500 Hz: one tick of a 100 Hz tree


def _decode(
    raw: np.ndarray, thresholds: EmgThresholds, params: EmgClassifierParams
) -> list[tuple[float, EmgClass]]:
    env, clf, filt = EmgEnvelope(2), EmgClassifier(thresholds, params), EmgEventFilter()
    commands: list[tuple[float, EmgClass]] = []
    for i in range(0, raw.shape[0], CHUNK):
        for w in clf.update(env.process(raw[i : i + CHUNK]), i / RATE_HZ):
            c = filt.update(w)
            if c is not None:
                commands.append((w.end_s, c))
    return commands


PAPER_RULE = EmgClassifierParams(n_subwindows=2, confirm_s=None)
"""The decision rule before the confirmation span: two half windows must agree, else wait."""


def bench_emg(
    params: EmgClassifierParams, rule: str, strength_spread: float = 0.0
) -> dict[str, Any]:
    thresholds = calibrate_synthetic(seed=100)
    rng = np.random.default_rng(0)
    classes = [EmgClass(c) for c in rng.choice(list(EmgClass), size=60)]
    schedule, trials = contraction_session(classes, hold_s=2.0, rest_s=2.0, start_s=1.0)
    duration_s = trials[-1].end_s + 2.0
    strengths = 1.0 + strength_spread * rng.uniform(-1.0, 1.0, size=len(schedule))
    profile = ActivationProfile.from_classes(schedule, strengths)
    raw = EmgSynthesizer(profile, seed=1).generate(round(duration_s * RATE_HZ))
    t0 = time.perf_counter()
    commands = _decode(raw, thresholds, params)
    wall = time.perf_counter() - t0
    report = score_session(trials, commands)

    latencies = []
    for k, phase in enumerate(rng.uniform(0.0, 0.5, size=40)):
        step_s = 1.0 + phase
        profile = ActivationProfile.from_classes(
            [(0.0, EmgClass.REST), (step_s, EmgClass.WEAK_FLEXION)]
        )
        x = EmgSynthesizer(profile, seed=10 + k).generate(round(3.0 * RATE_HZ))
        got = [t for t, c in _decode(x, thresholds, params) if c == EmgClass.WEAK_FLEXION]
        if got:
            latencies.append(1e3 * (got[0] - step_s))
    lat = np.array(latencies)
    return {
        "bench": "operator",
        "signal": "emg",
        "rule": rule,
        "n_subwindows": params.n_subwindows,
        "decision_s": params.decision_s if params.decision_s is not None else params.window_s,
        "confirm_s": params.confirm_s,
        "realtime_factor": round(duration_s / wall, 1),
        "event_latency_ms": round(float(np.median(lat)), 1),
        "event_latency_max_ms": round(float(lat.max()), 1),
        "latency_trials": len(latencies),
        "session_s": round(duration_s, 1),
        "strength_spread": strength_spread,
        "accuracy": round(report.accuracy, 3),
        "trials": report.trials,
        "per_class": {
            r.emg_class.value: {
                "trials": r.trials,
                "correct": r.correct,
                "errors": r.errors,
                "no_detection": r.no_detections,
            }
            for r in report.rows
        },
    }


def _gesture_timeline(n: int) -> list[SkeletonKeyframe]:
    ks = [keyframe(0.0)]
    t = 0.5
    for k in range(n):
        pose = ("kick", "hands_together", "hands_apart")[k % 3]
        ks += [
            keyframe(t),
            keyframe(t + 0.3, pose),
            keyframe(t + 1.2, pose),
            keyframe(t + 1.5),
            keyframe(t + 2.5),
        ]
        t += 2.5
    return ks


def bench_gesture() -> list[dict[str, Any]]:
    ks = _gesture_timeline(60)
    end_s = ks[-1].t_s
    clean = [to_skeleton(f) for f in ScriptedSkeletonSource(ks, 30.0).read(end_s)]
    noisy = [to_skeleton(f) for f in ScriptedSkeletonSource(ks, 30.0, 0.005, 1).read(end_s)]
    rec = GestureRecogniser()
    t0 = time.perf_counter()
    fired = [d for sk in noisy for d in rec.update(sk)]
    wall = time.perf_counter() - t0
    p = GestureParams()
    crossing = {
        "kick": lambda sk: compute_kick_feature(sk, p.kick_min_straightness) >= p.kick_enter_m,
        "hands_together": lambda sk: compute_hand_distance(sk) <= p.hands_together_enter_m,
        "hands_apart": lambda sk: compute_hand_distance(sk) >= p.hands_apart_enter_m,
    }
    out = []
    for gesture, crossed in crossing.items():
        onsets = [b.stamp_s for a, b in itertools.pairwise(clean) if crossed(b) and not crossed(a)]
        stamps = [d.stamp_s for d in fired if d.gesture == gesture]
        lat = [1e3 * (min((s for s in stamps if s >= o - 0.2), default=np.nan) - o) for o in onsets]
        out.append(
            {
                "bench": "operator",
                "signal": "gesture",
                "gesture": gesture,
                "realtime_factor": round(len(noisy) / wall / 30.0, 1),
                "frames_per_s": round(len(noisy) / wall),
                "event_latency_ms": round(float(np.nanmedian(lat)), 1),
                "occurrences": len(onsets),
                "fired": len(stamps),
            }
        )
    return out


def main() -> None:
    confirm = EmgClassifierParams()
    print(json.dumps(bench_emg(confirm, "confirm")))
    print(json.dumps(bench_emg(confirm, "confirm", strength_spread=0.5)))
    print(json.dumps(bench_emg(PAPER_RULE, "halves")))
    print(json.dumps(bench_emg(PAPER_RULE, "halves", strength_spread=0.5)))
    print(json.dumps(bench_emg(replace(PAPER_RULE, decision_s=0.25), "halves")))
    for line in bench_gesture():
        print(json.dumps(line))


if __name__ == "__main__":
    main()
