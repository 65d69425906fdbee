"""BVH reader: any skeleton a mocap or DCC tool writes, handed to `gazeiga.anim.take` as a `Take`.

Handles any joint names (with spaces too: the rest of the ROOT/JOINT line); a rotation order per joint (mixed within a file); 3, 6 or any subset of the
six channels on any joint (position channels give that joint's translation instead of its OFFSET, axis
by axis); zero-length joints; End Sites; any indentation or none; CRLF; tokens split across lines any
way. Frame 0 is taken as a reference pose and skipped when it is one (see
`gazeiga.anim.take.reference_pose_frame`). Every error is one line `file:line: what; what to do`.
The HIERARCHY text and every frame's numbers are kept as written, for the export
(`gazeiga.formats.bvh_writer.take_to_bvh`), which rewrites only the values it must.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.motion import Skeleton
from gazeiga.anim.take import Take, reference_pose_frame
from gazeiga.errors import MotionError
from gazeiga.formats import registry
from gazeiga.fsio import read_input

MAX_JOINTS = 1000
CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


@dataclass(frozen=True)
class BvhFile:
    """A BVH as read: its text up to the first frame (kept verbatim), the joints, each joint's channels
    and their columns in a frame line, and every frame's values as written (strings) and as numbers."""

    path: str
    header: str                 # everything before the first frame line, exactly as in the file
    endings: list               # each frame line's line ending, as in the file ("\n", "\r\n" or "")
    names: tuple
    parents: tuple
    offsets: np.ndarray         # (J, 3) file units
    ends: np.ndarray            # (J, 3) End Site offsets (zero where a joint has none)
    channels: tuple             # per joint: tuple of channel names in file order
    columns: tuple              # per joint: first column of its channels in a frame line
    frame_time_s: float
    lines: list                 # the frame lines as written
    values: np.ndarray          # (N, C) float
    first_line: int             # file line number of the first frame line
    digest: str = ""            # sha256 of the file's bytes

    def skeleton(self) -> Skeleton:
        return Skeleton(self.names, self.parents, self.offsets, self.ends)

    def rotation_order(self, j: int) -> str:
        return "".join(c[0] for c in self.channels[j] if c.endswith("rotation"))

    def rotation_columns(self, j: int) -> list:
        return [self.columns[j] + k for k, c in enumerate(self.channels[j]) if c.endswith("rotation")]


def load_bvh(path: str | Path) -> BvhFile:
    """Read and check a BVH file. MotionError naming file:line and the fix."""
    path = Path(path)
    raw = read_input(path, "motion (BVH)", max_bytes=registry.BVH.max_bytes, error=MotionError)
    if b"\0" in raw[:65536]:
        raise MotionError(f"{path}:1: this is a binary file, not a BVH; export the take as BVH text (FBX is not read)")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")  # joint names in a legacy encoding; the numbers are ASCII either way
    return dataclasses.replace(parse_bvh(text, str(path)), digest=hashlib.sha256(raw).hexdigest())


def parse_bvh(text: str, path: str = "<bvh>") -> BvhFile:
    """Parse BVH text (see the module's docstring)."""
    raw = text.splitlines(keepends=True)
    lines = [line.rstrip("\r\n") for line in raw]
    tokens = _Tokens(lines, path)
    if not lines or not "".join(lines[:50]).strip():
        raise MotionError(f"{path}:1: the file is empty; give a BVH file (it starts with HIERARCHY)")
    hierarchy = _read_hierarchy(tokens)
    frames, frame_time, first = _read_motion_header(tokens)
    n_columns = sum(len(c) for c in hierarchy["channels"])
    frame_lines, values = _read_frames(lines, first, frames, n_columns, path)
    columns = tuple(int(c) for c in np.cumsum([0] + [len(c) for c in hierarchy["channels"]])[:-1])
    header = "".join(raw[:first - 1])
    endings = [line[len(kept):] for line, kept in zip(raw[first - 1:], lines[first - 1:])]
    tail = "".join(raw[first - 1 + len(frame_lines):])       # blank lines after the last frame
    endings[len(frame_lines) - 1] += tail
    return BvhFile(path, header, endings[:len(frame_lines)], tuple(hierarchy["names"]), tuple(hierarchy["parents"]),
                   np.array(hierarchy["offsets"], float).reshape(-1, 3), np.array(hierarchy["ends"], float).reshape(-1, 3),
                   tuple(hierarchy["channels"]), columns, frame_time, frame_lines, values, first)


