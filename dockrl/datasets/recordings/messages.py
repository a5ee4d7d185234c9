"""What a message holds, whatever recording it came from: field paths and images.

:func:`get_field` reads dotted field paths (``pose.position.x``,
``position[2]``) alike from ROS 1 / ROS 2 objects, protobuf messages and JSON
dicts; :func:`decode_image` turns an image message (raw rgb8/bgr8/mono8 or
compressed jpeg/png) into RGB uint8, checking a PNG's chunks first
(:func:`png_problem`) so a damaged one is one clean error, and the width and
height an image declares (a raw image's fields, a PNG's IHDR, a JPEG's frame
header) against the cap of :class:`~dockrl.datasets.recordings.limits.Limits`
before any pixel is decoded.
"""

from __future__ import annotations

import base64
import functools
import zlib
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.recordings.limits import Limits, check_image_size, encoded_image_size
from dockrl.datasets.recordings.model import SourceMessage
from dockrl.errors import EncodingError, LimitError

_MISSING = object()
__all__ = ["decode_image", "get_bytes", "get_field", "png_problem"]


def _indexable(value: Any) -> bool:
    """A list, tuple, array or protobuf repeated field (not a string, bytes or mapping)."""
    if isinstance(value, (str, bytes, bytearray, dict)):
        return False
    return hasattr(value, "__len__") and hasattr(value, "__getitem__")


@functools.cache
def _split(path: str) -> tuple[str, ...]:
    return tuple(path.split("."))


def get_field(obj: Any, path: str) -> Any:
    """The value at a dotted ``path`` of a decoded message (attribute, key or array index).

    Raises ``LookupError`` naming the missing part.

    >>> get_field({"pose": {"x": 1.5}}, "pose.x")
    1.5
    >>> get_field({"objects": [{"x": 1}, {"x": 2}]}, "objects.1.x")
    2
    >>> get_field({"pose": {}}, "pose.x")
    Traceback (most recent call last):
    ...
    LookupError: x
    """
    value = obj
    for part in _split(path):
        if type(value) is not dict and not part.isdigit():  # the common case: an attribute
            value = getattr(value, part, _MISSING)
        elif part.isdigit() and _indexable(value):
            index = int(part)  # an element of an array: `transforms.0.transform.translation.x`
            value = value[index] if index < len(value) else _MISSING
        elif isinstance(value, dict):
            value = value.get(part, _MISSING)
        else:
            value = getattr(value, part, _MISSING)
        if value is _MISSING:
            raise LookupError(part)
    return value


def _field(msg: Any, name: str) -> Any:
    try:
        return get_field(msg, name)
    except LookupError:
        return None


def get_bytes(data: Any) -> bytes:
    """A bytes field of any source: bytes, a list/array of ints, or base64 text (JSON)."""
    if isinstance(data, str):  # JSON: base64 (foxglove's convention)
        return base64.b64decode(data, validate=True)
    if isinstance(data, (bytes, bytearray, memoryview)):
        return bytes(data)
    return bytes(bytearray(data))  # a list of ints


