"""Read a run's MCAP log back into numpy arrays, and summarise it for ``workbench info``.

The ``mcap`` package reads the file structure (summary, chunk indexes, metadata). Our flat signal
messages are fixed-size records, so for each chunk we locate a channel's messages through the chunk's
message index and decode them all at once with ``np.frombuffer`` (:func:`workbench.io.log.wire.decode_flat`);
anything else (Foxglove messages, flat messages written by another encoder) is decoded with the
protobuf library from the schema embedded in the file, never from compiled-in types.
"""

from __future__ import annotations

import io
import json
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workbench.errors import WorkbenchError
from workbench.io.log import wire
from workbench.io.log.scan import DamagedLog, check, inflate, scan

_MESSAGE_HEADER = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel id, sequence, log and publish time


@dataclass
class Log:
    """A run read back from MCAP.

    Attributes
    ----------
    path : Path
    metadata : dict of str to dict of str to str
        Metadata records by name (records sharing a name are merged, later keys win).
    topics : dict of str to dict of str to ndarray
        Per topic ``time_ns`` (int64, log time) and one array per field. Flat signal topics give the
        flattened field names (``q_azimuth`` …); ``foxglove.FrameTransforms`` gives
        ``<child>.translation`` (n, 3) and ``<child>.rotation`` (n, 4, scalar-first ``[w, x, y, z]``);
        other messages give dotted field paths.
    schemas : dict of str to str
        Schema (message type) name per topic.
    """

    path: Path
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    topics: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    schemas: dict[str, str] = field(default_factory=dict)
    columns: dict[str, dict[str, list[str]]] = field(default_factory=dict)
    units: dict[str, dict[str, str]] = field(default_factory=dict)
    """Per topic, the unit of each flat field the writer declared (``{"q_azimuth": "rad"}``)."""
    recovery: dict | None = None
    """Set by ``read_log(…, recover=True)`` on a damaged file: ``damage``, ``offset`` (the byte
    where it starts), ``size``, ``messages`` and ``topics`` (messages recovered per topic)."""

    def array(self, topic: str, name: str) -> np.ndarray:
        """A field as written: ``array("/joints", "q")`` stacks ``q_<label>`` back into (n, k)."""
        data = self._topic(topic)
        if name in data:
            return data[name]
        labels = self.columns.get(topic, {}).get(name)
        if labels is None:
            raise WorkbenchError(f"{self.path}: topic {topic!r} has no field {name!r}")
        return np.stack([data[f"{name}_{c}"] for c in labels], axis=1)

    def _topic(self, topic: str) -> dict[str, np.ndarray]:
        if topic not in self.topics:
            raise WorkbenchError(f"{self.path}: no topic {topic!r} (has {', '.join(sorted(self.topics))})")
        return self.topics[topic]


def _fail(path, what: str, exc: Exception | None = None) -> WorkbenchError:
    detail = f" ({type(exc).__name__}: {exc})" if exc is not None and str(exc) else ""
    return WorkbenchError(f"{path}: {what}{detail}")


def _open(path):
    """Open an MCAP file; (file, reader, summary), or WorkbenchError naming the file.

    The file's structure is checked first (:func:`workbench.io.log.scan.check`: footer, summary and
    data-section CRCs), so a truncated or corrupt file is a :class:`DamagedLog` error saying where.
    """
    from mcap.reader import SeekingReader

    p = Path(path)
    structure = check(p)
    f = open(p, "rb")
    try:
        reader = SeekingReader(f)
        summary = reader.get_summary()
    except Exception as exc:  # noqa: BLE001 - mcap raises several unrelated types (InvalidMagic, McapError, struct.error …)
        f.close()
        raise DamagedLog(p, f"corrupt MCAP summary ({type(exc).__name__}: {exc})",
                         structure.summary_start) from None
    if summary is None:
        f.close()
        raise DamagedLog(p, "MCAP log without a summary section (unfinished recording?)",
                         structure.summary_start)
    return f, reader, summary


def _metadata(path, reader) -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {}
    try:
        for record in reader.iter_metadata():
            out.setdefault(record.name, {}).update(record.metadata)
    except Exception as exc:  # noqa: BLE001 - the same assorted types, from a metadata record
        raise DamagedLog(path, f"corrupt metadata ({type(exc).__name__}: {exc})", 0) from None
    return out