class _Tokens:
    """Whitespace-separated words of the file with their line numbers, read lazily line by line."""

    def __init__(self, lines: list, path: str):
        self.lines, self.path, self.line, self.pending = lines, path, 0, []

    def next(self, what: str) -> str:
        while not self.pending:
            if self.line >= len(self.lines):
                raise MotionError(f"{self.path}:{self.line}: the file ends before {what}: it is cut short; "
                                  "export the take again")
            self.pending = self.lines[self.line].split()[::-1]
            self.line += 1
        return self.pending.pop()

    def fail(self, message: str):
        raise MotionError(f"{self.path}:{self.line}: {message}")


def _number(tokens: _Tokens, word: str, what: str) -> float:
    try:
        value = float(word)
    except ValueError:
        tokens.fail(f"{what} {word!r} is not a number")
    if not np.isfinite(value):
        tokens.fail(f"{what} is {word}; every value must be a finite number")
    return value


def _read_hierarchy(tokens: _Tokens) -> dict:
    """Joints in file order (parents first), iteratively: a deep nesting is an error, not a crash."""
    word = tokens.next("HIERARCHY")
    if word.upper() != "HIERARCHY":
        tokens.fail(f"a BVH starts with HIERARCHY, this one with {word[:40]!r}; is this a BVH file?")
    h = {"names": [], "parents": [], "offsets": [], "ends": [], "channels": []}
    word = tokens.next("ROOT")
    if word.upper() != "ROOT":
        tokens.fail(f"expected ROOT after HIERARCHY, got {word[:40]!r}")
    stack = []                      # open joints (index, or -2 for an End Site)
    kind = "ROOT"
    while True:
        if kind in ("ROOT", "JOINT"):
            name = tokens.next("a joint name")
            if name == "{":
                tokens.fail(f"{kind} has no name; write {kind} <name>")
            while tokens.pending and tokens.pending[-1] != "{":   # a name with spaces (3ds Max's
                name += " " + tokens.pending.pop()                # "Bip01 L Thigh"): the rest of its line
            _joint(tokens, h, name, stack[-1] if stack else -1)
            stack.append(len(h["names"]) - 1)
            if len(stack) > MAX_JOINTS or len(h["names"]) > MAX_JOINTS:
                tokens.fail(f"more than {MAX_JOINTS} joints or nested that deep; this is not a character skeleton")
        elif kind == "END":
            site = tokens.next("Site")
            if site.lower() != "site":
                tokens.fail(f"expected 'End Site', got 'End {site[:40]}'")
            _expect(tokens, "{")
            _expect(tokens, "OFFSET")
            h["ends"][stack[-1]] = [_number(tokens, tokens.next("an OFFSET value"), "OFFSET value") for _ in range(3)]
            _expect(tokens, "}")
        word = tokens.next("the closing } of a joint")
        while word == "}":
            stack.pop()
            if not stack:
                return h
            word = tokens.next("the closing } of a joint")
        upper = word.upper()
        if upper not in ("JOINT", "END"):
            tokens.fail(f"expected JOINT, End Site or }}, got {word[:40]!r}")
        kind = upper


def _joint(tokens: _Tokens, h: dict, name: str, parent: int) -> None:
    _expect(tokens, "{")
    if name in h["names"]:
        tokens.fail(f"joint name {name!r} is used twice; every joint needs its own name")
    _expect(tokens, "OFFSET")
    offset = [_number(tokens, tokens.next("an OFFSET value"), "OFFSET value") for _ in range(3)]
    _expect(tokens, "CHANNELS")
    word = tokens.next("the channel count")
    if not word.isdigit() or not 0 <= int(word) <= 6:
        tokens.fail(f"CHANNELS count {word!r} must be a whole number 0-6")
    channels = tuple(tokens.next("a channel name") for _ in range(int(word)))
    bad = [c for c in channels if c not in CHANNELS]
    if bad or len(set(channels)) != len(channels):
        tokens.fail(f"joint {name}: channels {' '.join(channels)}: each must be one of {', '.join(CHANNELS)}, once")
    if sum(c.endswith("rotation") for c in channels) not in (0, 3):
        tokens.fail(f"joint {name}: {sum(c.endswith('rotation') for c in channels)} rotation channels; a joint "
                    "rotates about all three axes or none")
    h["names"].append(name)
    h["parents"].append(parent)
    h["offsets"].append(offset)
    h["ends"].append([0.0, 0.0, 0.0])
    h["channels"].append(channels)


