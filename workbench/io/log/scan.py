"""Damaged MCAP files: check a file's structure, and read what is intact by a linear scan.

A log can be damaged in three ways: cut short (the writer was killed before it wrote the summary
and the footer), corrupted (flipped bytes: a chunk fails its CRC or does not decompress), or
unfinished (a footer without a summary section). :func:`check` finds which, cheaply, from the
footer, the summary and the CRCs the writer stored. :func:`scan` reads the records one by one
from the start of the file, without the summary or the indexes, and keeps every intact message:
complete chunks are kept only when they decompress and match their CRC; a damaged record is
skipped and the scan goes on with the next record — when the damage is in a record's own header
(its length cannot be trusted), with the next intact chunk it finds further on (a chunk record
that parses, decompresses to the size it announces and matches its CRC); the chunk a truncation
cut is decompressed as far as its data goes (whole records only). Messages after a skip on a
channel that only the damaged part declared are decoded with the channel and schema records of
the file's summary when it is intact, else dropped and counted.

Everything here is bounded by the file: no length read from the file is trusted before it is
checked against the bytes that are there, and decompression stops at the size a chunk announces.
"""

from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from workbench.errors import WorkbenchError, read_user_file

MAGIC = b"\x89MCAP0\r\n"
RECOVER_HINT = "`--recover` (workbench info, workbench replay) reads every intact message"

_NAMES = {0x01: "header", 0x02: "footer", 0x03: "schema", 0x04: "channel", 0x05: "message",
          0x06: "chunk", 0x07: "message index", 0x08: "chunk index", 0x09: "attachment",
          0x0A: "attachment index", 0x0B: "statistics", 0x0C: "metadata", 0x0D: "metadata index",
          0x0E: "summary offset", 0x0F: "data end"}
_FOOTER_SIZE = 1 + 8 + 20  # opcode, length, summary start, summary offset start, summary CRC
_DATA_END_SIZE = 1 + 8 + 4
_PIECE = 1 << 20


class NotMcap(WorkbenchError):
    """The file is not MCAP at all (nothing to recover)."""


class DamagedLog(WorkbenchError):
    """An MCAP file that is truncated, corrupt or unfinished; ``--recover`` reads part of it.

    Attributes
    ----------
    what : str
        The damage, without the file name and the hint.
    offset : int
        The byte where the damage starts.
    """

    def __init__(self, path, what: str, offset: int):
        super().__init__(f"{path}: {what}; {RECOVER_HINT}")
        self.what = what
        self.offset = offset


class _Bad(Exception):
    """A record that does not parse (internal: becomes the damage of a scan)."""


class _Strict:
    """Reads of exactly the requested length from a bytes buffer (short reads are damage)."""

    def __init__(self, data: bytes):
        self._data = data
        self._pos = 0

    @property
    def count(self) -> int:
        return self._pos

    def read(self, n: int) -> bytes:
        if n < 0 or self._pos + n > len(self._data):
            raise _Bad(f"a field of {n} bytes runs past the end of its record")
        out = self._data[self._pos:self._pos + n]
        self._pos += n
        return out

    def read1(self) -> int:
        return self.read(1)[0]

    def read2(self) -> int:
        return struct.unpack("<H", self.read(2))[0]

    def read4(self) -> int:
        return struct.unpack("<I", self.read(4))[0]

    def read8(self) -> int:
        return struct.unpack("<Q", self.read(8))[0]

    def read_prefixed_string(self) -> str:
        try:
            return str(self.read(self.read4()), "utf-8")
        except UnicodeDecodeError:
            raise _Bad("a string that is not UTF-8") from None


def _parse(record_type, body: bytes):
    """An mcap record class's ``read`` on ``body``, strictly (any failure is :class:`_Bad`)."""
    try:
        return record_type.read(_Strict(body))
    except _Bad:
        raise
    except Exception as exc:  # noqa: BLE001 - the record classes raise assorted types on garbage
        raise _Bad(f"{type(exc).__name__}: {exc}") from None


