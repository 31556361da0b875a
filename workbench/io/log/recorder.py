"""Streaming MCAP recorder: one file per run, fed batch by batch while the simulation runs.

The writer is the Foxglove SDK's MCAP writer (Rust core, chunked, zstd or lz4): about four times the
message rate of the pure-Python ``mcap`` writer here, which is what lets a 1 kHz run log at full rate.
Messages are protobuf with the schema embedded as a ``FileDescriptorSet``, so any MCAP reader decodes
them without our code. Per-tick messages are encoded in bulk with numpy (:mod:`workbench.io.log.wire`);
Python touches each message only to hand it to the writer.

Within one batch a topic's messages are written in time order, topic after topic; chunks of different
topics therefore overlap in time. That is valid MCAP (readers merge by log time through the index).
"""

from __future__ import annotations

import json
import os
from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from workbench.errors import ParameterError, WorkbenchError
from workbench.io.log import scene, wire

if TYPE_CHECKING:
    from foxglove import Channel

TF_TOPIC, TF_STATIC_TOPIC, GEOMETRY_PREFIX = "/tf", "/tf_static", "/geometry/"
STATUS_COMPLETE, STATUS_INCOMPLETE = "complete", "incomplete"


def _times(time_ns, n: int | None = None) -> np.ndarray:
    t = np.asarray(time_ns)
    if t.ndim != 1 or (n is not None and t.shape[0] != n):
        raise ParameterError(f"time_ns: expected shape ({n if n is not None else 'n'},), got {t.shape}")
    if t.size and not np.issubdtype(t.dtype, np.integer):
        raise ParameterError(f"time_ns: expected integer nanoseconds, got dtype {t.dtype}")
    t = t.astype(np.int64)
    if t.size and t.min() < 0:
        raise ParameterError("time_ns: must be >= 0 (MCAP log times are unsigned)")
    return t


def _rows(x, name: str, n: int, k: int) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (n, k):
        raise ParameterError(f"{name}: expected shape ({n}, {k}), got {a.shape}")
    return a


def _check_record(name, record) -> None:
    if not isinstance(name, str) or not isinstance(record, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in record.items()):
        raise ParameterError(f"metadata {name!r}: expected a name and a dict of str to str")


