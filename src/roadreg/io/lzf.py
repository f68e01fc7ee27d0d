"""LZF decompression (liblzf's format, as PCL's binary_compressed uses), in pure Python.

Works token by token with slice copies, not byte by byte, so a few MB take well
under a second.
"""
from __future__ import annotations


class LZFError(ValueError):
    pass


def decompress(data: bytes, expected_size: int) -> bytes:
    """Decompress an LZF stream to exactly `expected_size` bytes (LZFError otherwise)."""
    out = bytearray(expected_size)
    ip, op, n_in = 0, 0, len(data)
    while ip < n_in:
        ctrl = data[ip]
        ip += 1
        if ctrl < 32:  # literal run of ctrl + 1 bytes
            length = ctrl + 1
            if ip + length > n_in or op + length > expected_size:
                raise LZFError("literal run past the end of the data")
            out[op:op + length] = data[ip:ip + length]
            ip += length
            op += length
            continue
        length = ctrl >> 5
        ref = op - ((ctrl & 0x1F) << 8) - 1
        if length == 7:
            if ip >= n_in:
                raise LZFError("truncated back-reference length")
            length += data[ip]
            ip += 1
        if ip >= n_in:
            raise LZFError("truncated back-reference offset")
        ref -= data[ip]
        ip += 1
        length += 2
        if ref < 0 or op + length > expected_size:
            raise LZFError("back-reference outside the output")
        dist = op - ref
        if dist >= length:
            out[op:op + length] = out[ref:ref + length]
        else:  # overlapping copy repeats the last `dist` bytes
            pattern = bytes(out[ref:op])
            reps = -(-length // dist)
            out[op:op + length] = (pattern * reps)[:length]
        op += length
    if op != expected_size:
        raise LZFError(f"decompressed {op} bytes, header says {expected_size}")
    return bytes(out)


def compress_literal(data: bytes) -> bytes:
    """A valid (uncompressed) LZF stream of `data`: literal runs only; for writing PCD files."""
    out = bytearray()
    for start in range(0, len(data), 32):
        block = data[start:start + 32]
        out.append(len(block) - 1)
        out += block
    return bytes(out)