# --------------------------------------------------------------------------------------------- inflate
def inflate(compression: str, data: bytes, size: int, *, partial: bool = False) -> bytes:
    """Decompress chunk ``data`` to at most ``size`` bytes.

    With ``partial`` (the data of a chunk a truncation cut), return as much as decodes; otherwise
    anything but exactly ``size`` bytes is an error (:class:`ValueError`).
    """
    out: bytes | bytearray
    if compression == "":
        if len(data) > size and not partial:
            raise ValueError(f"holds {len(data)} bytes, more than the {size} it announces")
        out = data[:size]
    elif compression == "zstd":
        import zstandard

        out = bytearray()
        try:
            with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data)) as reader:
                while len(out) <= size:
                    piece = reader.read(min(_PIECE, size + 1 - len(out)))
                    if not piece:
                        break
                    out += piece
        except zstandard.ZstdError as exc:
            if not partial:
                raise ValueError(f"zstd: {exc}") from None
        out = bytes(out)
    elif compression == "lz4":
        import lz4.frame

        out = bytearray()
        dec = lz4.frame.LZ4FrameDecompressor()
        try:
            pending = data
            while len(out) <= size and not dec.eof:
                piece = dec.decompress(pending, max_length=min(_PIECE, size + 1 - len(out)))
                pending = b""
                if not piece:
                    break
                out += piece
        except RuntimeError as exc:
            if not partial:
                raise ValueError(f"lz4: {exc}") from None
        out = bytes(out)
    else:
        raise ValueError(f"unsupported chunk compression {compression!r}")
    if len(out) > size:
        raise ValueError(f"decompresses to more than the {size} bytes it announces")
    if not partial and len(out) != size:
        raise ValueError(f"decompresses to {len(out)} bytes, not the {size} it announces")
    return out


# --------------------------------------------------------------------------------------------- check
@dataclass
class Structure:
    """Where the sections of an intact file are."""

    size: int
    summary_start: int
    data_end: int  # offset of the DataEnd record (end of the data section)


def _head(path) -> tuple[Path, int]:
    p = Path(path)
    head = read_user_file(p, "log", len(MAGIC))
    size = p.stat().st_size
    if size == 0:
        raise NotMcap(f"{p}: empty file (0 bytes), not an MCAP log")
    if head != MAGIC:
        if MAGIC.startswith(head):
            raise DamagedLog(p, f"truncated MCAP log: only {size} bytes, cut inside the file's "
                             f"opening magic", 0)
        kind = "text" if all(32 <= b < 127 or b in b"\t\r\n" for b in head) else "binary data"
        raise NotMcap(f"{p}: not an MCAP file (starts with {head[:8]!r}: {kind})")
    return p, size


