"""Compiled kernels of :mod:`workbench.io.log.wire`: protobuf messages whose varints vary per row.

Kept apart so that reading a log's summary (``workbench info``) does not import numba. Kernels are
cached on disk (``cache=True``) like the plant's.
"""

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)


@nb.njit(cache=True, inline="always")
def _varint_size(v: np.uint64) -> int:
    size = 1
    while v >= 0x80:
        v >>= np.uint64(7)
        size += 1
    return size


@nb.njit(cache=True, inline="always")
def _put_varint(buf, pos: int, v: np.uint64) -> int:
    while v >= 0x80:
        buf[pos] = np.uint8((v & np.uint64(0x7F)) | np.uint64(0x80))
        v >>= np.uint64(7)
        pos += 1
    buf[pos] = np.uint8(v)
    return pos + 1


@nb.njit(cache=True)
def _stamp_size(s, ns) -> int:
    return (0 if s == 0 else 1 + _varint_size(s)) + (0 if ns == 0 else 1 + _varint_size(ns))


@nb.njit(cache=True)
def _item_size(values, i, j, stamp, head_len, group_len) -> int:
    size = 2 + stamp + head_len  # timestamp key and one-byte length; stamps are at most 17 bytes
    col = 0
    for k in range(group_len.shape[0]):
        size += 2  # key and one-byte length of the group
        for _ in range(group_len[k]):
            if values[i, j, col] != 0.0:
                size += 9
            col += 1
    return size


@nb.njit(cache=True)
def encode_stamped(sec, nanos, heads, head_len, values, group_keys, group_len):
    """Row i = for each item j: ``0x0a len { 0x0a len {0x08 sec 0x10 nanos} heads[j] groups… }``.

    A group k is ``group_keys[k] len {tag 1 v, tag 2 v, …}`` (the Vector3 / Quaternion layout,
    fields 1..group_len[k]); ``values`` (n, m, sum(group_len)) holds the doubles. Zero scalars are
    left out, as proto3 encoders do (a reader sees the default, 0), which also makes rows shorter.
    """
    n, m = values.shape[0], values.shape[1]
    sizes = np.empty(n, np.int64)
    total = 0
    for i in range(n):
        stamp = _stamp_size(np.uint64(sec[i]), np.uint64(nanos[i]))
        row = 0
        for j in range(m):
            item = _item_size(values, i, j, stamp, head_len[j], group_len)
            row += 1 + _varint_size(np.uint64(item)) + item
        sizes[i] = row
        total += row
    buf = np.empty(total, np.uint8)
    raw = values.view(np.uint8).reshape(n, m, -1)
    pos = 0
    for i in range(n):
        s, ns = np.uint64(sec[i]), np.uint64(nanos[i])
        stamp = _stamp_size(s, ns)
        for j in range(m):
            buf[pos] = 0x0A
            pos = _put_varint(buf, pos + 1, np.uint64(_item_size(values, i, j, stamp, head_len[j], group_len)))
            buf[pos] = 0x0A
            buf[pos + 1] = stamp
            pos += 2
            if s != 0:
                buf[pos] = 0x08
                pos = _put_varint(buf, pos + 1, s)
            if ns != 0:
                buf[pos] = 0x10
                pos = _put_varint(buf, pos + 1, ns)
            for b in range(head_len[j]):
                buf[pos + b] = heads[j, b]
            pos += head_len[j]
            col = 0
            for k in range(group_len.shape[0]):
                buf[pos] = group_keys[k]
                start = pos + 1
                pos += 2
                for f in range(group_len[k]):
                    if values[i, j, col] != 0.0:
                        buf[pos] = ((f + 1) << 3) | 1
                        for b in range(8):
                            buf[pos + 1 + b] = raw[i, j, 8 * col + b]
                        pos += 9
                    col += 1
                buf[start] = pos - start - 1
    return buf, sizes