def _expect(tokens: _Tokens, word: str) -> None:
    got = tokens.next(word)
    if got.upper() != word.upper():
        tokens.fail(f"expected {word}, got {got[:40]!r}")


def _read_motion_header(tokens: _Tokens) -> tuple[int, float, int]:
    """(frames, frame time s, 1-based line number of the first frame line)."""
    _expect(tokens, "MOTION")
    word = tokens.next("Frames:")
    if word.lower() != "frames:":
        tokens.fail(f"expected 'Frames: N' after MOTION, got {word[:40]!r}")
    count = tokens.next("the frame count")
    if not count.isdigit() or int(count) == 0:
        tokens.fail(f"Frames: {count[:40]} must be a whole number of at least 1; the take needs frames")
    for expected in ("Frame", "Time:"):
        if tokens.next("Frame Time:").lower() != expected.lower():
            tokens.fail("expected 'Frame Time: seconds' after the frame count")
    dt = _number(tokens, tokens.next("the frame time"), "Frame Time")
    if not 1e-4 <= dt <= 1.0:
        tokens.fail(f"Frame Time {dt:g} s is out of range; allowed 0.0001-1 (1-10000 fps)")
    if tokens.pending:
        tokens.fail("frame values on the Frame Time line; start the frames on the next line")
    return int(count), dt, tokens.line + 1


def _read_frames(lines: list, first: int, frames: int, n_columns: int, path: str) -> tuple[list, np.ndarray]:
    body = lines[first - 1:]
    while body and not body[-1].strip():
        body.pop()
    counts = [len(line.split()) for line in body]
    for k, c in enumerate(counts):
        if c != n_columns:
            what = "is empty" if c == 0 else f"has {c} values"
            raise MotionError(f"{path}:{first + k}: frame {k + 1} {what} but the HIERARCHY's channels need "
                              f"{n_columns}; the file is damaged or its HIERARCHY does not match its frames")
    if len(body) != frames:
        raise MotionError(f"{path}:{first + len(body) - 1 if body else first - 1}: the file has {len(body)} frame lines "
                          f"but says Frames: {frames}; fix the count or export the take again")
    try:
        values = np.array(" ".join(body).split(), dtype=float).reshape(frames, n_columns)
    except ValueError:
        for k, line in enumerate(body):
            for word in line.split():
                try:
                    float(word)
                except ValueError:
                    raise MotionError(f"{path}:{first + k}: {word[:40]!r} is not a number") from None
        raise
    bad = ~np.isfinite(values)
    if bad.any():
        k = int(np.argwhere(bad.any(axis=1))[0, 0])
        raise MotionError(f"{path}:{first + k}: frame {k + 1} has a value that is not finite (NaN or inf); "
                          "fix or cut that frame")
    return body, values


def take_of(bvh: BvhFile) -> Take:
    """The Take (local rotations and translations per frame) of a read BVH."""
    n, j = len(bvh.values), len(bvh.names)
    rotations = np.empty((n, j, 3, 3))
    translations = np.broadcast_to(bvh.offsets, (n, j, 3)).copy()
    for k, channels in enumerate(bvh.channels):
        order = bvh.rotation_order(k)
        cols = bvh.rotation_columns(k)
        rotations[:, k] = geometry.euler_matrix(bvh.values[:, cols], order) if order else np.eye(3)
        for c, name in enumerate(channels):
            if name.endswith("position"):
                translations[:, k, "XYZ".index(name[0])] = bvh.values[:, bvh.columns[k] + c]
    angles = bvh.values[:, [c for j in range(len(bvh.names)) for c in bvh.rotation_columns(j)]]
    whole = len(angles) > 1 and bool(np.all(angles[0] == np.round(angles[0])))
    return Take(bvh.skeleton(), bvh.frame_time_s, rotations, translations, bvh.path,
                reference_pose_frame(rotations, whole),
                bvh.digest or hashlib.sha256("".join(bvh.lines).encode()).hexdigest())