def check(path) -> Structure:
    """The structure of an MCAP file, checked against the footer, the summary and the CRCs.

    Raises
    ------
    WorkbenchError
        Missing file, empty file, or not MCAP (:class:`NotMcap`).
    DamagedLog
        Truncated (no footer), no summary, corrupt summary or corrupt data section; the message
        says where and suggests ``--recover``.
    """
    p, size = _head(path)
    with open(p, "rb") as f:
        if size < len(MAGIC) * 2 + _FOOTER_SIZE:
            raise DamagedLog(p, f"truncated MCAP log: {size} bytes, no footer", size)
        f.seek(size - len(MAGIC) - _FOOTER_SIZE)
        tail = f.read(_FOOTER_SIZE + len(MAGIC))
        opcode, length = struct.unpack_from("<BQ", tail)
        if tail[-len(MAGIC):] != MAGIC or opcode != 0x02 or length != 20:
            raise DamagedLog(p, f"truncated MCAP log: no footer at the end of its {size} bytes "
                             f"(the writer was stopped before it finished?)", size)
        summary_start, _, summary_crc = struct.unpack_from("<QQI", tail, 9)
        footer_at = size - len(MAGIC) - _FOOTER_SIZE
        if summary_start == 0:
            raise DamagedLog(p, "MCAP log without a summary section (unfinished recording?)",
                             footer_at)
        if not len(MAGIC) + _DATA_END_SIZE <= summary_start <= footer_at:
            raise DamagedLog(p, f"corrupt MCAP footer (summary start {summary_start} is outside "
                             f"the file)", footer_at)
        if summary_crc:
            f.seek(summary_start)
            crc = _crc(f, footer_at + 9 + 16 - summary_start)
            if crc != summary_crc:
                raise DamagedLog(p, f"corrupt MCAP summary (CRC mismatch in bytes "
                                 f"{summary_start}-{footer_at})", summary_start)
        data_end = summary_start - _DATA_END_SIZE
        f.seek(data_end)
        record = f.read(_DATA_END_SIZE)
        opcode, length, data_crc = struct.unpack("<BQI", record)
        if opcode != 0x0F or length != 4:
            raise DamagedLog(p, f"corrupt MCAP file: no data-end record before the summary at "
                             f"byte {summary_start}", data_end)
        if data_crc:
            f.seek(0)
            if _crc(f, data_end) != data_crc:
                found = scan(p, keep=False)
                if found.damage is not None:
                    raise DamagedLog(p, _data_damage(found.damage), found.offset)
                raise DamagedLog(p, "corrupt MCAP data: CRC mismatch of the data section (every "
                                 "chunk is intact: a metadata or index record is damaged)", 0)
        else:  # the writer stored no data-section CRC: check each chunk against its own
            found = scan(p, keep=False)
            if found.damage is not None:
                raise DamagedLog(p, _data_damage(found.damage), found.offset)
            if not found.data_end or found.offset != data_end:
                raise DamagedLog(p, f"corrupt MCAP data: the records do not lead to the data-end "
                                 f"record at byte {data_end}", found.offset)
    return Structure(size, summary_start, data_end)


def _data_damage(damage: str) -> str:
    """A scan's damage as the message of a check: ``corrupt MCAP data: the chunk at byte …``."""
    kind, _, rest = damage.partition(": ")
    return f"{kind} MCAP data: {rest}" if rest else damage


def _crc(f, n: int) -> int:
    crc = 0
    while n > 0:
        piece = f.read(min(n, 16 * _PIECE))
        if not piece:
            break
        crc = zlib.crc32(piece, crc)
        n -= len(piece)
    return crc


# --------------------------------------------------------------------------------------------- scan
@dataclass
class Scan:
    """What a linear scan found.

    Attributes
    ----------
    schemas, channels : dict
        By id: ``mcap.records.Schema`` / ``Channel``.
    metadata : list of (name, dict)
        Metadata records in file order.
    messages : dict of int to (list of int, list of bytes)
        Per channel id: log times and payloads, in file order.
    damage : str or None
        The first damage, or None when the data section is intact to its end.
    offset : int
        The byte where the damage starts (the end of the data section if intact).
    size : int
        The file size.
    data_end : bool
        The scan reached the data-end record.
    """

    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    metadata: list = field(default_factory=list)
    messages: dict = field(default_factory=dict)
    damage: str | None = None
    offset: int = 0
    size: int = 0
    data_end: bool = False
    counted: int = 0  # messages checked but not kept (``scan(…, keep=False)``)
    skipped: list = field(default_factory=list)
    """The damaged stretches the scan skipped: ``{"offset", "bytes", "damage"}`` each, in file
    order (the first is :attr:`damage` at :attr:`offset`)."""
    orphaned: int = 0
    """Messages after a skip on a channel no intact record declared (dropped)."""

    @property
    def message_count(self) -> int:
        return self.counted + sum(len(t) for t, _ in self.messages.values())

    def topic_counts(self) -> dict[str, int]:
        """Recovered messages per topic (topics of the channels found, in channel order)."""
        out: dict[str, int] = {}
        for cid, ch in sorted(self.channels.items()):
            out[ch.topic] = out.get(ch.topic, 0) + len(self.messages.get(cid, ((), ()))[0])
        return out


