"""The 3D scene: frame transforms per tick and the antenna's outline, as Foxglove protobuf messages.

Frame tree (names as in DESIGN.md; a transform ``parent -> child`` gives the child's pose in the parent)::

    world ─► vehicle ─► azimuth ─► cross_level ─► elevation ─► dish      (/tf each tick, /tf_static)
      └────► line_of_sight                                                (/tf, when given)

``azimuth``, ``cross_level`` and ``elevation`` are the DH frames 1, 2, 3 of
:func:`workbench.models.kinematics.joint_frames` (frame 3, which the kinematics calls the dish frame, rides on
the elevation body). ``dish`` is a static identity child of ``elevation`` so that a later boresight or
feed offset has a frame of its own; the outline of the dish is drawn in it. ``line_of_sight`` sits at
the dish centre with its z axis along the line of sight to the satellite.

Rerun's MCAP importer turns ``foxglove.FrameTransforms`` into ``Transform3D`` rows with parent and child
frame names and ``foxglove.PointCloud`` into ``Points3D`` attached to the cloud's ``frame_id``; a 3D
view only opens for entities with geometry, hence the outlines. Quaternions are scalar-first
``[w, x, y, z]`` inside the project and ``x, y, z, w`` in Foxglove messages: converted here only.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from workbench.io.log import wire
from workbench.models.kinematics import DHParams, joint_frames, link_transforms, rpy_matrix

DH_FRAMES = ("azimuth", "cross_level", "elevation")
"""Names of DH frames 1, 2, 3 in the logs."""
BODY_FRAMES = ("vehicle", "azimuth", "cross_level", "dish")
"""Frames that carry an outline (``/geometry/<name>``)."""
LOS_FRAME = "line_of_sight"


def _quat(rot: Rotation) -> np.ndarray:
    """Scalar-first ``[w, x, y, z]`` (the project's convention) of a scipy rotation."""
    return rot.as_quat(scalar_first=True)


def _z_to(v) -> Rotation:
    """Shortest rotation taking +z onto each direction ``v`` (..., 3)."""
    v = np.asarray(v, dtype=float)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    axis = np.cross([0.0, 0.0, 1.0], v)
    s = np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = np.arctan2(s[..., 0], v[..., 2])
    # At v = -z the axis vanishes and any half turn about a horizontal axis will do.
    axis = np.where(s > 1e-12, axis / np.maximum(s, 1e-300), [1.0, 0.0, 0.0])
    return Rotation.from_rotvec(axis * angle[..., None])


def dh_links(q, dh: DHParams | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """Link transforms ``A_i`` of eq. (3) as (translation (n, 3), quaternion [w, x, y, z] (n, 4))."""
    return [(A[..., :3, 3], _quat(Rotation.from_matrix(A[..., :3, :3])))
            for A in link_transforms(q, dh)]


def chain_transforms(q, vehicle_rpy, dh: DHParams | None = None, vehicle_position=None, line_of_sight=None):
    """Per-tick transforms of the frame tree.

    Returns
    -------
    list of (parent, child, translation (n, 3), quaternion [w, x, y, z] (n, 4))
    """
    q = np.asarray(q, dtype=float)
    n = q.shape[0]
    pw = np.zeros((n, 3)) if vehicle_position is None else np.broadcast_to(
        np.asarray(vehicle_position, dtype=float), (n, 3))
    qw = _quat(Rotation.from_matrix(rpy_matrix(vehicle_rpy)))
    links = dh_links(q, dh)
    names = ("vehicle",) + DH_FRAMES
    out = [("world", "vehicle", pw, qw)]
    out += [(names[i], names[i + 1], t, r) for i, (t, r) in enumerate(links)]
    if line_of_sight is not None:
        # Dish centre in world: compose the translations outward, p = t1 + R1 (t2 + R2 t3).
        p = links[2][0]
        for t, r in (links[1], links[0], (pw, qw)):
            p = t + Rotation.from_quat(r, scalar_first=True).apply(p)
        los = np.broadcast_to(np.asarray(line_of_sight, dtype=float), (n, 3))
        out.append(("world", LOS_FRAME, p, _quat(_z_to(los))))
    return out


def encode_frame_transforms(time_ns, transforms) -> list[bytes]:
    """Encode one ``foxglove.FrameTransforms`` per tick holding all ``transforms`` (bulk, compiled).

    Field numbers from foxglove/FrameTransform.proto: timestamp 1, parent_frame_id 2, child_frame_id 3,
    translation 4 (Vector3 x y z = 1 2 3), rotation 5 (Quaternion x y z w = 1 2 3 4);
    FrameTransforms.transforms is field 1.
    """
    heads = [wire.string_field(2, parent) + wire.string_field(3, child) for parent, child, _, _ in transforms]
    values = np.stack([np.concatenate([np.asarray(tr, float), np.asarray(q, float)[:, [1, 2, 3, 0]]], axis=1)
                       for _, _, tr, q in transforms], axis=1)
    return wire.encode_stamped_items(time_ns, heads, [(4, 3), (5, 4)], values)


# --------------------------------------------------------------------------------------------- outlines
def _segment(a, b, step=0.01) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    k = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
    return a + np.linspace(0.0, 1.0, k)[:, None] * (b - a)


def _polyline(points, step=0.01) -> np.ndarray:
    return np.concatenate([_segment(p, q, step) for p, q in zip(points[:-1], points[1:], strict=True)])


def _circle(centre, radius, u, v, step=0.01) -> np.ndarray:
    k = max(12, int(np.ceil(2 * np.pi * radius / step)))
    a = np.linspace(0.0, 2 * np.pi, k, endpoint=False)[:, None]
    return np.asarray(centre, float) + radius * (np.cos(a) * np.asarray(u, float) + np.sin(a) * np.asarray(v, float))


def _to_frame(T_vehicle_k, pts_vehicle) -> np.ndarray:
    """Home-pose vehicle coordinates -> body-frame coordinates (the outline then rides with the body)."""
    R, p = T_vehicle_k[:3, :3], T_vehicle_k[:3, 3]
    return (pts_vehicle - p) @ R


GREY, ORANGE, BLUE, WHITE, RED, GREEN = ((0.6, 0.6, 0.6), (1.0, 0.6, 0.1), (0.3, 0.6, 1.0),
                                         (0.9, 0.9, 0.95), (1.0, 0.2, 0.2), (0.2, 0.9, 0.3))


def outlines(dh: DHParams | None = None, dish_diameter: float = 0.6, boresight_length: float = 1.5,
             los_length: float = 3.0) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Outline points and RGB colours of each body, in that body's frame.

    Bodies other than the dish are drawn in vehicle coordinates at the home pose q = 0 and mapped into
    their own frame with ``T_vehicle_k(0)^-1``, which makes them rigidly attached to their body for
    any DH parameters. The dish rim and boresight are drawn directly in the dish frame (boresight +z).

    Returns
    -------
    dict
        frame name -> (points (m, 3) [m], colours (m, 3) in [0, 1]).
    """
    F0 = joint_frames(np.zeros(3), dh)
    c = F0[1, :3, 3]  # azimuth / cross-level centre
    z1, z2 = F0[1, :3, 2], F0[2, :3, 2]  # cross-level and elevation axes at home
    ex, ey, ez = np.eye(3)
    base = _polyline(np.array([[-0.6, -0.45, 0], [0.6, -0.45, 0], [0.6, 0.45, 0], [-0.6, 0.45, 0],
                               [-0.6, -0.45, 0]]))
    heading = _segment([0.6, 0, 0], [0.9, 0, 0])
    h = 0.03
    turntable = np.concatenate([_circle([0, 0, h], 0.35, ex, ey), _segment([0, 0, h], [0.35, 0, h]),
                                _segment([0, 0, h], c)])
    yoke = np.concatenate([_segment(c - 0.35 * z2, c + 0.35 * z2), _segment(c - 0.25 * z1, c)])
    r = dish_diameter / 2
    rim = _circle([0, 0, 0.1], r, ex, ey)
    spokes = np.concatenate([_segment([0, 0, 0], [s * r, t * r, 0.1]) for s, t in ((1, 0), (-1, 0), (0, 1), (0, -1))])
    bore = _segment([0, 0, 0], boresight_length * ez)
    los = _segment([0, 0, 0], los_length * ez, step=0.02)

    def paint(*parts):
        pts = np.concatenate([p for p, _ in parts])
        col = np.concatenate([np.broadcast_to(np.asarray(k, float), p.shape) for p, k in parts])
        return pts, col

    return {
        "vehicle": paint((base, GREY), (heading, RED)),
        "azimuth": paint((_to_frame(F0[1], turntable), ORANGE)),
        "cross_level": paint((_to_frame(F0[2], yoke), BLUE)),
        "dish": paint((rim, WHITE), (spokes, WHITE), (bore, RED)),
        LOS_FRAME: paint((los, GREEN)),
    }


def encode_point_cloud(time_ns: int, frame_id: str, points, colours) -> bytes:
    """One ``foxglove.PointCloud`` (float32 x y z, uint8 red green blue alpha) via the Foxglove SDK."""
    from foxglove.messages import (
        PackedElementField as F,
        PackedElementFieldNumericType as T,
        PointCloud,
        Timestamp,
    )

    pts = np.asarray(points, dtype="<f4")
    rec = np.empty(len(pts), dtype=[("xyz", "<f4", (3,)), ("rgba", "u1", (4,))])
    rec["xyz"] = pts
    rec["rgba"][:, :3] = np.round(np.clip(colours, 0, 1) * 255)
    rec["rgba"][:, 3] = 255
    fields = [F(name=k, offset=4 * i, type=T.Float32) for i, k in enumerate("xyz")]
    fields += [F(name=k, offset=12 + i, type=T.Uint8) for i, k in enumerate(("red", "green", "blue", "alpha"))]
    sec, nsec = divmod(int(time_ns), 1_000_000_000)
    return PointCloud(timestamp=Timestamp(sec, nsec), frame_id=frame_id, point_stride=rec.itemsize,
                      fields=fields, data=rec.tobytes()).encode()
