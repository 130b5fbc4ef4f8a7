"""Reading photos and writing result tables.  The only module that touches files."""
from __future__ import annotations

import json
import math
import os
import struct
from pathlib import Path

import numpy as np

from ricemill.jsonutil import json_default

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp"}
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# PNG chunks that can make Pillow's picture more than the stored pixels: EXIF or XMP
# (an orientation to apply, also as text) and transparency
_PNG_PILLOW_CHUNKS = {b"eXIf", b"iTXt", b"tEXt", b"zTXt", b"tRNS"}


class ImageReadError(Exception):
    """A photo that cannot be used; the message is one human-readable line."""


def collect_images(paths) -> tuple[list[Path], list[tuple[Path, str]]]:
    """Expand files and folders into image files.

    Returns ``(images, problems)``: ``problems`` lists ``(path, reason)`` for
    paths that do not exist or cannot be listed, so that the caller can write
    an error row for them instead of stopping.
    """
    images: list[Path] = []
    problems: list[tuple[Path, str]] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            try:
                entries = sorted(p.iterdir())
            except OSError as exc:
                problems.append((p, f"cannot list folder: {exc.strerror or exc}"))
                continue
            images.extend(e for e in entries if e.is_file() and e.suffix.lower() in IMAGE_SUFFIXES)
        elif p.is_file():
            images.append(p)
        elif p.exists():
            problems.append((p, "not a regular file or folder"))
        else:
            problems.append((p, "no such file or folder"))
    # keep the order, drop duplicates
    seen = set()
    unique = []
    for im in images:
        k = os.path.abspath(im)
        if k not in seen:
            seen.add(k)
            unique.append(im)
    return unique, problems


def _plain_rgb_png(data: bytes) -> bool:
    """Whether ``data`` is an 8-bit RGB PNG whose picture is its pixels as stored (none of
    ``_PNG_PILLOW_CHUNKS``).  The chunks are walked up to IEND: a truncated file is not plain."""
    if data[:8] != _PNG_SIGNATURE or data[12:16] != b"IHDR" or data[24:26] != b"\x08\x02":
        return False
    i = 8
    while i + 8 <= len(data):
        n, kind = struct.unpack_from(">I4s", data, i)
        if kind in _PNG_PILLOW_CHUNKS:
            return False
        if kind == b"IEND":
            return True
        i += 12 + n   # length, type, data, CRC
    return False


def _read_plain_png(p: Path, max_pixels: float) -> np.ndarray | None:
    """A plain 8-bit RGB PNG (:func:`_plain_rgb_png`) of at most ``max_pixels`` decoded by
    OpenCV, else None.

    PNG is lossless, so these are the very pixels Pillow gives, but OpenCV decodes straight
    into the array, where Pillow copies its pixels twice to hand them over.  Anything else
    (larger pictures too: Pillow's decompression-bomb check) and any failure is left to Pillow.
    """
    try:
        with open(p, "rb") as f:
            if f.read(8) != _PNG_SIGNATURE:
                return None
            f.seek(0)
            data = f.read()
    except OSError:
        return None
    if not _plain_rgb_png(data) or math.prod(struct.unpack_from(">II", data, 16)) > max_pixels:
        return None
    import cv2

    buf = np.frombuffer(data, np.uint8)
    rgb = getattr(cv2, "IMREAD_COLOR_RGB", None)   # OpenCV >= 4.11
    if rgb is not None:
        return cv2.imdecode(buf, rgb | cv2.IMREAD_IGNORE_ORIENTATION)
    bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR | cv2.IMREAD_IGNORE_ORIENTATION)
    return None if bgr is None else cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def read_image(path) -> np.ndarray:
    """Read a photo as an RGB array (EXIF orientation applied).

    8-bit files come back as uint8; 16-bit and float files as float32 rescaled
    to 0..255 so that every threshold means the same for every file.
    Raises :class:`ImageReadError` with a one-line reason.
    """
    from PIL import Image, ImageOps, UnidentifiedImageError

    p = Path(path)
    if not os.access(p, os.R_OK):
        raise ImageReadError("cannot read file (permission denied)" if p.exists() else "no such file")
    if p.stat().st_size == 0:
        raise ImageReadError("empty file (0 bytes)")
    arr = _read_plain_png(p, Image.MAX_IMAGE_PIXELS or math.inf)
    if arr is not None:
        return _checked(arr)
    try:
        with Image.open(p) as im:
            im.load()
            ImageOps.exif_transpose(im, in_place=True)   # no copy of an upright photo
            mode = im.mode
            if mode in ("I;16", "I;16B", "I;16L", "I"):
                a = np.asarray(im, dtype=np.float32)
                a = a * (255.0 / 65535.0) if a.max() > 255 else a
                arr = np.repeat(a[:, :, None], 3, axis=2)
            elif mode == "F":
                a = np.asarray(im, dtype=np.float32)
                arr = np.repeat(a[:, :, None], 3, axis=2)
            else:
                arr = np.asarray(im if mode == "RGB" else im.convert("RGB"), dtype=np.uint8)
    except UnidentifiedImageError:
        raise ImageReadError(f"not an image file that can be decoded (is it really a {p.suffix or 'picture'}?)") from None
    except OSError as exc:
        msg = str(exc)
        if "truncated" in msg.lower():
            raise ImageReadError("truncated or damaged image file (re-copy it from the camera)") from None
        raise ImageReadError(f"cannot decode image: {msg}") from None
    except Exception as exc:  # decoders raise assorted errors on damaged data
        raise ImageReadError(f"cannot decode image: {type(exc).__name__}: {exc}") from None
    return _checked(arr)


def _checked(arr: np.ndarray) -> np.ndarray:
    """The decoded photo, unless it is too small to measure."""
    if arr.ndim != 3 or arr.shape[0] < 8 or arr.shape[1] < 8:
        raise ImageReadError(f"image too small ({arr.shape[1]}x{arr.shape[0]} px)")
    return arr


def write_json(path, obj) -> None:
    tmp = Path(str(path) + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=json_default) + "\n")
    os.replace(tmp, path)


def write_imagej_rois(path, polygons, names) -> None:
    """An ImageJ ROI set (the ``.zip`` that Fiji's ROI Manager opens): one polygon ROI per outline.

    ``polygons`` are (n, 2) x, y arrays in the photo's pixels, ImageJ's frame
    (pixel (col, row) covers [col, col+1) x [row, row+1)); float outlines are
    stored with ImageJ's sub-pixel coordinates (float32), integer ones (traced
    pixel outlines) as integers.  ``names[i]`` names the i-th ROI and its
    entry ``<name>.roi``.  The file is replaced, never appended to.
    """
    from roifile import ROI_TYPE, ImagejRoi, roiwrite

    rois = []
    for poly, name in zip(polygons, names, strict=True):
        p = np.asarray(poly)
        if p.dtype.kind == "f" and np.array_equal(p, np.round(p)):
            p = p.astype(np.int64)
        r = ImagejRoi.frompoints(p, name=str(name))
        r.roitype = ROI_TYPE.POLYGON
        rois.append(r)
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.unlink(missing_ok=True)
    roiwrite(tmp, rois, mode="w")
    os.replace(tmp, path)
