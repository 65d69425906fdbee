"""A shot's set (a glTF file made in Blender, Unity or Godot) as plain arrays: its node tree, the meshes
hanging off its nodes, its cameras and every animation played together. Pure numpy; the reader
(`gazeiga.formats.gltf_set.load_set`) hands this module a `SetFile`.

How to use it:
- `set_file.index("Taxi")` is a node's position (nodes are in depth-first order, parents first).
- `set_file.world(k, times)` (T, 4, 4) is node k's world transform (node -> scene world, metres, y up) at
  times (T,) s: every animation of the file plays from t = 0 at once (Blender writes one per object), each
  channel holding its first key's value before it and its last key's after it (no looping). The transform
  carries the node's scale; `set_file.rigid(k, times)` is the same without it (an offset in metres along
  the node's own axes, a camera's pose).
- `set_file.bounds(k, times)` (T, 2, 3) the world box (min, max) of the meshes of node k and everything
  under it; `extent(k)` the same box in the node's own rigid frame at t = 0 (a target's offset range).
- `set_file.cameras`: a `SetCamera` per camera node: its node's position `node`, `yfov_deg`, `aspect`
  (width / height, None where the file leaves it to the viewer), `znear`, `zfar` (None: infinite). A glTF
  camera looks down its node's -z with +y up, OpenGL's convention, so `rigid(camera.node, times)` is the
  camera-to-world pose pyrender takes.
The set's frame is the scene's (glTF: metres, y up); `units_problem()` says when its contents' measured
size says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.character import sample_channel
from gazeiga.anim.skin import CharacterMesh
from gazeiga.errors import SceneError

KINDS = ("mesh", "camera", "light", "empty")
MAX_HEIGHT_M = 200.0         # a set taller than this is not in metres (centimetres read as metres: 100x)
_SLOT = {"translation": 0, "rotation": 1, "scale": 2}


@dataclass(frozen=True)
class SetCamera:
    """A perspective camera on node position `node`: vertical field of view (deg), aspect (width / height,
    None: the viewer's), near and far planes (m; zfar None: infinite)."""

    name: str
    node: int
    yfov_deg: float
    aspect: float | None
    znear: float
    zfar: float | None


@dataclass(frozen=True)
class SetFile:
    """A set as read: nodes in depth-first order (names unique: a repeated one gets `#k`), each one's parent
    position (-1: a root), rest pose (`gazeiga.anim.character.Node`) and kind (mesh | camera | light |
    empty); its meshes (rigid parts on their node's frame, in file units; skinned parts in their bind
    space); clips (`gazeiga.anim.character.Clip`, channels by node position), all played together;
    cameras; what the reader noticed and ignores; `unplaced`: names of nodes in the file under none of
    the scene's roots (they have no place in the world)."""

    path: str
    digest: str
    names: tuple
    parents: tuple
    nodes: tuple
    kinds: tuple
    mesh: CharacterMesh
    clips: tuple
    cameras: tuple
    node_index: tuple         # each node's index in the file (a skinned part's `node` is one)
    warnings: tuple = ()
    unplaced: tuple = ()

    def index(self, name: str) -> int:
        """The position of the node named `name`; SceneError listing the nodes the file has."""
        if name in self.names:
            return self.names.index(name)
        if name in self.unplaced:
            raise SceneError(f"{self.path}: node {name!r} is in the file but in none of its scene's node trees, so "
                             "it has no position over time; link it into the scene in your editor and export again")
        have = ", ".join(self.names[:20]) + (", ..." if len(self.names) > 20 else "")
        raise SceneError(f"{self.path}: there is no node {name!r}; its nodes are {have}")

    @property
    def duration_s(self) -> float:
        """The end of the last key of every animation (0: nothing moves)."""
        return max((float(c[3][-1]) for clip in self.clips for c in clip.channels), default=0.0)

    def channel_times(self) -> dict:
        """{node position: (first key s, last key s)} of the nodes an animation moves directly."""
        out = {}
        for clip in self.clips:
            for node, _, _, keys, _ in clip.channels:
                lo, hi = out.get(node, (np.inf, -np.inf))
                out[node] = (min(lo, float(keys[0])), max(hi, float(keys[-1])))
        return out

    def animated(self) -> dict:
        """{node position: (first, last) s} of every node whose world pose changes: its own channels' times
        joined with its ancestors'."""
        own, out = self.channel_times(), {}
        for k, p in enumerate(self.parents):
            spans = [s for s in (own.get(k), out.get(p) if p >= 0 else None) if s is not None]
            if spans:
                out[k] = (min(s[0] for s in spans), max(s[1] for s in spans))
        return out

    def locals(self, times, nodes=None) -> np.ndarray:
        """(T, N, 4, 4) each node's transform in its parent's frame at times (T,) s (nodes: only these
        positions, in their order)."""
        t = np.atleast_1d(np.asarray(times, float))
        nodes = range(len(self.nodes)) if nodes is None else list(nodes)
        column = {k: i for i, k in enumerate(nodes)}
        trs = [np.broadcast_to(np.array([getattr(self.nodes[k], f) for k in nodes], float), (len(t), len(nodes), w)).copy()
               for f, w in (("translation", 3), ("rotation", 4), ("scale", 3))]
        for clip in self.clips:            # a later animation keying the same node and path wins
            for node, path, kind, keys, values in clip.channels:
                if node in column:
                    trs[_SLOT[path]][:, column[node]] = sample_channel(keys, values, kind, t, path == "rotation")
        out = np.zeros((len(t), len(nodes), 4, 4))
        out[..., :3, :3] = geometry.quaternion_matrix(trs[1]) * trs[2][..., None, :]
        out[..., :3, 3] = trs[0]
        out[..., 3, 3] = 1.0
        return out

    def worlds(self, times) -> np.ndarray:
        """(T, N, 4, 4) every node's world transform at times (T,) s (parents come first)."""
        out = self.locals(times)
        for k, p in enumerate(self.parents):
            if p >= 0:
                out[:, k] = out[:, p] @ out[:, k]
        return out

    def world(self, node: int, times) -> np.ndarray:
        """(T, 4, 4) node position `node`'s world transform at times (T,) s, its scale included: its chain of
        parents only (a target's pose is asked often; `worlds` poses every node of the set)."""
        chain = [node]
        while self.parents[chain[-1]] >= 0:
            chain.append(self.parents[chain[-1]])
        local = self.locals(times, chain[::-1])
        out = local[:, 0]
        for i in range(1, len(chain)):
            out = out @ local[:, i]
        return out

    def rigid(self, node: int, times) -> np.ndarray:
        """(T, 4, 4) node `node`'s world rotation and position without its scale (a camera's pose)."""
        out = self.world(node, times).copy()
        out[:, :3, :3] /= np.maximum(np.linalg.norm(out[:, :3, :3], axis=1, keepdims=True), 1e-12)
        return out

    def subtree(self, node: int) -> list:
        """[node, then every node under it]."""
        out = {node}
        for k in range(node + 1, len(self.parents)):    # depth-first: its descendants follow it
            if self.parents[k] not in out:
                break
            out.add(k)
        return sorted(out)

    def points(self, node: int | None, times) -> list:
        """[(T, V, 3) world vertices of each mesh part on node `node` or under it (None: every part)] at
        times (T,) s (a skinned part by its skin)."""
        world = self.worlds(times)
        under = set(range(len(self.names))) if node is None else set(self.subtree(node))
        out = [geometry.apply(world[:, p.joint][:, None], p.positions[None].astype(float))
               for p in self.mesh.rigid if p.joint in under]
        files = {self.node_index[k] for k in under}
        out.extend(self.skinned(p, world)[0] for p in self.mesh.skinned if p.node in files)
        return out

    def skinned(self, part, world: np.ndarray) -> tuple:
        """((T, V, 3) positions, (T, V, 3) unit normals) of a skinned part posed by the nodes' world
        transforms (T, N, 4, 4) (`worlds`): linear blend skinning."""
        m = np.einsum("vk,tvkab->tvab", part.weights, (world[:, part.joint_index] @ part.inverse_bind)[:, part.joints])
        positions = np.einsum("tvab,vb->tva", m[..., :3, :3], part.positions.astype(float)) + m[..., :3, 3]
        normals = np.einsum("tvab,vb->tva", m[..., :3, :3], part.normals.astype(float))
        return positions, normals / np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-12)

    def bounds(self, node: int, times) -> np.ndarray:
        """(T, 2, 3) the world box (min, max) of node `node`'s meshes and its descendants' at times (T,) s;
        a node with none: its own position twice."""
        pts = self.points(node, times)
        if not pts:
            here = self.world(node, times)[:, :3, 3]
            return np.stack([here, here], axis=1)
        allp = np.concatenate(pts, axis=1)
        return np.stack([allp.min(axis=1), allp.max(axis=1)], axis=1)

    def extent(self, node: int) -> np.ndarray:
        """(2, 3) the box (min, max) of node `node`'s meshes and its descendants' at t = 0 in the node's own
        rigid frame (metres along its axes; zeros for a node with none): a target's default offset range."""
        pts = self.points(node, [0.0])
        if not pts:
            return np.zeros((2, 3))
        local = geometry.apply(np.linalg.inv(self.rigid(node, [0.0])[0]), np.concatenate(pts, axis=1)[0])
        return np.stack([local.min(axis=0), local.max(axis=0)])

    def size_m(self) -> np.ndarray:
        """(3,) the world size (x, y, z) of all its meshes at t = 0 (zeros: no mesh)."""
        pts = self.points(None, [0.0])
        if not pts:
            return np.zeros(3)
        allp = np.concatenate(pts, axis=1)[0]
        return allp.max(axis=0) - allp.min(axis=0)

    def units_problem(self) -> str | None:
        """Why its contents cannot be in metres (taller than MAX_HEIGHT_M), as one line, or None."""
        height = float(self.size_m()[1])
        if height <= MAX_HEIGHT_M:
            return None
        return (f"{self.path}: its contents are {height:.0f} m tall, so the set is not in metres (centimetres "
                "read as metres?); export it in metres (Blender: unit scale 1.0 and Apply Scale; Unity: "
                "convert units; Godot: the scene in metres)")
