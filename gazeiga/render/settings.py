"""Render settings: plain data, no GL. A run stores one `RenderSettings` and every command that
renders for it honours it (size, frame rate, face inset, GL backend).

`key()` is part of every clip's content hash. It includes the backend, because EGL renders into a
multisampled framebuffer and OSMesa into a single-sampled one (their pixels differ), and
RENDER_VERSION, to be bumped whenever the look changes.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from gazeiga.errors import Option, RenderError
from gazeiga.values import is_number, is_whole

RENDER_VERSION = 3            # bump when the look changes: it is part of every clip's content hash (3: textures sampled)
GL_BACKENDS = ("osmesa", "egl")
OVERLAYS = ("none", "gaze")   # "gaze": a line from his eyes to the gaze point, for operators (not raters)
INSET_FRACTION = 0.6          # the face close-up is a square this fraction of the frame height (at most half
                              # its width), in the bottom-right corner: over the ground near the camera


@dataclass(frozen=True)
class RenderSettings:
    """Frame size in px (even sides), frame rate, face inset on/off, GL backend, overlay."""

    width: int = 480
    height: int = 360
    fps: float = 30
    inset: bool = True
    gl: str = "osmesa"
    overlay: str = "none"

    def __post_init__(self):
        for name in ("width", "height"):
            v = getattr(self, name)
            if not is_whole(v) or not 32 <= v <= 4096 or v % 2:
                raise RenderError(f"render {name} {v!r}: must be an even whole number of pixels in 32..4096")
        if not is_number(self.fps) or not 1 <= self.fps <= 240:
            raise RenderError(f"render fps {self.fps!r}: must be a number in 1..240")
        if not isinstance(self.inset, bool):
            raise RenderError(f"render inset {self.inset!r}: must be true or false")
        if self.gl not in GL_BACKENDS:
            raise RenderError(f"GL backend {self.gl!r}: choose one of {', '.join(GL_BACKENDS)}")
        if self.overlay not in OVERLAYS:
            raise RenderError(f"overlay {self.overlay!r}: choose one of {', '.join(OVERLAYS)}")

    def key(self) -> str:
        """Stable text for clip content hashes; equal keys render equal pixels."""
        overlay = "" if self.overlay == "none" else f"-overlay-{self.overlay}"
        return (f"render-v{RENDER_VERSION}-{self.width}x{self.height}-{self.fps:g}fps-"
                f"inset{int(self.inset)}-{self.gl}{overlay}")

    def inset_rect(self, corner: str = "bottom-right", share: float = INSET_FRACTION) -> tuple[int, int, int, int]:
        """(left, top, width, height) in image pixels of the face close-up: a square `share` of the
        frame height (at most half its width) in `corner` (the scene's [camera] closeup); "beside": a strip
        that wide down the frame's right side (the main view fills the rest, `main_rect`)."""
        side = min(2 * round(self.height * share / 2), 2 * (self.width // 4))
        if corner == "beside":
            return self.width - side, 0, side, self.height
        vertical, horizontal = corner.split("-")
        return (self.width - side if horizontal == "right" else 0, self.height - side if vertical == "bottom" else 0,
                side, side)

    def main_rect(self, corner: str = "bottom-right", share: float = INSET_FRACTION) -> tuple[int, int, int, int]:
        """(left, top, width, height) of the main view: the whole frame, or left of a close-up "beside"
        when the close-up is drawn (the frame keeps its size, so both clips of a pair lay out alike)."""
        if corner == "beside" and self.inset:
            return 0, 0, self.inset_rect(corner, share)[0], self.height
        return 0, 0, self.width, self.height

    def border_px(self) -> int:
        return max(1, round(self.width / 240))

    def cli_args(self) -> list:
        """The command-line flags (`--size`, `--fps`, `--no-inset`, `--gl`, `--overlay`) that give these settings."""
        if self.fps != int(self.fps):
            raise RenderError(f"render settings {self.key()} cannot be given on the command line (",
                              Option("fps"), " takes whole numbers)")
        return ["--size", f"{self.width}x{self.height}", "--fps", str(int(self.fps)),
                *([] if self.inset else ["--no-inset"]), "--gl", self.gl,
                *([] if self.overlay == "none" else ["--overlay", self.overlay])]

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "RenderSettings":
        """The settings a run stored; unknown keys (a run made by a newer gazeiga) are an error."""
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown:
            raise RenderError(f"unknown render setting(s) {', '.join(unknown)}; this run needs a newer gazeiga")
        return cls(**data)