class Recorder:
    """Write one simulation run to an MCAP file, streaming.

    The file is written as ``path + ".part"`` and renamed to ``path`` by :meth:`close`, so a file with
    the final name is always complete. Used as a context manager, an exception inside the block still
    closes the log, with status ``incomplete`` and the exception as the reason.

    Parameters
    ----------
    path : str or Path
        Destination ``.mcap`` file; its folder is created if missing.
    metadata : dict of str to dict of str to str, optional
        Metadata records written at once (e.g. ``{"scenario": {...}, "run": {...}}``).
    overwrite : bool
        Replace an existing file at ``path``; without it an existing file is an error.
    compression : {"zstd", "lz4", None}
        Chunk compression.
    compression_level : int
        zstd level; 1 (the default here) compresses these logs almost as well as zstd's default 3
        in about half the time, and compression is a large part of the logging cost.
    chunk_size : int
        Target uncompressed chunk size [bytes].

    Examples
    --------
    >>> with Recorder("run.mcap", {"run": {"seed": "1"}}) as rec:          # doctest: +SKIP
    ...     rec.write_static_geometry()
    ...     rec.write_frames(t_ns, q, vehicle_rpy, line_of_sight=los)
    ...     rec.write_signals("/joints", t_ns, {"q": q}, {"q": AXES})
    """

    def __init__(self, path, metadata: dict[str, dict[str, str]] | None = None, *, overwrite: bool = False,
                 compression: str | None = "zstd", compression_level: int = 1, chunk_size: int = 4 << 20):
        import foxglove
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions

        self.path = Path(path)
        self.part_path = self.path.with_name(self.path.name + ".part")
        if self.path.exists() and not overwrite:
            raise WorkbenchError(f"{self.path}: already exists (--force replaces it; overwrite=True in Python)")
        codecs = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, None: None}
        if compression not in codecs:
            raise ParameterError(f"compression: expected 'zstd', 'lz4' or None, got {compression!r}")
        for name, record in (metadata or {}).items():
            _check_record(name, record)  # before the file exists: a bad call leaves nothing behind
        self.overwrite = overwrite
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # A private context: channels of this recorder go to this file only, whatever else logs.
        self._ctx = foxglove.Context()
        options = MCAPWriteOptions(compression=codecs[compression], compression_level=compression_level,
                                   chunk_size=chunk_size, profile="")
        try:
            self._writer = foxglove.open_mcap(str(self.part_path), allow_overwrite=True, context=self._ctx,
                                              writer_options=options)
        except Exception as exc:  # the SDK raises its own error types for I/O problems
            raise WorkbenchError(f"{self.part_path}: cannot open for writing ({exc})") from exc
        self._channels: dict[str, Channel] = {}
        self._flat: dict[str, wire.FlatType] = {}
        self._names: dict[str, str] = {}  # message name -> topic, to keep generated names unique
        self._status: tuple[str, str] | None = None
        self._closed = False
        self.message_count = 0
        for name, record in (metadata or {}).items():
            self.set_metadata(name, record)

    # ----------------------------------------------------------------------------------------- plumbing
    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None and self._status is None:
            reason = "interrupted" if issubclass(exc_type, KeyboardInterrupt) else f"{exc_type.__name__}: {exc}"
            self.set_status(STATUS_INCOMPLETE, reason)
        self.close()

    def _check_open(self):
        if self._closed:
            raise WorkbenchError(f"{self.path}: recorder is closed")

    def _channel(self, topic: str, schema_name: str, schema_data: bytes, metadata: dict | None = None):
        from foxglove import Channel, Schema

        ch = self._channels.get(topic)
        if ch is None:
            ch = Channel(topic, schema=Schema(name=schema_name, encoding="protobuf", data=schema_data),
                         message_encoding="protobuf", context=self._ctx, metadata=metadata)
            self._channels[topic] = ch
        elif ch.schema_name() != schema_name:
            raise ParameterError(f"topic {topic!r}: already carries {ch.schema_name()}, not {schema_name}")
        return ch

    def _log(self, channel, messages, times: np.ndarray) -> None:
        # The bound Rust method, driven by map() inside deque(): no Python frame per message, which
        # is most of what is left to save at ~1 µs a message.
        deque(map(channel.base.log, messages, times.tolist()), maxlen=0)
        self.message_count += len(times)

    # ----------------------------------------------------------------------------------------- records
    def set_metadata(self, name: str, record: dict[str, str]) -> None:
        """Write an MCAP metadata record (string keys and values); several records may share a name."""
        self._check_open()
        _check_record(name, record)
        self._writer.write_metadata(name, dict(record))

    def set_kpis(self, kpis: dict) -> None:
        """Write the ``kpis`` metadata record: each value JSON-encoded (numbers stay numbers)."""
        self.set_metadata("kpis", {k: json.dumps(v) for k, v in kpis.items()})

    def set_status(self, status: str, reason: str = "") -> None:
        """Say how the run ended; written as metadata ``status`` at :meth:`close` (default complete)."""
        if status not in (STATUS_COMPLETE, STATUS_INCOMPLETE):
            raise ParameterError(f"status: expected {STATUS_COMPLETE!r} or {STATUS_INCOMPLETE!r}, got {status!r}")
        self._status = (status, str(reason))

    def write_signals(self, topic: str, time_ns, fields: dict, columns: dict | None = None,
                      units: dict | None = None) -> None:
        """Write n samples of a group of numeric signals as n flat protobuf messages.

        The message type (package ``workbench``, name from the topic: ``/joint_state`` ->
        ``workbench.JointState``) is generated on the first call for the topic: ``double t = 1``
        (time [s]) then one ``double`` per column, in the order given; later calls must give the
        same fields. Log time is ``time_ns``.

        Parameters
        ----------
        topic : str
            e.g. ``"/joints"``.
        time_ns : ndarray of int, shape (n,)
            Sample times [ns].
        fields : dict of str to ndarray, shape (n,) or (n, k)
            A (n, k) array becomes k fields ``name_<label>``.
        columns : dict of str to list of str, optional
            Column labels per 2-D field (e.g. ``{"q": ["azimuth", "cross_level", "elevation"]}``);
            default ``0 .. k-1``.
        units : dict of str to str or sequence of str, optional
            The unit per field (one for all its columns, or one per column): ``{"q": "rad"}``.
            Carried by the channel's ``units`` metadata as ``{flat field name: unit}``, which
            :func:`~workbench.io.log.read_log` returns as ``Log.units`` and the viewer uses to
            draw angles in degrees.
        """
        self._check_open()
        t = _times(time_ns)
        names, values = wire.flat_columns(fields, columns, t.shape[0])
        flat_units = wire.flat_units(fields, columns, units) if units else {}
        ftype = self._flat.get(topic)
        if ftype is None:
            name = base = wire.message_name(topic)
            i = 2
            while name in self._names:
                name, i = f"{base}{i}", i + 1
            ftype = wire.flat_schema(name, names)
            self._flat[topic], self._names[name] = ftype, topic
        elif tuple(names) != ftype.names:
            raise ParameterError(f"topic {topic!r}: fields {names} differ from the first batch's {list(ftype.names)}")
        # How the flat fields regroup into the arrays given (read_log's Log.array uses it).
        groups = {k: [str(c) for c in (columns or {}).get(k, range(np.shape(v)[1]))]
                  for k, v in fields.items() if np.ndim(v) == 2}
        meta = {"columns": json.dumps(groups)}
        if flat_units:
            meta["units"] = json.dumps(flat_units)
        channel = self._channel(topic, ftype.full_name, ftype.schema, meta)
        if t.shape[0] == 0:
            return
        buf, size = wire.encode_flat(ftype, t * 1e-9, values)
        self._log(channel, [buf[i:i + size] for i in range(0, len(buf), size)], t)

    def write_frames(self, time_ns, q, vehicle_rpy, dh=None, vehicle_position=None, line_of_sight=None) -> None:
        """Write the frame tree of n ticks on ``/tf``: one ``foxglove.FrameTransforms`` per tick.

        Parameters
        ----------
        time_ns : ndarray of int, shape (n,)
        q : ndarray, shape (n, 3)
            Joint angles (azimuth, cross-level, elevation) [rad].
        vehicle_rpy : ndarray, shape (n, 3)
            Vehicle (roll, pitch, yaw) [rad] in world (ENU).
        dh : DHParams, optional
        vehicle_position : ndarray, shape (n, 3) or (3,), optional
            Vehicle origin in world [m]; default the world origin.
        line_of_sight : ndarray, shape (n, 3), optional
            Unit vector to the satellite in world; adds the ``line_of_sight`` frame.
        """
        self._check_open()
        t = _times(time_ns)
        n = t.shape[0]
        q, rpy = _rows(q, "q", n, 3), _rows(vehicle_rpy, "vehicle_rpy", n, 3)
        los = None if line_of_sight is None else _rows(line_of_sight, "line_of_sight", n, 3)
        if vehicle_position is not None and np.ndim(vehicle_position) == 2:
            _rows(vehicle_position, "vehicle_position", n, 3)
        from foxglove.messages import FrameTransforms

        channel = self._channel(TF_TOPIC, "foxglove.FrameTransforms", FrameTransforms.get_schema().data)
        if n == 0:
            return
        msgs = scene.encode_frame_transforms(t, scene.chain_transforms(q, rpy, dh, vehicle_position, los))
        self._log(channel, msgs, t)

    def write_static_geometry(self, dh=None, time_ns: int = 0, dish_diameter: float = 0.6,
                              boresight_length: float = 1.5) -> None:
        """Write the static parts of the scene once: ``/tf_static`` (elevation -> dish, identity) and
        the outline of each body on ``/geometry/<frame>`` as a ``foxglove.PointCloud`` in that frame
        (vehicle base plate, azimuth turntable, cross-level yoke, dish rim with its boresight line,
        and the line of sight, 3 m along the ``line_of_sight`` frame's z).
        """
        self._check_open()
        from foxglove.messages import (
            FrameTransform,
            FrameTransforms,
            PointCloud,
            Quaternion,
            Timestamp,
            Vector3,
        )

        t = int(_times([time_ns])[0])
        sec, nsec = divmod(t, 1_000_000_000)
        static = FrameTransforms(transforms=[FrameTransform(
            timestamp=Timestamp(sec, nsec), parent_frame_id="elevation", child_frame_id="dish",
            translation=Vector3(x=0.0, y=0.0, z=0.0), rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))])
        ch = self._channel(TF_STATIC_TOPIC, "foxglove.FrameTransforms", FrameTransforms.get_schema().data)
        self._log(ch, [static.encode()], np.array([t]))
        schema = PointCloud.get_schema().data
        for frame, (pts, col) in scene.outlines(dh, dish_diameter, boresight_length).items():
            ch = self._channel(GEOMETRY_PREFIX + frame, "foxglove.PointCloud", schema)
            self._log(ch, [scene.encode_point_cloud(t, frame, pts, col)], np.array([t]))

    # ----------------------------------------------------------------------------------------- close
    def close(self) -> None:
        """Write the status record, finalise the file (summary, indexes) and rename it to ``path``."""
        if self._closed:
            return
        status, reason = self._status or (STATUS_COMPLETE, "")
        try:
            self._writer.write_metadata("status", {"status": status, "reason": reason})
            for ch in self._channels.values():
                ch.close()
            self._writer.close()
        finally:
            self._closed = True
        if self.path.exists() and not self.overwrite:
            raise WorkbenchError(f"{self.path}: appeared while recording; the log is left at {self.part_path}")
        os.replace(self.part_path, self.path)
