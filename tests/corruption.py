"""Byte corruptions for the fuzz tests of the recording readers (hypothesis)."""

from __future__ import annotations

from hypothesis import strategies as st

#: one corruption: (kind, where in [0, 1], what in [0, 1])
CORRUPTION = st.tuples(
    st.sampled_from(["truncate", "flip", "splice"]), st.floats(0, 1), st.floats(0, 1)
)


def corrupt(seed: bytes, ops: list[tuple[str, float, float]], *, block: int = 64) -> bytes:
    """``seed`` truncated, with a byte flipped, or with ``block`` bytes spliced from
    elsewhere in it, once per op."""
    data = bytearray(seed)
    for op, a, b in ops:
        if not data:
            break
        pos = int(a * (len(data) - 1))
        if op == "truncate":
            data = data[:pos]
        elif op == "flip":
            data[pos] ^= 1 + int(b * 254)
        else:
            src = int(b * (len(data) - 1))
            chunk = data[src : src + block]
            data[pos : pos + len(chunk)] = chunk
    return bytes(data)