# --------------------------------------------------------------------------------------------- decoders
def _descriptor(schema):
    """Message descriptor of a protobuf schema, from its embedded FileDescriptorSet only."""
    from google.protobuf import descriptor_pb2, descriptor_pool

    pool = descriptor_pool.DescriptorPool()
    for fd in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(fd)
    return pool.FindMessageTypeByName(schema.name)


def _repeated(f) -> bool:
    # protobuf 7 dropped FieldDescriptor.label; older releases lack is_repeated.
    rep = getattr(f, "is_repeated", None)
    return rep if rep is not None else f.label == f.LABEL_REPEATED


def _flat_type(desc) -> wire.FlatType | None:
    """Our flat layout (``double t = 1`` then doubles numbered 2, 3, …) if ``desc`` has it."""
    fields = list(desc.fields)
    if not fields or fields[0].name != wire.TIME_FIELD:
        return None
    for i, f in enumerate(fields):
        if f.number != i + 1 or f.type != f.TYPE_DOUBLE or _repeated(f):
            return None
    return wire.FlatType(desc.full_name, tuple(f.name for f in fields[1:]), b"")


def _flatten(msg, prefix: str, out: dict) -> None:
    """Append every field of ``msg`` under its dotted path (timestamps as int nanoseconds)."""
    for f in msg.DESCRIPTOR.fields:
        key, value = prefix + f.name, getattr(msg, f.name)
        rep = _repeated(f)
        if f.message_type is not None and f.message_type.full_name == "google.protobuf.Timestamp" and not rep:
            out.setdefault(key, []).append(value.seconds * 1_000_000_000 + value.nanos)
        elif f.message_type is not None and not rep:
            _flatten(value, key + ".", out)
        elif f.message_type is not None:
            for i, item in enumerate(value):
                _flatten(item, f"{key}[{i}].", out)
        elif rep:
            out.setdefault(key, []).append(list(value))
        else:
            out.setdefault(key, []).append(value)


def _frame_transforms(msgs) -> dict[str, list]:
    out: dict[str, list] = {}
    for m in msgs:
        for tf in m.transforms:
            r, t = tf.rotation, tf.translation
            out.setdefault(f"{tf.child_frame_id}.translation", []).append((t.x, t.y, t.z))
            out.setdefault(f"{tf.child_frame_id}.rotation", []).append((r.w, r.x, r.y, r.z))
    return out


def _to_arrays(lists: dict[str, list]) -> dict[str, np.ndarray]:
    out = {}
    for k, v in lists.items():
        try:
            out[k] = np.asarray(v)
        except ValueError:  # ragged (e.g. repeated fields of varying length)
            arr = np.empty(len(v), dtype=object)
            arr[:] = v
            out[k] = arr
        if out[k].dtype.kind in "SU":
            out[k] = out[k].astype(object)
    return out


def _decode_generic(desc, datas: list[bytes]) -> dict[str, np.ndarray]:
    from google.protobuf import message_factory

    cls = message_factory.GetMessageClass(desc)
    msgs = [cls.FromString(d) for d in datas]
    if desc.full_name == "foxglove.FrameTransforms":
        return _to_arrays(_frame_transforms(msgs))
    lists: dict[str, list] = {}
    for m in msgs:
        _flatten(m, "", lists)
    return _to_arrays(lists)


# --------------------------------------------------------------------------------------------- raw access
def _decompress(chunk) -> bytes:
    """A chunk's records, bounded by the size it announces (a ValueError if they do not fit)."""
    return inflate(chunk.compression, chunk.data, chunk.uncompressed_size)


def _message_index(f, offset: int) -> tuple[int, np.ndarray]:
    """(channel id, (k, 2) uint64 [log_time, offset]) of the MessageIndex record at ``offset``."""
    f.seek(offset)
    head = f.read(15)
    opcode, _, channel_id, size = struct.unpack("<BQHI", head)
    if opcode != 0x07:
        raise ValueError(f"expected a message index at byte {offset}, found opcode {opcode:#x}")
    body = f.read(size)
    if len(body) != size or size % 16:
        raise ValueError(f"message index at byte {offset} is cut short or malformed")
    return channel_id, np.frombuffer(body, dtype="<u8").reshape(-1, 2)