def _inner(data: bytes, schemas, channels, messages, *, partial: bool, orphans=None) -> int:
    """Parse the records of a decompressed chunk into the dicts given; returns the records read.

    ``partial``: stop quietly at a record that runs past the end (the data of a cut chunk).
    ``orphans``: a one-entry list counting messages on undeclared channels instead of failing
    (after a skipped record, which may have declared them)."""
    from mcap.records import Channel, Schema

    pos, n = 0, 0
    while pos < len(data):
        if pos + 9 > len(data):
            if partial:
                break
            raise _Bad(f"record header at chunk byte {pos} runs past the chunk's end")
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if pos + 9 + length > len(data):
            if partial:
                break
            raise _Bad(f"{_NAMES.get(opcode, 'record')} at chunk byte {pos} runs past the chunk's end")
        body = data[pos + 9:pos + 9 + length]
        if opcode == 0x05:
            if length < 22:
                raise _Bad(f"message at chunk byte {pos} is {length} bytes, shorter than its header")
            channel_id, _, log_time = struct.unpack_from("<HIQ", body)
            if channel_id not in channels:
                if orphans is not None:
                    orphans[0] += 1
                    pos += 9 + length
                    n += 1
                    continue
                raise _Bad(f"message at chunk byte {pos} on channel {channel_id}, which no "
                           f"channel record declared")
            times, datas = messages.setdefault(channel_id, ([], []))
            times.append(log_time)
            datas.append(body[22:])
        elif opcode == 0x03:
            schema = _parse(Schema, body)
            schemas[schema.id] = schema
        elif opcode == 0x04:
            channel = _parse(Channel, body)
            channels[channel.id] = channel
        elif opcode == 0 or 0x10 <= opcode < 0x80 or opcode in (0x01, 0x02, 0x06, 0x0F):
            raise _Bad(f"unexpected record opcode {opcode:#04x} at chunk byte {pos}")
        pos += 9 + length
        n += 1
    return n


def _chunk_head(body: bytes):
    """(uncompressed size, CRC, compression, records length, header size) of a chunk record."""
    s = _Strict(body)
    s.read8(), s.read8()  # message start / end time
    size, crc = s.read8(), s.read4()
    compression = s.read_prefixed_string()
    records_length = s.read8()
    return size, crc, compression, records_length, s.count


def _chunk_records(body: bytes) -> bytes:
    """The decompressed, CRC-checked records of a chunk record's body (:class:`_Bad` if not)."""
    c_size, c_crc, compression, records_length, at = _chunk_head(body)
    if at + records_length > len(body):
        raise _Bad(f"its records length {records_length} does not fit its {len(body)} bytes")
    try:
        raw = inflate(compression, body[at:at + records_length], c_size)
    except ValueError as exc:
        raise _Bad(str(exc)) from None
    if c_crc and zlib.crc32(raw) != c_crc:
        raise _Bad("CRC mismatch (its data is damaged)")
    return raw


_COMPRESSIONS = (b"", b"zstd", b"lz4")


def _next_chunk(f, start: int, size: int) -> int | None:
    """The offset of the next intact chunk record at or after ``start``: an opcode 0x06 whose
    length fits the file and whose body parses, decompresses and matches its CRC. ``None``: none
    (the rest of the file is damaged or holds no chunk)."""
    f.seek(start)
    data = f.read(size - start)
    at = data.find(b"\x06")
    while at != -1:
        if at + 9 + 40 <= len(data):
            (length,) = struct.unpack_from("<Q", data, at + 1)
            # a chunk header: 4 times, a CRC, then the compression's name (length-prefixed)
            name_len = struct.unpack_from("<I", data, at + 9 + 28)[0] if at + 9 + 32 <= len(data) else -1
            if 9 + length <= len(data) - at and 0 <= name_len <= 4 and \
                    data[at + 9 + 32:at + 9 + 32 + name_len] in _COMPRESSIONS:
                try:
                    _chunk_records(data[at + 9:at + 9 + length])
                    return start + at
                except _Bad:
                    pass
        at = data.find(b"\x06", at + 1)
    return None


