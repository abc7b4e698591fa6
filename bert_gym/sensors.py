"""Noisy sensors: what Bert's encoders and IMU read, as on the robot (the env's
``encoder_noise=`` and ``imu_noise=``).

Zero-mean Gaussian noise, drawn from the env's RNG at every observation: ``encoder`` (rad, std)
on each of the eight motor angles and the eight joint angles the observation reports, ``angle``
(rad, std) on the IMU's roll and pitch, ``rate`` (rad/s, std) on its three angular rates. The
task coordinates are then computed from the noisy readings, as Bert's computer would. Joint
velocities and ``info`` (the simulator's truth) are left as they are. With every std at 0 the
env never calls this, and draws nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class SensorNoise:
    """Noise of the encoders (rad) and the IMU (rad on roll and pitch, rad/s on the rates),
    standard deviations; ``rng`` is the env's generator, set at every reset."""

    encoder: float = 0.0
    angle: float = 0.0
    rate: float = 0.0
    rng: np.random.Generator = field(default_factory=np.random.default_rng, repr=False)

    @property
    def active(self) -> bool:
        """Whether any std is above 0."""
        return self.encoder > 0.0 or self.angle > 0.0 or self.rate > 0.0

    def __call__(
        self, theta: list[float], q: list[float], roll: float, pitch: float, gyro: list[float]
    ) -> tuple[list[float], list[float], float, float, list[float]]:
        """The readings with noise: 16 draws for the encoders (motor angles, then joint angles)
        if ``encoder`` > 0, then 5 for the IMU (roll, pitch, three rates) if ``angle`` or
        ``rate`` > 0."""
        if self.encoder > 0.0:
            e = self.rng.normal(0.0, self.encoder, 16).tolist()
            theta = [a + b for a, b in zip(theta, e[:8], strict=True)]
            q = [a + b for a, b in zip(q, e[8:], strict=True)]
        if self.angle > 0.0 or self.rate > 0.0:
            scale = [self.angle, self.angle, self.rate, self.rate, self.rate]
            d_roll, d_pitch, *d_gyro = self.rng.normal(0.0, scale).tolist()
            roll, pitch = roll + d_roll, pitch + d_pitch
            gyro = [a + b for a, b in zip(gyro, d_gyro, strict=True)]
        return theta, q, roll, pitch, gyro