def _gather(chunk: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    return chunk[starts[:, None] + np.arange(width)[None, :]]


def _raw_messages(f, summary, wanted: set[int]):
    """Per channel: lists of log times (int64), payloads back to back (bytes) and payload sizes,
    one entry per chunk in file order, read through the chunks' message indexes."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk

    out: dict[int, list] = {c: [] for c in wanted}
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        todo = [c for c in ci.message_index_offsets if c in wanted]
        if not todo:
            continue
        f.seek(ci.chunk_start_offset + 9)
        record = Chunk.read(ReadDataStream(f))
        raw = _decompress(record)
        # A damaged chunk can still decompress; its CRC is what tells (a few ms per 4 MB chunk).
        if record.uncompressed_crc and zlib.crc32(raw) != record.uncompressed_crc:
            raise ValueError(f"chunk at byte {ci.chunk_start_offset}: CRC mismatch")
        chunk = np.frombuffer(raw, np.uint8)
        for c in todo:
            channel_id, index = _message_index(f, ci.message_index_offsets[c])
            if channel_id != c:
                raise ValueError(f"message index at byte {ci.message_index_offsets[c]} is for channel {channel_id}")
            index = index[np.argsort(index[:, 1], kind="stable")]  # file order = write order
            if index.size and index[-1, 1] + _MESSAGE_HEADER > chunk.size:
                raise ValueError(f"message index at byte {ci.message_index_offsets[c]} points "
                                 f"past the end of its chunk")
            offs = index[:, 1].astype(np.int64)
            sizes = _gather(chunk, offs + 1, 8).copy().view("<u8")[:, 0].astype(np.int64) - (_MESSAGE_HEADER - 9)
            if np.any(sizes < 0) or np.any(offs + _MESSAGE_HEADER + sizes > chunk.size) or \
                    np.any(chunk[offs] != 0x05):
                raise ValueError(f"chunk at byte {ci.chunk_start_offset}: a message index entry "
                                 f"does not point at a whole message")
            if sizes.size and np.all(sizes == sizes[0]):
                payload = _gather(chunk, offs + _MESSAGE_HEADER, int(sizes[0]))
            else:  # variable sizes: one flat gather index, row starts repeated over each row's bytes
                within = np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes)
                payload = chunk[np.repeat(offs + _MESSAGE_HEADER, sizes) + within]
            out[c].append((index[:, 0].astype(np.int64), payload.tobytes(), sizes))
    return out


def _indexed(summary) -> bool:
    return bool(summary.chunk_indexes) and all(ci.message_index_offsets or ci.message_index_length == 0
                                              for ci in summary.chunk_indexes)


def read_log(path, topics=None, *, recover: bool = False) -> Log:
    """Read an MCAP log written by :class:`~workbench.io.log.Recorder` (or any protobuf MCAP).

    Parameters
    ----------
    path : str or Path
    topics : iterable of str, optional
        Only these topics (default all).
    recover : bool
        On a damaged file (truncated, a corrupt chunk, no summary), read every intact message
        before the damage by a linear scan (:func:`workbench.io.log.scan.scan`) instead of failing;
        :attr:`Log.recovery` then says what was recovered and where the damage starts.

    Returns
    -------
    Log

    Raises
    ------
    WorkbenchError
        The file is missing, empty or not MCAP; :class:`~workbench.io.log.scan.DamagedLog` when it is
        truncated or corrupt (the message names the file and suggests ``--recover``).
    """
    p = Path(path)
    try:
        return _read_indexed(p, topics)
    except DamagedLog as exc:
        if not recover:
            raise
        return _log_from_scan(p, scan(p), topics, exc)


def _channel_decoders(p, log, channels, schemas, topics) -> dict:
    """Descriptor per channel id we can decode (protobuf with a usable embedded schema)."""
    wanted = None if topics is None else set(topics)
    descs = {}
    for cid, ch in channels.items():
        if wanted is not None and ch.topic not in wanted:
            continue
        schema = schemas.get(ch.schema_id)
        if schema is None or schema.encoding != "protobuf" or ch.message_encoding != "protobuf":
            continue  # not ours to decode; info() still lists it
        try:
            descs[cid] = _descriptor(schema)
        except Exception:  # noqa: BLE001 - a foreign schema the pool cannot build: not ours either
            continue
        log.schemas[ch.topic] = schema.name
        if "columns" in ch.metadata:
            try:
                log.columns[ch.topic] = json.loads(ch.metadata["columns"])
            except ValueError:
                raise WorkbenchError(f"{p}: channel {ch.topic!r}: its 'columns' metadata is not "
                                     f"JSON") from None
        if "units" in ch.metadata:
            try:
                log.units[ch.topic] = {str(k): str(v) for k, v in json.loads(ch.metadata["units"]).items()}
            except (ValueError, AttributeError):
                raise WorkbenchError(f"{p}: channel {ch.topic!r}: its 'units' metadata is not "
                                     f"a JSON object") from None
    return descs


def _decode_all(p, log, channels, descs, raw) -> None:
    for cid, desc in descs.items():
        topic = channels[cid].topic
        try:
            log.topics[topic] = _decode_channel(desc, raw[cid])
        except Exception as exc:  # noqa: BLE001 - intact bytes that do not fit their schema
            raise WorkbenchError(f"{p}: topic {topic!r}: messages do not decode as "
                                 f"{desc.full_name} ({type(exc).__name__}: {exc})") from None


def _read_indexed(p: Path, topics) -> Log:
    """The normal path: summary, chunk indexes and message indexes."""
    f, reader, summary = _open(p)
    with f:
        log = Log(p, metadata=_metadata(p, reader))
        descs = _channel_decoders(p, log, summary.channels, summary.schemas, topics)
        try:
            if _indexed(summary):
                raw = _raw_messages(f, summary, set(descs))
            else:  # no index: walk the file in log-time order, message by message
                lists: dict[int, tuple[list, list]] = {c: ([], []) for c in descs}
                chans = summary.channels
                for _, ch, m in reader.iter_messages(topics=[chans[c].topic for c in descs]):
                    if ch.id in lists:
                        lists[ch.id][0].append(m.log_time)
                        lists[ch.id][1].append(m.data)
                raw = {c: [(np.array(t, np.int64), b"".join(d), np.array([len(x) for x in d], np.int64))]
                       for c, (t, d) in lists.items()}
        except WorkbenchError:
            raise
        except Exception as exc:  # noqa: BLE001 - mcap and numpy raise assorted types on bad bytes
            raise DamagedLog(p, f"corrupt MCAP data ({type(exc).__name__}: {exc})", 0) from None
        _decode_all(p, log, summary.channels, descs, raw)
    return log


def _log_from_scan(p: Path, found, topics, exc: DamagedLog) -> Log:
    """A :class:`Log` of the messages a linear scan recovered."""
    log = Log(p)
    for name, record in found.metadata:
        log.metadata.setdefault(name, {}).update(record)
    descs = _channel_decoders(p, log, found.channels, found.schemas, topics)
    raw = {}
    for cid in descs:
        times, datas = found.messages.get(cid, ([], []))
        try:
            t = np.array(times, dtype=np.int64)
        except OverflowError:
            raise WorkbenchError(f"{p}: recovered messages with log times beyond int64") from None
        raw[cid] = [(t, b"".join(datas), np.array([len(d) for d in datas], np.int64))]
    _decode_all(p, log, found.channels, descs, raw)
    log.recovery = _recovery(found, exc)
    return log


def _recovery(found, exc: DamagedLog) -> dict:
    """What a scan recovered, for :attr:`Log.recovery` and ``info(…)["recovered"]``."""
    damage, offset = (found.damage, found.offset) if found.damage else (exc.what, exc.offset)
    topics = {t: n for t, n in found.topic_counts().items() if n}
    skipped = list(getattr(found, "skipped", [])) or [
        {"offset": int(offset), "bytes": int(found.size - offset), "damage": damage}]
    return {"damage": damage, "offset": int(offset), "size": int(found.size),
            "messages": int(found.message_count), "topics": topics, "skipped": skipped,
            "orphaned": int(getattr(found, "orphaned", 0))}


def recovery_extent(rec: dict) -> str:
    """Where the recovered messages come from: ``before byte O of S`` when the damage runs to
    the end of the file, else the byte ranges skipped (every intact chunk after them is read)."""
    skipped = rec.get("skipped") or []
    if not skipped or (len(skipped) == 1 and skipped[0]["offset"] + skipped[0]["bytes"] >= rec["size"]):
        return f"before byte {rec['offset']} of {rec['size']}"
    ranges = ", ".join(f"{s['offset']}-{s['offset'] + s['bytes']}" for s in skipped)
    n = len(skipped)
    text = f"skipping {n} damaged stretch{'es' * (n != 1)} (bytes {ranges} of {rec['size']})"
    if rec.get("orphaned"):
        text += f", {rec['orphaned']} messages on channels only the damaged part declared dropped"
    return text


def schema_names(path, *, recover: bool = False) -> set[str]:
    """The schema (message type) names of an MCAP file: from its summary, or with ``recover``
    and a damaged file, from the records a linear scan reads before the damage."""
    try:
        f, _, summary = _open(path)
    except DamagedLog:
        if not recover:
            raise
        return {s.name for s in scan(path, keep=False).schemas.values()}
    f.close()
    return {s.name for s in summary.schemas.values()}


def format_recovery(path, rec: dict) -> str:
    """One line: how many messages were recovered, from which topics, where the damage starts."""
    topics = ", ".join(f"{t} {n}" for t, n in rec["topics"].items()) or "no topics"
    extent = recovery_extent(rec)
    where = f"the damage at byte {rec['offset']} of {rec['size']}" if extent.startswith("before") else None
    return (f"{path}: recovered {rec['messages']} messages "
            + (f"before {where}" if where else extent)
            + f" ({topics}); damage: {rec['damage']}")


def _decode_channel(desc, parts: list) -> dict[str, np.ndarray]:
    t = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0, np.int64)
    data_bytes = b"".join(p[1] for p in parts)
    sizes = np.concatenate([p[2] for p in parts]) if parts else np.zeros(0, np.int64)
    data = None
    flat = _flat_type(desc)
    if flat is not None:
        data = wire.decode_flat(flat, data_bytes, t.size)
    elif desc.full_name == "foxglove.FrameTransforms":
        data = _fast_frame_transforms(desc, data_bytes, sizes)
    if data is None:
        ends = np.cumsum(sizes).tolist()
        datas = [data_bytes[a:b] for a, b in zip([0] + ends[:-1], ends, strict=True)]
        data = _decode_generic(desc, datas) if datas else {}
    if flat is not None:
        data.pop(wire.TIME_FIELD, None)  # the log time (int ns) says the same, exactly
        data = {name: data.get(name, np.zeros(0)) for name in flat.names}
    order = np.argsort(t, kind="stable")  # chunks may overlap in time; keep write order among equals
    if np.any(order != np.arange(t.size)):
        t = t[order]
        data = {k: v[order] if len(v) == t.size else v for k, v in data.items()}
    return {"time_ns": t, **data}


def _fast_frame_transforms(desc, data: bytes, sizes: np.ndarray) -> dict[str, np.ndarray] | None:
    """FrameTransforms in bulk (compiled), when every message holds the first one's frames in order."""
    if sizes.size == 0:
        return None
    from google.protobuf import message_factory

    first = message_factory.GetMessageClass(desc).FromString(data[:int(sizes[0])])
    children = [tf.child_frame_id for tf in first.transforms]
    decoded = wire.decode_stamped_items(data, sizes, children, [(4, 3), (5, 4)])
    if decoded is None:
        return None
    values, _ = decoded
    out = {}
    for j, child in enumerate(children):
        out[f"{child}.translation"] = values[:, j, :3]
        out[f"{child}.rotation"] = values[:, j, [6, 3, 4, 5]]  # x y z w -> scalar-first
    return out


# --------------------------------------------------------------------------------------------- info
def info(path, *, recover: bool = False) -> dict:
    """Summary of a log without reading its messages.

    Parameters
    ----------
    path : str or Path
    recover : bool
        On a damaged file, summarise what a linear scan recovers (see :func:`read_log`) instead
        of failing; the result then has ``recovered`` (``damage``, ``offset``, ``size``,
        ``messages``, ``topics``) and the channel counts are those recovered.

    Returns
    -------
    dict
        ``path``, ``start_ns``, ``end_ns``, ``duration_s``, ``message_count``, ``channels`` (list of
        ``topic``, ``schema``, ``encoding``, ``messages``), ``metadata`` (all records), and from the
        records: ``scenario``, ``seed``, ``status``, ``reason``, ``kpis`` (JSON-decoded values).
    """
    try:
        f, reader, summary = _open(path)
    except DamagedLog as exc:
        if not recover:
            raise
        return _info_from_scan(path, scan(path), exc)
    with f:
        meta = _metadata(path, reader)
    stats = summary.statistics
    counts = stats.channel_message_counts if stats else {}
    channels = []
    for cid, ch in sorted(summary.channels.items()):
        schema = summary.schemas.get(ch.schema_id)
        channels.append({"topic": ch.topic, "schema": schema.name if schema else "",
                         "encoding": ch.message_encoding, "messages": int(counts.get(cid, 0))})
    start = int(stats.message_start_time) if stats else 0
    end = int(stats.message_end_time) if stats else 0
    return _info_dict(path, start, end, int(stats.message_count) if stats else
                      sum(c["messages"] for c in channels), channels, meta)


def _info_from_scan(path, found, exc: DamagedLog) -> dict:
    meta: dict[str, dict[str, str]] = {}
    for name, record in found.metadata:
        meta.setdefault(name, {}).update(record)
    channels, times = [], []
    for cid, ch in sorted(found.channels.items()):
        schema = found.schemas.get(ch.schema_id)
        t = found.messages.get(cid, ([], []))[0]
        times += [min(t), max(t)] if t else []
        channels.append({"topic": ch.topic, "schema": schema.name if schema else "",
                         "encoding": ch.message_encoding, "messages": len(t)})
    d = _info_dict(path, int(min(times)) if times else 0, int(max(times)) if times else 0,
                   found.message_count, channels, meta)
    d["recovered"] = _recovery(found, exc)
    return d


def _info_dict(path, start: int, end: int, count: int, channels: list, meta: dict) -> dict:
    kpis = {}
    for k, v in meta.get("kpis", {}).items():
        try:
            kpis[k] = json.loads(v)
        except ValueError:
            kpis[k] = v
    scenario = meta.get("scenario", {})
    return {
        "path": str(path), "start_ns": start, "end_ns": end, "duration_s": (end - start) * 1e-9,
        "message_count": int(count),
        "channels": channels, "metadata": meta,
        "scenario": scenario.get("name") or Path(scenario.get("path", "")).stem or None,
        "seed": meta.get("run", {}).get("seed"),
        "status": meta.get("status", {}).get("status"), "reason": meta.get("status", {}).get("reason", ""),
        "kpis": kpis,
    }


def format_info(d: dict) -> str:
    """Human-readable text of :func:`info` for ``workbench info LOG.mcap``."""
    from workbench.io.tables import table

    out = io.StringIO()
    w = out.write
    w(f"{d['path']}\n")
    rec = d.get("recovered")
    if rec:
        topics = sum(1 for n in rec["topics"].values() if n)
        w(f"  damaged   {rec['damage']}\n")
        w(f"  recovered {rec['messages']} messages from {topics} topic{'s' * (topics != 1)}, "
          f"{recovery_extent(rec)}\n")
        for s in rec.get("skipped", [])[1:]:
            w(f"  damaged   {s['damage']}\n")
    status = d.get("status") or "unknown"
    if d.get("reason"):
        status += f" ({d['reason']})"
    w(f"  scenario  {d.get('scenario') or '-'}\n  seed      {d.get('seed') if d.get('seed') is not None else '-'}\n")
    w(f"  status    {status}\n")
    w(f"  duration  {d['duration_s']:.3f} s  ({d['start_ns'] * 1e-9:.3f} s to {d['end_ns'] * 1e-9:.3f} s)\n")
    w(f"  messages  {d['message_count']}\n\n")
    rows = [("topic", "schema", "messages")] + [(c["topic"], c["schema"], str(c["messages"]))
                                                 for c in d["channels"]]
    w(table(rows, align="<<>", indent="  ") + "\n")
    if d.get("kpis"):
        from workbench.io.tables import format_kpis

        w("\n  KPIs\n" + format_kpis(d["kpis"], indent="  ") + "\n")
    return out.getvalue()
