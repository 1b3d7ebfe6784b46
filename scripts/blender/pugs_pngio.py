"""Minimal exact PNG writer/reader (zlib + numpy), for 8/16-bit gray, RGB and RGBA.

Used for the ground-truth images so that the stored integers are exactly what we
computed (no colour management, no channel reordering): channel 0 of the array is
the PNG's first channel (R, or gray).  Deterministic output (fixed filter choice
and zlib level), so ground-truth files are bit-stable.
"""
import struct
import zlib

import numpy as np

_COLOR_TYPE = {1: 0, 2: 4, 3: 2, 4: 6}  # channels -> PNG colour type


def _chunk(tag, data):
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)


def _paeth_predict(a, b, c):
    a, b, c = a.astype(np.int16), b.astype(np.int16), c.astype(np.int16)
    p = a + b - c
    pa, pb, pc = np.abs(p - a), np.abs(p - b), np.abs(p - c)
    return np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c)).astype(np.uint8)


def write_png(path, img):
    """Write a uint8 or uint16 array of shape (H,W), (H,W,1), (H,W,3) or (H,W,4)."""
    img = np.asarray(img)
    if img.ndim == 2:
        img = img[:, :, None]
    h, w, ch = img.shape
    if img.dtype == np.uint8:
        depth = 8
        raw = img.reshape(h, w * ch)
    elif img.dtype == np.uint16:
        depth = 16
        raw = img.astype(">u2").view(np.uint8).reshape(h, w * ch * 2)
    else:
        raise TypeError("write_png: need uint8 or uint16, got %s" % img.dtype)
    bpp = ch * depth // 8
    left = np.zeros_like(raw)
    left[:, bpp:] = raw[:, :-bpp]
    up = np.zeros_like(raw)
    up[1:] = raw[:-1]
    upleft = np.zeros_like(raw)
    upleft[1:, bpp:] = raw[:-1, :-bpp]
    # Paeth on every row: good for smooth depth/normal maps and piecewise-constant labels.
    filt = (raw.astype(np.int16) - _paeth_predict(left, up, upleft)).astype(np.uint8)
    body = np.hstack([np.full((h, 1), 4, dtype=np.uint8), filt]).tobytes()
    ihdr = struct.pack(">IIBBBBB", w, h, depth, _COLOR_TYPE[ch], 0, 0, 0)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) +
                _chunk(b"IDAT", zlib.compress(body, 9)) + _chunk(b"IEND", b""))


def read_png(path):
    """Read a non-interlaced 8/16-bit gray/GA/RGB/RGBA PNG into (H,W,C) uint8/uint16."""
    with open(path, "rb") as f:
        data = f.read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    pos, idat = 8, []
    while pos < len(data):
        n, tag = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if tag == b"IHDR":
            w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
        elif tag == b"IDAT":
            idat.append(body)
        pos += 12 + n
    assert interlace == 0 and depth in (8, 16), path
    ch = {0: 1, 4: 2, 2: 3, 6: 4}[ctype]
    bpp = ch * depth // 8
    stride = w * bpp
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), dtype=np.uint8).reshape(h, stride + 1)
    out = np.zeros((h, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.uint8)
    for y in range(h):
        ft, line = raw[y, 0], raw[y, 1:].astype(np.int32)
        if ft == 0:
            cur = line
        elif ft == 2:
            cur = line + prev
        else:
            cur = np.zeros(stride, dtype=np.int32)
            p = prev.astype(np.int32)
            for x in range(stride):  # sequential filters (slow path, small images only)
                a = cur[x - bpp] if x >= bpp else 0
                b = p[x]
                c = p[x - bpp] if x >= bpp else 0
                if ft == 1:
                    pred = a
                elif ft == 3:
                    pred = (a + b) // 2
                else:
                    pp = a + b - c
                    pa, pb, pc = abs(pp - a), abs(pp - b), abs(pp - c)
                    pred = a if (pa <= pb and pa <= pc) else (b if pb <= pc else c)
                cur[x] = (line[x] + pred) & 0xFF
        cur = (cur & 0xFF).astype(np.uint8)
        out[y] = cur
        prev = cur
    if depth == 16:
        return out.view(">u2").reshape(h, w, ch).astype(np.uint16)
    return out.reshape(h, w, ch)