def _raw_image(msg: Any, limits: Limits) -> NDArray[np.uint8]:
    width, height = int(_field(msg, "width")), int(_field(msg, "height"))
    check_image_size("raw image", width, height, limits)
    encoding = str(_field(msg, "encoding")).lower()
    channels = {"rgb8": 3, "bgr8": 3, "mono8": 1}.get(encoding)
    if channels is None:
        msg_ = f"image encoding {encoding!r} (supported: rgb8, bgr8, mono8)"
        raise EncodingError(msg_)
    data = get_bytes(_field(msg, "data"))
    step = int(_field(msg, "step") or width * channels)
    if width <= 0 or height <= 0 or step < width * channels or len(data) < step * height:
        need = step * height
        msg_ = (
            f"{width}x{height} {encoding} image, step {step}: needs {need} bytes, got {len(data)}"
        )
        raise EncodingError(msg_)
    buf = np.frombuffer(data, dtype=np.uint8, count=step * height).reshape(height, step)
    img = buf[:, : width * channels].reshape(height, width, channels)
    if encoding == "rgb8":
        return np.ascontiguousarray(img)
    import cv2

    code = cv2.COLOR_BGR2RGB if encoding == "bgr8" else cv2.COLOR_GRAY2RGB
    return np.asarray(cv2.cvtColor(img, code), dtype=np.uint8)


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_problem(data: bytes) -> str | None:
    """What is wrong with the chunk structure of PNG bytes (lengths, CRCs, IEND),
    or None. Checked before decoding, so a damaged PNG is a clean error rather
    than libpng's warnings on stderr (it prints them itself, then may decode
    garbage).

    >>> import zlib
    >>> def chunk(kind, data):
    ...     crc = zlib.crc32(kind + data).to_bytes(4, "big")
    ...     return len(data).to_bytes(4, "big") + kind + data + crc
    >>> good = PNG_SIGNATURE + chunk(b"IHDR", bytes(13)) + chunk(b"IEND", b"")
    >>> png_problem(good) is None
    True
    >>> png_problem(good[:-1] + b"x")
    'chunk IEND at byte 33: CRC mismatch'
    >>> png_problem(good[:-12])
    'no IEND chunk (truncated)'
    """
    if not data.startswith(PNG_SIGNATURE):
        return "no PNG signature"
    pos, view = len(PNG_SIGNATURE), memoryview(data)
    while pos + 12 <= len(data):
        length = int.from_bytes(view[pos : pos + 4], "big")
        end = pos + 12 + length
        kind = bytes(view[pos + 4 : pos + 8])
        name = kind.decode("latin-1")
        if end > len(data):
            return f"chunk {name} at byte {pos}: {length} bytes run past the end"
        if zlib.crc32(view[pos + 4 : end - 4]) != int.from_bytes(view[end - 4 : end], "big"):
            return f"chunk {name} at byte {pos}: CRC mismatch"
        if kind == b"IEND":
            return None
        pos = end
    return "no IEND chunk (truncated)"


def _compressed_image(msg: Any, limits: Limits) -> NDArray[np.uint8]:

    fmt = str(_field(msg, "format")).lower()
    if not any(k in fmt for k in ("jpeg", "jpg", "png")):
        msg_ = f"compressed image format {fmt!r} (supported: jpeg, png)"
        raise EncodingError(msg_)
    raw = get_bytes(_field(msg, "data"))
    if raw.startswith(PNG_SIGNATURE) or ("png" in fmt and raw):
        problem = png_problem(raw)
        if problem is not None:
            msg_ = f"cannot decode the {fmt} image ({len(raw)} bytes): {problem}"
            raise EncodingError(msg_)
    size = encoded_image_size(raw)
    if size is not None:
        check_image_size(f"{fmt} image", *size, limits)
    import cv2

    data = np.frombuffer(raw, dtype=np.uint8)
    bgr = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if bgr is None:
        msg_ = f"cannot decode the {fmt} image ({data.size} bytes)"
        raise EncodingError(msg_)
    return np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)


def decode_image(message: SourceMessage, limits: Limits | None = None) -> NDArray[np.uint8]:
    """The RGB uint8 (H, W, 3) image of an image message, or EncodingError
    (:class:`~dockrl.errors.LimitError` when it declares more pixels than ``limits``)."""
    msg = message.decode()
    limits = limits or Limits()
    try:
        if _field(msg, "format") is not None and _field(msg, "encoding") is None:
            return _compressed_image(msg, limits)
        if _field(msg, "encoding") is not None and _field(msg, "width") is not None:
            return _raw_image(msg, limits)
        text = "not an image message (needs width/height/encoding/data or format/data)"
        raise EncodingError(text)
    except (EncodingError, LimitError, ValueError, TypeError) as err:
        kind = LimitError if isinstance(err, LimitError) else EncodingError
        text = f"{message.path}: topic {message.topic}: log_time {message.log_time}: {err}"
        raise kind(text) from err
