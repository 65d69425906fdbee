"""A VRM's look-at range maps: how far its eye bones turn for a look, per direction (VRM 1.0
`VRMC_vrm.lookAt.rangeMap*`, VRM 0.x `firstPerson.lookAt*`). Pure numpy.

A VRM's eye bones often turn a few degrees for a look far aside (its iris texture moves further than
the bone turns): 90 deg in -> 10 deg out is VRM 1.0's example. So eq. 1's eye angle is the look, and
the bone turns by what the file's map gives for it: min(|look|, input max) / input max x output (VRM
1.0), or a VRM 0.x curve over [0, xRange] scaled by yRange. Per direction and per eye: looking to his
left is the left eye's outer and the right eye's inner direction (and the other way round); up and down
are both eyes'. Signs here are gazeiga's look frame: yaw > 0 to his left, pitch > 0 up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LINEAR_CURVE = ((0.0, 0.0, 0.0, 1.0), (1.0, 1.0, 1.0, 0.0))   # VRM 0.x's default: (time, value, in, out) keys


@dataclass(frozen=True)
class RangeMap:
    """Look angle (deg, >= 0) -> bone angle (deg): over [0, input_max_deg] the curve (keys (time, value,
    in-tangent, out-tangent) on [0, 1], Unity's AnimationCurve as VRM 0.x writes it; linear for VRM 1.0)
    times output_deg; beyond input_max_deg, its end."""

    input_max_deg: float
    output_deg: float
    curve: tuple = LINEAR_CURVE

    def __call__(self, angle_deg: np.ndarray) -> np.ndarray:
        s = np.clip(np.abs(np.asarray(angle_deg, float)) / self.input_max_deg, 0.0, 1.0)
        return hermite(np.asarray(self.curve, float), s) * self.output_deg


def hermite(keys: np.ndarray, s: np.ndarray) -> np.ndarray:
    """A keyed curve (K, 4) (time, value, in-tangent, out-tangent) at s: cubic Hermite between keys,
    the end values outside them."""
    if len(keys) == 1:
        return np.full_like(s, keys[0, 1])
    i = np.clip(np.searchsorted(keys[:, 0], s, side="right") - 1, 0, len(keys) - 2)
    t0, t1 = keys[i, 0], keys[i + 1, 0]
    h = np.where(t1 > t0, t1 - t0, 1.0)
    u = np.clip((s - t0) / h, 0.0, 1.0)
    u2, u3 = u * u, u * u * u
    return ((2 * u3 - 3 * u2 + 1) * keys[i, 1] + (u3 - 2 * u2 + u) * h * keys[i, 3]
            + (-2 * u3 + 3 * u2) * keys[i + 1, 1] + (u3 - u2) * h * keys[i + 1, 2])


@dataclass(frozen=True)
class EyeRanges:
    """A VRM's look-at by bones: its four range maps and where they came from (for `gazeiga character`)."""

    inner: RangeMap
    outer: RangeMap
    down: RangeMap
    up: RangeMap
    source: str

    def bone_angles(self, yaw_deg: np.ndarray, pitch_deg: np.ndarray, left_eye: bool) -> tuple:
        """(yaw, pitch) deg the eye bone turns for a look (yaw_deg, pitch_deg) of that eye."""
        yaw_deg, pitch_deg = np.asarray(yaw_deg, float), np.asarray(pitch_deg, float)
        toward_left = self.outer if left_eye else self.inner
        toward_right = self.inner if left_eye else self.outer
        yaw = np.where(yaw_deg > 0, toward_left(yaw_deg), -toward_right(yaw_deg))
        pitch = np.where(pitch_deg > 0, self.up(pitch_deg), -self.down(pitch_deg))
        return yaw, pitch

    def bone_turn(self, look_rad: np.ndarray, left_eye: bool) -> np.ndarray:
        """(T, 2) rad the eye bone's (yaw, pitch) for the eye's look (T, 2) rad (eq. 1's angles)."""
        yaw, pitch = self.bone_angles(np.degrees(look_rad[:, 0]), np.degrees(look_rad[:, 1]), left_eye)
        return np.radians(np.stack([yaw, pitch], axis=1))

    def describe(self) -> str:
        parts = (f"{n} {m.input_max_deg:g}->{m.output_deg:g} deg" + ("" if m.curve == LINEAR_CURVE else " (curve)")
                 for n, m in (("inner", self.inner), ("outer", self.outer), ("down", self.down), ("up", self.up)))
        return f"{self.source} look-at range maps: " + ", ".join(parts)