def _summary_declarations(f, size: int):
    """``(schemas, channels)`` by id from the file's summary section, when its footer and
    records are intact; empty otherwise."""
    schemas: dict = {}
    channels: dict = {}
    if size < len(MAGIC) * 2 + _FOOTER_SIZE:
        return schemas, channels
    f.seek(size - len(MAGIC) - _FOOTER_SIZE)
    tail = f.read(_FOOTER_SIZE + len(MAGIC))
    opcode, length = struct.unpack_from("<BQ", tail)
    if tail[-len(MAGIC):] != MAGIC or opcode != 0x02 or length != 20:
        return schemas, channels
    start = struct.unpack_from("<Q", tail, 9)[0]
    end = size - len(MAGIC) - _FOOTER_SIZE
    if not len(MAGIC) < start < end:
        return schemas, channels
    f.seek(start)
    try:  # the summary's records parse as a chunk's do (it holds no messages)
        _inner(f.read(end - start), schemas, channels, {}, partial=True)
    except _Bad:
        pass
    return schemas, channels


def scan(path, *, keep: bool = True) -> Scan:
    """Read an MCAP file record by record from the start, skipping what is damaged.

    Never raises for damage (the result says where it starts and what was skipped); only a
    missing file or one that is not MCAP raise :class:`~workbench.errors.WorkbenchError`.
    ``keep=False`` checks without keeping the messages (constant memory).
    """
    from mcap.records import Channel, Metadata, Schema

    p, size = _head(path)
    out = Scan(size=size)
    first: int | None = None  # the offset of the first damage
    orphans = None  # after a skip: [messages on channels no intact record declared]
    summary = None

    def skip(what: str, at: int, n: int) -> None:
        nonlocal first, orphans
        if first is None:
            out.damage, first = what, at
        out.skipped.append({"offset": int(at), "bytes": int(n), "damage": what})
        orphans = orphans or [0]

    def resync(at: int) -> int | None:
        """The next intact chunk after damage at ``at`` (its header untrustworthy)."""
        return _next_chunk(f, at + 1, size)

    with open(p, "rb") as f:
        pos = len(MAGIC)
        f.seek(pos)
        while True:
            out.offset = pos
            if pos == size:
                what = f"truncated: the file ends at byte {size} inside the data section"
                if first is None:
                    out.damage = what
                break
            f.seek(pos)
            head = f.read(9)
            if len(head) < 9:
                if first is None:
                    out.damage = f"truncated: a record header at byte {pos} is cut short"
                break
            opcode, length = struct.unpack("<BQ", head)
            name = _NAMES.get(opcode, f"record (opcode {opcode:#04x})")
            if opcode == 0 or 0x10 <= opcode < 0x80:
                what = f"corrupt: unknown record opcode {opcode:#04x} at byte {pos}"
                nxt = resync(pos)
                if nxt is None:
                    if first is None:
                        out.damage = what
                    break
                skip(what, pos, nxt - pos)
                pos = nxt
                continue
            available = size - pos - 9
            if length > available:
                nxt = resync(pos)
                if nxt is not None:  # a damaged length, not the end of a cut file
                    skip(f"corrupt: the {name} at byte {pos} announces {length} bytes, more than "
                         f"the file holds", pos, nxt - pos)
                    pos = nxt
                    continue
                if length == 2**64 - 1:  # a streaming writer's placeholder, never filled in
                    what = (f"truncated: the {name} at byte {pos} was still being written "
                            f"({available} bytes of it are there)")
                else:
                    what = (f"truncated: the {name} at byte {pos} is cut short "
                            f"({available} of its {length} bytes are there)")
                if first is None:
                    out.damage = what
                else:
                    out.skipped.append({"offset": int(pos), "bytes": int(size - pos), "damage": what})
                if opcode == 0x06:
                    _partial_chunk(f.read(available), out, orphans)
                break
            body = f.read(length)
            try:
                if opcode == 0x06:
                    raw = _chunk_records(body)
                    schemas, channels = dict(out.schemas), dict(out.channels)
                    messages: dict = {}
                    seen = None if orphans is None else [0]
                    _inner(raw, schemas, channels, messages, partial=False, orphans=seen)
                    if seen and seen[0]:  # channels declared in a skipped part: the summary's
                        if summary is None:
                            summary = _summary_declarations(f, size)
                        known = {**summary[1], **channels}
                        if len(known) > len(channels):
                            schemas, channels = {**summary[0], **schemas}, known
                            messages, seen = {}, [0]
                            _inner(raw, schemas, channels, messages, partial=False, orphans=seen)
                        assert orphans is not None
                        orphans[0] += seen[0]
                    out.schemas, out.channels = schemas, channels  # all or nothing per chunk
                    if not keep:
                        out.counted += sum(len(t) for t, _ in messages.values())
                        messages = {}
                    for cid, (times, datas) in messages.items():
                        mine = out.messages.setdefault(cid, ([], []))
                        mine[0].extend(times)
                        mine[1].extend(datas)
                elif opcode == 0x05:
                    _inner(head + body, out.schemas, out.channels, out.messages, partial=False,
                           orphans=orphans)
                elif opcode == 0x03:
                    schema = _parse(Schema, body)
                    out.schemas[schema.id] = schema
                elif opcode == 0x04:
                    channel = _parse(Channel, body)
                    out.channels[channel.id] = channel
                elif opcode == 0x0C:
                    record = _parse(Metadata, body)
                    out.metadata.append((record.name, dict(record.metadata)))
                elif opcode == 0x0F:
                    out.data_end = True
                    out.offset = pos
                    break
                elif opcode == 0x02:
                    if first is None:
                        out.damage = f"corrupt: a footer at byte {pos} before the data-end record"
                    break
            except _Bad as exc:
                skip(f"corrupt: the {name} at byte {pos}: {exc}", pos, 9 + length)
            pos += 9 + length
    if first is not None:
        out.offset = first
    elif out.damage is not None:
        out.skipped.append({"offset": int(out.offset), "bytes": int(size - out.offset),
                            "damage": out.damage})
    out.orphaned = orphans[0] if orphans else 0
    return out


def _partial_chunk(body: bytes, out: Scan, orphans=None) -> None:
    """Keep the whole records at the start of a chunk a truncation cut."""
    try:
        c_size, _, compression, _, at = _chunk_head(body)
    except _Bad:
        return  # cut inside the chunk's own header: nothing of it is there
    try:
        raw = inflate(compression, body[at:], c_size, partial=True)
        schemas, channels = dict(out.schemas), dict(out.channels)
        messages: dict[int, tuple[list, list]] = {}
        n = _inner(raw, schemas, channels, messages, partial=True, orphans=orphans)
    except (_Bad, ValueError):
        return
    if n:
        out.schemas, out.channels = schemas, channels
        for cid, (times, datas) in messages.items():
            mine = out.messages.setdefault(cid, ([], []))
            mine[0].extend(times)
            mine[1].extend(datas)
        kept = sum(len(t) for t, _ in messages.values())
        note = f"; {kept} messages read from its intact part"
        if out.skipped:  # a truncation after an earlier skip: said in its own entry
            out.skipped[-1]["damage"] += note
        else:
            assert out.damage is not None  # the caller has said where the truncation is
            out.damage += note
