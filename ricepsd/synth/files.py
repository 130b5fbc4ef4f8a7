"""Writing a photo with its truth sidecars (and EXIF orientation), reading the truth back."""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from .scene import SynthPhoto


def _sidecars(path: Path) -> tuple[Path, Path]:
    path = Path(path)
    return path.with_suffix(".truth.csv"), path.with_suffix(".meta.json")


_EXIF_STORE = {
    1: lambda a: a,
    2: lambda a: a[:, ::-1],
    3: lambda a: a[::-1, ::-1],
    4: lambda a: a[::-1, :],
    5: lambda a: np.transpose(a, (1, 0, 2)),
    6: lambda a: np.rot90(a, 1),        # viewer rotates 90 deg clockwise
    7: lambda a: np.rot90(a, -1)[::-1, :],
    8: lambda a: np.rot90(a, -1),       # viewer rotates 90 deg counter-clockwise
}


def write_photo(photo: SynthPhoto, path, *, jpeg_quality: int = 92,
                polygons: bool = False, exif_orientation: int | None = None) -> Path:
    """Write the image (format by extension: .jpg/.jpeg/.png/.tif/.bmp) and
    ``<stem>.truth.csv`` and ``<stem>.meta.json`` next to it; with
    ``polygons=True`` also ``<stem>.polygons.npz`` (``k<kernel_id>`` arrays).

    When the photo was made with ``jpeg_quality`` and is written as JPEG,
    the very bytes made then are written, so the file decodes to exactly
    ``photo.image``; otherwise a JPEG is encoded at ``jpeg_quality``.

    ``exif_orientation`` (1-8, JPEG only) stores the pixels as a phone held
    sideways would, with that EXIF Orientation tag, so that a reader that
    honours EXIF sees ``photo.image`` and the truth applies in that upright
    frame (the pixels are re-encoded at the photo's or ``jpeg_quality``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ext = path.suffix.lower()
    if exif_orientation is not None:
        if ext not in (".jpg", ".jpeg"):
            raise ValueError("exif_orientation needs a .jpg/.jpeg path")
        if int(exif_orientation) not in _EXIF_STORE:
            raise ValueError("exif_orientation must be 1..8")
        from PIL import Image
        stored = np.ascontiguousarray(_EXIF_STORE[int(exif_orientation)](photo.image))
        exif = Image.Exif()
        exif[0x0112] = int(exif_orientation)
        q = photo.meta.get("params", {}).get("jpeg_quality") or jpeg_quality
        Image.fromarray(stored).save(path, quality=int(q), exif=exif.tobytes())
        photo = SynthPhoto(photo.image, photo.truth,
                           dict(photo.meta, exif_orientation=int(exif_orientation),
                                stored_size=[stored.shape[1], stored.shape[0]]),
                           photo.polygons)
    elif ext in (".jpg", ".jpeg") and photo.jpeg_bytes is not None:
        path.write_bytes(photo.jpeg_bytes)
    else:
        params: list[int] = []
        if ext in (".jpg", ".jpeg"):
            params = [int(cv2.IMWRITE_JPEG_QUALITY), int(jpeg_quality)]
        if not cv2.imwrite(str(path), cv2.cvtColor(photo.image, cv2.COLOR_RGB2BGR), params):
            raise OSError(f"could not write {path}")
    tpath, mpath = _sidecars(path)
    photo.truth.to_csv(tpath, index=False, float_format="%.6f")
    with open(mpath, "w") as f:
        json.dump(photo.meta, f, indent=1)
    if polygons:
        np.savez_compressed(path.with_suffix(".polygons.npz"),
                            **{f"k{k}": p for k, p in enumerate(photo.polygons)})
    return path


def read_truth(image_path) -> tuple[pd.DataFrame, dict]:
    """Load the truth table and meta written by :func:`write_photo`."""
    tpath, mpath = _sidecars(Path(image_path))
    truth = pd.read_csv(tpath)
    with open(mpath) as f:
        meta = json.load(f)
    return truth, meta