# The readers take data from files: boundscheck turns a corrupt length into an IndexError, not a crash.
@nb.njit(cache=True, boundscheck=True)
def _read_varint(buf, pos):
    result, shift = np.uint64(0), np.uint64(0)
    while True:
        b = buf[pos]
        pos += 1
        result |= np.uint64(b & 0x7F) << shift
        if b < 0x80:
            return result, pos
        shift += np.uint64(7)


@nb.njit(cache=True, boundscheck=True)
def _skip(buf, pos, wire_type):
    if wire_type == 0:
        return _read_varint(buf, pos)[1]
    if wire_type == 1:
        return pos + 8
    if wire_type == 2:
        size, pos = _read_varint(buf, pos)
        return pos + np.int64(size)
    if wire_type == 5:
        return pos + 4
    return -1  # groups (3, 4) are not in our messages: give up, the caller falls back


@nb.njit(cache=True, boundscheck=True)
def decode_stamped(buf, starts, names, name_len, group_fields, group_len, values, stamps):
    """Inverse of :func:`encode_stamped` for any field order; False if the layout differs."""
    n, m = values.shape[0], values.shape[1]
    scratch = np.empty(8, np.uint8)
    as_double = scratch.view(np.float64)
    for i in range(n):
        pos, end, j = starts[i], starts[i + 1], 0
        while pos < end:
            key, pos = _read_varint(buf, pos)
            if key != 0x0A:
                pos = _skip(buf, pos, key & np.uint64(7))
                if pos < 0:
                    return False
                continue
            if j >= m:
                return False
            size, pos = _read_varint(buf, pos)
            item_end = pos + np.int64(size)
            sec, ns, named = np.uint64(0), np.uint64(0), False
            while pos < item_end:
                key, pos = _read_varint(buf, pos)
                num, wt = np.int64(key >> np.uint64(3)), key & np.uint64(7)
                g = -1
                for k in range(group_fields.shape[0]):
                    if group_fields[k] == num:
                        g = k
                if num == 1 and wt == 2:  # google.protobuf.Timestamp
                    size, pos = _read_varint(buf, pos)
                    sub_end = pos + np.int64(size)
                    while pos < sub_end:
                        key, pos = _read_varint(buf, pos)
                        if key == 0x08:
                            sec, pos = _read_varint(buf, pos)
                        elif key == 0x10:
                            ns, pos = _read_varint(buf, pos)
                        else:
                            pos = _skip(buf, pos, key & np.uint64(7))
                            if pos < 0:
                                return False
                elif num == 3 and wt == 2:  # child frame id: must be the j-th expected name
                    size, pos = _read_varint(buf, pos)
                    if np.int64(size) != name_len[j]:
                        return False
                    for b in range(name_len[j]):
                        if buf[pos + b] != names[j, b]:
                            return False
                    pos += np.int64(size)
                    named = True
                elif g >= 0 and wt == 2:  # a Vector3 / Quaternion of doubles numbered 1..k
                    size, pos = _read_varint(buf, pos)
                    sub_end = pos + np.int64(size)
                    base = 0
                    for k in range(g):
                        base += group_len[k]
                    while pos < sub_end:
                        key, pos = _read_varint(buf, pos)
                        f = np.int64(key >> np.uint64(3))
                        if (key & np.uint64(7)) == 1 and 1 <= f <= group_len[g]:
                            for b in range(8):
                                scratch[b] = buf[pos + b]
                            values[i, j, base + f - 1] = as_double[0]
                            pos += 8
                        else:
                            pos = _skip(buf, pos, key & np.uint64(7))
                            if pos < 0:
                                return False
                else:
                    pos = _skip(buf, pos, wt)
                    if pos < 0:
                        return False
            if not named:
                return False
            stamps[i, j] = np.int64(sec) * 1_000_000_000 + np.int64(ns)
            j += 1
        if j != m or pos != end:
            return False
    return True
