"""Protobuf wire format in bulk: encode and decode a whole batch of per-tick messages at once.

Per-message protobuf serialisation in Python costs microseconds per message, and a 60 s run at 1 kHz
logs a quarter of a million of them. The per-tick messages have a fixed layout (the same fields in
the same order every time), so a batch is encoded as arrays, never message by message:

* flat signal messages (:func:`flat_schema`): ``double t = 1`` then one ``double`` per column. Every
  field is written, zeros included (valid: parsers accept explicit defaults), so each message is a
  fixed-size record: a numpy structured array encodes a batch (:func:`encode_flat`) and
  ``np.frombuffer`` decodes it (:func:`decode_flat`);
* ``foxglove.FrameTransforms``: its timestamps are varints whose width changes from tick to tick,
  so a small compiled kernel writes it (:func:`encode_stamped_items`) and reads it back
  (:func:`decode_stamped_items`).

Wire format (https://protobuf.dev/programming-guides/encoding/): a field is a varint key
``(number << 3) | wire_type`` then its value; ``double`` is wire type 1 (8 bytes little-endian),
integers are varints (type 0), strings and sub-messages are length-delimited (type 2).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from workbench.errors import ParameterError

_WT_VARINT, _WT_I64, _WT_LEN = 0, 1, 2
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
PACKAGE = "workbench"
"""Protobuf package of the generated flat message types."""
TIME_FIELD = "t"
"""Name of the field (number 1) that carries the sample time in seconds in every flat message."""


def varint_bytes(value: int) -> bytes:
    """Minimal varint encoding of one non-negative integer (negative ones as 64-bit two's complement)."""
    value &= (1 << 64) - 1
    out = bytearray()
    while True:
        byte, value = value & 0x7F, value >> 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def tag(number: int, wire_type: int) -> bytes:
    """Encoded field key."""
    return varint_bytes((number << 3) | wire_type)


def encode_stamped_items(time_ns, heads: list[bytes], groups, values) -> list[bytes]:
    """n messages, each a repeated field 1 of m sub-messages ``{timestamp = 1, <head>, <double groups>}``.

    This is the layout of ``foxglove.FrameTransforms``: ``transforms = 1`` of FrameTransform with
    ``timestamp = 1``, the constant frame-id strings as ``head``, then ``translation`` (Vector3) and
    ``rotation`` (Quaternion) as double groups. Zero doubles are left out, as proto3 encoders do.

    Parameters
    ----------
    time_ns : ndarray of int64, shape (n,)
        Stamps; written as ``google.protobuf.Timestamp`` (seconds 1, nanos 2, floor division).
    heads : list of m bytes
        Pre-encoded constant fields of each item (after the timestamp).
    groups : list of (field number, value count)
        Sub-messages of doubles numbered 1..count, e.g. ``[(4, 3), (5, 4)]``.
    values : ndarray, shape (n, m, sum of counts)
    """
    t = np.asarray(time_ns, dtype=np.int64)
    sec = np.floor_divide(t, 1_000_000_000)
    width = max((len(h) for h in heads), default=0)
    head_arr = np.zeros((len(heads), max(width, 1)), np.uint8)
    for j, h in enumerate(heads):
        head_arr[j, :len(h)] = np.frombuffer(h, np.uint8)
    if any(num >= 16 or count > 14 for num, count in groups):
        raise ValueError("encode_stamped_items: one-byte keys and lengths only")
    keys = np.array([tag(num, _WT_LEN)[0] for num, _ in groups], dtype=np.int64)
    counts = np.array([c for _, c in groups], dtype=np.int64)
    vals = np.ascontiguousarray(values, dtype="<f8")
    from workbench.io.log._kernels import encode_stamped  # numba: imported only when writing frames

    buf, sizes = encode_stamped(sec, t - sec * 1_000_000_000, head_arr,
                                np.array([len(h) for h in heads], np.int64), vals, keys, counts)
    data = buf.tobytes()
    ends = np.cumsum(sizes).tolist()
    return [data[a:b] for a, b in zip([0] + ends[:-1], ends, strict=True)]


def decode_stamped_items(data: bytes, sizes, names: list[str], groups):
    """Decode messages laid out as in :func:`encode_stamped_items` (any field order, zeros omitted).

    Parameters
    ----------
    data : bytes
        The messages back to back.
    sizes : ndarray of int, shape (n,)
    names : list of str
        Expected string field 3 (child frame id) of the items, in order.
    groups : list of (field number, value count)

    Returns
    -------
    (values (n, m, sum of counts), stamps (n, m) int64 ns), or None if a message does not fit
    (other items, other order), for the caller to decode with the protobuf library.
    """
    sizes = np.asarray(sizes, dtype=np.int64)
    starts = np.zeros(sizes.size + 1, np.int64)
    np.cumsum(sizes, out=starts[1:])
    encoded = [x.encode() for x in names]
    name_arr = np.zeros((len(names), max([len(e) for e in encoded] + [1])), np.uint8)
    for j, e in enumerate(encoded):
        name_arr[j, :len(e)] = np.frombuffer(e, np.uint8)
    values = np.zeros((sizes.size, len(names), sum(c for _, c in groups)))
    stamps = np.zeros((sizes.size, len(names)), np.int64)
    from workbench.io.log._kernels import decode_stamped

    ok = decode_stamped(np.frombuffer(data, np.uint8), starts, name_arr, np.array([len(e) for e in encoded], np.int64),
                        np.array([g for g, _ in groups], np.int64), np.array([c for _, c in groups], np.int64),
                        values, stamps)
    return (values, stamps) if ok else None


def string_field(number: int, text: str) -> bytes:
    """An encoded string field."""
    data = text.encode()
    return tag(number, _WT_LEN) + varint_bytes(len(data)) + data


# --------------------------------------------------------------------------------------------- flat messages
def message_name(topic: str) -> str:
    """Protobuf message name derived from a topic: ``/joint_state`` -> ``JointState``."""
    parts = [p for p in re.split(r"[^A-Za-z0-9]+", topic) if p]
    name = "".join(p[:1].upper() + p[1:] for p in parts)
    if not name:
        raise ParameterError(f"topic {topic!r}: needs at least one letter or digit")
    return name if name[0].isalpha() else "T" + name


def flat_units(fields: dict, columns: dict | None, units: dict) -> dict[str, str]:
    """``{flat field name: unit}`` for :func:`flat_columns`' names, from a unit per field (a
    string for all its columns, or one string per column); fields without a unit are left out."""
    unknown = set(units) - set(fields)
    if unknown:
        raise ParameterError(f"units: no field named {sorted(unknown)[0]!r}")
    out = {}
    for name, unit in units.items():
        width = np.shape(fields[name])[1] if np.ndim(fields[name]) == 2 else 0
        if not width:
            if not isinstance(unit, str):
                raise ParameterError(f"units[{name!r}]: field is 1-D, give one unit")
            out[name] = unit
            continue
        labels = list((columns or {}).get(name, range(width)))
        per = [unit] * width if isinstance(unit, str) else list(unit)
        if len(per) != width:
            raise ParameterError(f"units[{name!r}]: {len(per)} units for {width} columns")
        out.update({f"{name}_{c}": u for c, u in zip(labels, per, strict=True)})
    return {k: v for k, v in out.items() if v}


def flat_columns(fields: dict, columns: dict | None, n: int) -> tuple[list[str], np.ndarray]:
    """Flatten ``{name: (n,) or (n, k)}`` into field names and an (n, m) float array.

    A (n, k) array becomes k fields ``name_<col>`` with ``columns[name]`` as the column labels,
    else ``name_0 .. name_{k-1}``.
    """
    columns = columns or {}
    unknown = set(columns) - set(fields)
    if unknown:
        raise ParameterError(f"columns: no field named {sorted(unknown)[0]!r}")
    names, blocks = [], []
    for name, arr in fields.items():
        a = np.asarray(arr, dtype=float)
        if a.ndim == 0 or a.shape[0] != n or a.ndim > 2:
            raise ParameterError(f"fields[{name!r}]: expected shape ({n},) or ({n}, k), got {a.shape}")
        if a.ndim == 1:
            if name in columns:
                raise ParameterError(f"columns[{name!r}]: field is 1-D, it has no columns")
            names.append(name)
            blocks.append(a[:, None])
            continue
        labels = list(columns.get(name, range(a.shape[1])))
        if len(labels) != a.shape[1]:
            raise ParameterError(f"columns[{name!r}]: {len(labels)} labels for {a.shape[1]} columns")
        names += [f"{name}_{c}" for c in labels]
        blocks.append(a)
    for name in names:
        if not _IDENT.match(name):
            raise ParameterError(f"field {name!r}: must be a valid identifier (letters, digits, _)")
    if TIME_FIELD in names:
        raise ParameterError(f"field {TIME_FIELD!r}: reserved for the sample time")
    dup = {x for x in names if names.count(x) > 1}
    if dup:
        raise ParameterError(f"field {sorted(dup)[0]!r}: given twice")
    values = np.concatenate(blocks, axis=1) if blocks else np.zeros((n, 0))
    return names, values


@dataclass(frozen=True)
class FlatType:
    """A generated flat message type: ``double t = 1`` then one double per name (numbers 2, 3, …)."""

    full_name: str
    names: tuple[str, ...]
    schema: bytes
    """Serialized ``FileDescriptorSet`` (the MCAP schema data)."""

    @property
    def record_dtype(self) -> np.dtype:
        """numpy dtype of one encoded message (key bytes then value, for every field)."""
        spec = []
        for i, name in enumerate((TIME_FIELD,) + self.names):
            spec += [(f"k{i}", np.uint8, (len(tag(i + 1, _WT_I64)),)), (name, "<f8")]
        return np.dtype(spec)

    @property
    def keys(self) -> np.ndarray:
        """The key bytes every record must contain, concatenated in field order."""
        return np.frombuffer(b"".join(tag(i + 1, _WT_I64) for i in range(len(self.names) + 1)), np.uint8)


def flat_schema(name: str, field_names) -> FlatType:
    """Build the self-describing schema of a flat message with ``google.protobuf.descriptor_pb2``.

    Parameters
    ----------
    name : str
        Message name (package :data:`PACKAGE`).
    field_names : sequence of str
        Double fields after ``t``, numbered 2, 3, … in this order.
    """
    from google.protobuf import descriptor_pb2

    f = descriptor_pb2.FileDescriptorProto(name=f"{PACKAGE}/{name}.proto", package=PACKAGE, syntax="proto3")
    msg = f.message_type.add(name=name)
    dbl, opt = descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE, descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL
    for i, fname in enumerate((TIME_FIELD,) + tuple(field_names)):
        msg.field.add(name=fname, number=i + 1, type=dbl, label=opt)
    fds = descriptor_pb2.FileDescriptorSet(file=[f])
    return FlatType(f"{PACKAGE}.{name}", tuple(field_names), fds.SerializeToString())


def encode_flat(ftype: FlatType, t_s: np.ndarray, values: np.ndarray) -> tuple[bytes, int]:
    """Encode n flat messages; returns the concatenated bytes and the record size."""
    dtype = ftype.record_dtype
    rec = np.empty(len(t_s), dtype=dtype)
    keys = ftype.keys
    pos = 0
    for i, name in enumerate((TIME_FIELD,) + ftype.names):
        k = dtype[f"k{i}"].shape[0]
        rec[f"k{i}"] = keys[pos:pos + k]
        pos += k
        rec[name] = t_s if i == 0 else values[:, i - 1]
    return rec.tobytes(), dtype.itemsize


def decode_flat(ftype: FlatType, data: bytes, count: int) -> dict[str, np.ndarray] | None:
    """Decode ``count`` concatenated fixed-size records; None if they are not in our exact layout.

    None means another encoder wrote them (e.g. one that skips zero fields); the caller then falls
    back to the protobuf library.
    """
    dtype = ftype.record_dtype
    if len(data) != count * dtype.itemsize:
        return None
    rec = np.frombuffer(data, dtype=dtype, count=count)
    expected = ftype.keys
    pos = 0
    for i in range(len(ftype.names) + 1):
        k = dtype[f"k{i}"].shape[0]
        if count and not np.array_equal(rec[f"k{i}"], np.broadcast_to(expected[pos:pos + k], (count, k))):
            return None
        pos += k
    return {name: rec[name].astype(float) for name in (TIME_FIELD,) + ftype.names}
