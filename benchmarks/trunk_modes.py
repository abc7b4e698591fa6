"""Measure the trunk-on-springs natural frequencies in BertCrawl-v0 and compare with the model.

    python benchmarks/trunk_modes.py

Bert stands (``command_velocity=0``: the expert holds its four-foot equilibrium, motor angles
fixed), then 20 ms of an external force or torque on the trunk excites one
mode: a force along x (surge), along z (heave), a torque about y (pitch) or about x (roll). The
trunk's response over the next ``window`` s, sampled at 500 Hz, gives the frequency:
the peak of its zero-padded spectrum (Hann window), refined by a parabola through the peak.
The derivation it checks: :func:`policies.crawl.pace.trunk_modes` (module docstring there).
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering unless the user chose a backend

import gymnasium as gym
import numpy as np

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from policies.crawl import pace
from policies.crawl.policy import CrawlPolicy

# mode -> (index in xfrc_applied [fx, fy, fz, tx, ty, tz], pulse N or Nm, signal, f_min Hz).
# A pitch pulse also starts the surge mode (1.8 Hz, which pitches the trunk a little), and
# the pitch mode itself is damped within a cycle: its peak is sought above 3 Hz.
PULSES: dict[str, tuple[int, float, str, float]] = {
    "surge": (0, 5.0, "x", 1.0),
    "heave": (2, 5.0, "z", 1.0),
    "pitch": (4, 1.0, "pitch", 3.0),
    "roll": (3, 0.6, "roll", 1.0),
}


RATE: float = 500.0  # Hz, control and sampling rate of the measurement
PULSE: float = 0.02  # s, duration of the excitation


def dominant_frequency(signal: np.ndarray, dt: float, f_min: float = 1.0) -> float:
    """Frequency (Hz) of the largest spectral peak above ``f_min`` of ``signal`` sampled every
    ``dt`` s (mean removed, Hann window, padded to 64 times its length, parabolic refinement)."""
    x = (signal - signal.mean()) * np.hanning(len(signal))
    n = 64 * len(x)
    spectrum = np.abs(np.fft.rfft(x, n))
    freqs = np.fft.rfftfreq(n, dt)
    spectrum[freqs < f_min] = 0.0
    i = int(np.argmax(spectrum))
    if 0 < i < len(spectrum) - 1:
        a, b, c = np.log(spectrum[i - 1 : i + 2] + 1e-300)
        shift = 0.5 * (a - c) / (a - 2 * b + c)
        return float(freqs[i] + shift * (freqs[1] - freqs[0]))
    return float(freqs[i])


def first_period(signal: np.ndarray, dt: float) -> float:
    """Twice the time (s) from the first extremum of ``signal`` to the next one of the other
    sign of slope: the period of a mode damped within a cycle (parabolic peak refinement)."""
    d = np.diff(signal)
    turns = np.flatnonzero(np.sign(d[1:]) != np.sign(d[:-1])) + 1
    if len(turns) < 2:
        return float("nan")

    def refined(i: int) -> float:
        a, b, c = signal[i - 1 : i + 2]
        den = a - 2 * b + c
        return i + (0.5 * (a - c) / den if den != 0 else 0.0)

    return 2.0 * (refined(int(turns[1])) - refined(int(turns[0]))) * dt


def measure_mode(mode: str, settle: float = 4.0, window: float = 1.5, seed: int = 0) -> float:
    """Measured frequency (Hz) of the trunk mode ``mode`` (a key of :data:`PULSES`), from the
    trunk's pose sampled at 500 Hz (the controller run at that rate too). The pitch mode, damped
    within a cycle and with the surge mode on top, from its first half cycle
    (:func:`first_period`); the others from the spectrum (:func:`dominant_frequency`)."""
    index, size, signal_name, f_min = PULSES[mode]
    env = gym.make(
        "BertCrawl-v0",
        command_velocity=0.0,
        time_limit=settle + window + 1.0,
        control_frequency=RATE,
    )
    sim = env.unwrapped
    policy = CrawlPolicy(control_frequency=RATE)
    obs, _ = env.reset(seed=seed)
    trunk = sim.model.body("trunk").id
    samples: list[float] = []
    t = 0.0
    while t < settle + window:
        action, _ = policy.predict(obs)
        sim.data.xfrc_applied[trunk] = 0.0
        if settle <= t < settle + PULSE - 1e-9:
            sim.data.xfrc_applied[trunk, index] = size
        obs, _, _, _, info = env.step(action)
        t += sim.dt
        if t > settle + PULSE + 1e-9:
            samples.append(_read(info, signal_name))
    env.close()
    signal = np.array(samples)
    if mode == "pitch":
        return 1.0 / first_period(signal, sim.dt)
    return dominant_frequency(signal, sim.dt, f_min)


def _read(info: dict, name: str) -> float:
    """The trunk's x or z (m), pitch or roll (rad) in the world, from the env's ``info``."""
    if name in ("x", "z"):
        return float(info["trunk_position"][0 if name == "x" else 2])
    return float(info["trunk_rpy"][1 if name == "pitch" else 0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--window", type=float, default=1.5, help="s of response analysed")
    args = parser.parse_args()
    derived = pace.trunk_modes()
    print("| mode | derived Hz | measured Hz |\n|---|---|---|")
    for mode in PULSES:
        measured = measure_mode(mode, window=args.window)
        print(f"| {mode} | {derived[mode]:.2f} | {measured:.2f} |", flush=True)
    legs = pace.leg_modes()
    print(f"| swing leg (derived only) | {legs['leg_slow']:.1f}, {legs['leg_fast']:.1f} | |")


if __name__ == "__main__":
    main()
