"""Camera frames from bytes: the format and size read from the header, checked before anything is decoded.

A 629-byte JPEG can claim 30000 x 30000 pixels; decoding it first (as ``cv2.imdecode`` does) costs
gigabytes before its size can be refused. Here the signature says which format it is (JPEG and PNG
only, whatever other formats OpenCV reads), the header says how large it is, and only a frame of the
expected size, or below ``MAX_DECODE_PIXELS`` where no size is expected, is decoded.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import cv2
import numpy as np

from .errors import BadInput, UnsupportedMedia

JPEG_SIGNATURE = b"\xff\xd8\xff"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MAX_DECODE_PIXELS = 4096 * 4096  # any decode, size expected or not (a 4K camera is 8.3 Mpx)
# JPEG start-of-frame markers: C0..CF but DHT (C4), JPG (C8) and DAC (CC), which share the range.
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}
_JPEG_NO_LENGTH = {0x01, *range(0xD0, 0xD8)}  # TEM and RSTn stand alone


@dataclass(frozen=True)
class ImageHeader:
    format: str  # "jpeg" or "png"
    width: int
    height: int


def image_format(data: bytes) -> str:
    """``"jpeg"`` or ``"png"`` from the bytes' signature; UnsupportedMedia for anything else."""
    if data.startswith(JPEG_SIGNATURE):
        return "jpeg"
    if data.startswith(PNG_SIGNATURE):
        return "png"
    raise UnsupportedMedia("frames are JPEG or PNG (checked from the bytes' signature)")


def read_header(data: bytes) -> ImageHeader:
    """Format and size from the header alone; UnsupportedMedia for another format, BadInput for a broken one."""
    fmt = image_format(data)
    size = _png_size(data) if fmt == "png" else _jpeg_size(data)
    if size is None:
        raise BadInput(f"the {fmt.upper()} header is truncated or corrupt")
    return ImageHeader(fmt, *size)


def _png_size(data: bytes) -> tuple[int, int] | None:
    # The first chunk must be IHDR: length (13), type, width, height.
    if len(data) < 24 or data[12:16] != b"IHDR":
        return None
    return struct.unpack(">II", data[16:24])


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in _JPEG_NO_LENGTH:
            i += 2
            continue
        (length,) = struct.unpack(">H", data[i + 2:i + 4])
        if marker in _JPEG_SOF:
            if i + 9 > len(data):
                return None
            height, width = struct.unpack(">HH", data[i + 5:i + 9])
            return width, height
        if marker == 0xDA or length < 2:  # start of scan before any frame header
            return None
        i += 2 + length
    return None


def decode_image(data: bytes, expected_size: tuple[int, int] | None = None, what: str = "the frame") -> np.ndarray:
    """RGB uint8 from JPEG or PNG bytes. expected_size (width, height): any other size is refused from the
    header, before decoding; None: anything up to ``MAX_DECODE_PIXELS``."""
    header = read_header(data)
    if expected_size is not None and (header.width, header.height) != tuple(expected_size):
        raise BadInput(f"{what} is {header.width}x{header.height}; expected {expected_size[0]}x{expected_size[1]}")
    if header.width * header.height > MAX_DECODE_PIXELS:
        raise BadInput(f"{what} is {header.width}x{header.height}: over {MAX_DECODE_PIXELS} pixels")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None or img.shape[:2] != (header.height, header.width):
        raise BadInput(f"{what} is not a decodable {header.format.upper()} image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
