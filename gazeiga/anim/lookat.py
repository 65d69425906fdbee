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
    times output_deg (degrees for eye bones, a weight for expressions); beyond input_max_deg, its end."""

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


# ARKit's eyeLook* shapes say no angle for a weight of 1: a 30 deg look is taken as full.
ARKIT_FULL_DEG = 30.0
# ARKit's eye shapes: name -> (eye: 0 left, 1 right; 0 yaw, 1 pitch; the direction's sign; "inner" | "outer" | "up" | "down")
ARKIT_EYES = {"eyeLookOutLeft": (0, 0, 1, "outer"), "eyeLookInLeft": (0, 0, -1, "inner"),
              "eyeLookInRight": (1, 0, 1, "inner"), "eyeLookOutRight": (1, 0, -1, "outer"),
              "eyeLookUpLeft": (0, 1, 1, "up"), "eyeLookDownLeft": (0, 1, -1, "down"),
              "eyeLookUpRight": (1, 1, 1, "up"), "eyeLookDownRight": (1, 1, -1, "down")}
# VRM's look-at expressions move both eyes together; left and right both use the outer map (the spec's).
VRM_EXPRESSIONS = {"lookLeft": (0, 1, "outer"), "lookRight": (0, -1, "outer"), "lookUp": (1, 1, "up"),
                   "lookDown": (1, -1, "down")}


@dataclass(frozen=True)
class EyeShapes:
    """Eyes that look by morph weights: channels ((eye: 0 left, 1 right, None both; 0 yaw, 1 pitch;
    sign; range map; binds ((mesh, target, weight), ...)), ...) and what they are (for `gazeiga character`)."""

    channels: tuple
    kind: str

    def contributions(self, looks_deg: np.ndarray) -> list:
        """[(mesh, target, (T,) weight)] for the eyes' looks (T, 2 eyes, (yaw, pitch)) deg, eq. 1's."""
        out = []
        for eye, axis, sign, ranges, binds in self.channels:
            angle = looks_deg[:, :, axis].mean(axis=1) if eye is None else looks_deg[:, eye, axis]
            weight = np.where(angle * sign > 0, ranges(angle), 0.0)
            out += [(mesh, target, w * weight) for mesh, target, w in binds]
        return out


def vrm_expressions(expressions: tuple, ranges: EyeRanges, source: str) -> EyeShapes | None:
    """EyeShapes of a VRM's look-at expressions ((name, binds), ...), its range maps giving weights."""
    channels = tuple((None, axis, sign, getattr(ranges, which), binds) for name, binds in expressions
                     for axis, sign, which in [VRM_EXPRESSIONS[name]])
    return EyeShapes(channels, f"{source} look-at expressions ({', '.join(n for n, _ in expressions)})") \
        if channels else None


def arkit_shapes(parts) -> EyeShapes | None:
    """EyeShapes of ARKit eyeLook* morph targets found by name on skinned parts (`mesh`, `target_names`)."""
    full = RangeMap(ARKIT_FULL_DEG, 1.0)
    found = {}
    for part in parts:
        for k, name in enumerate(part.target_names):
            if name in ARKIT_EYES:
                found.setdefault(name, set()).add((part.mesh, k, 1.0))
    channels = tuple((ARKIT_EYES[n][0], ARKIT_EYES[n][1], ARKIT_EYES[n][2], full, tuple(sorted(b)))
                     for n, b in sorted(found.items()))
    return EyeShapes(channels, f"ARKit eye shapes ({len(found)} of {len(ARKIT_EYES)} eyeLook*)") if channels else None


def eye_looks(local: np.ndarray, look: np.ndarray) -> np.ndarray:
    """(T, 2, 2) deg each eye's (yaw, pitch) from its local rotations (T, 2, 3, 3) of unturned virtual
    eyes (their base is the identity) in their look frames (2, 3, 3)."""
    turn = np.swapaxes(look, -1, -2)[None] @ local @ look[None]
    forward = turn[..., :, 2]
    x, y, z = forward[..., 0], forward[..., 1], forward[..., 2]
    return np.degrees(np.stack([np.arctan2(x, z), np.arctan2(y, np.hypot(x, z))], axis=-1))
