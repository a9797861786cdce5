"""Printable ArUco markers: a PNG that carries its physical size, or an A4 PDF.

A printed marker is only as good as its size: pose estimation scales every translation
by the marker length the user types in. So

* the PNG is the marker alone (black border to black border), `size_mm` at `dpi`, with
  a pHYs chunk saying so, for programs that honour it ("print at 100 %");
* the PDF is one A4 page with the marker drawn at exactly `size_mm` (the image is
  scaled by the page, independent of `dpi`), a white quiet zone, a thin grey cutting
  frame around it and a caption such as "DICT_4X4_50 id 0, 40 mm". Print it at
  "actual size", not "fit to page".

Both files are written with the standard library and OpenCV only (OpenCV cannot set a
PNG's resolution, so the pHYs chunk is spliced in here; the PDF is written by hand).
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
import numpy.typing as npt

from inputs.errors import InputError
from inputs.marker.detect import get_dictionary

MM_PER_INCH = 25.4
PT_PER_INCH = 72.0
A4_SIZE_MM: tuple[float, float] = (210.0, 297.0)
# The page margin the PDF keeps clear (printers cannot print to the edge) [mm].
PAGE_MARGIN_MM = 10.0
# White around the marker inside the cutting frame, in marker modules (bits): detectors
# need a light quiet zone around the black border.
QUIET_ZONE_MODULES = 1.0
CUT_FRAME_WIDTH_PT = 0.3
CUT_FRAME_GREY = 0.5
CAPTION_FONT_PT = 10.0
CAPTION_GAP_MM = 4.0
# PNG pHYs unit specifier 1: pixels per metre.
_PNG_PHYS_UNIT_METRE = 1

MarkerFormat = Literal[".png", ".pdf"]
MARKER_FORMATS: tuple[MarkerFormat, ...] = (".png", ".pdf")


def dictionary_size(dictionary: str) -> int:
    """How many markers the dictionary holds (valid ids are 0 .. size-1).

    Raises:
        InputError: unknown dictionary; the message lists the valid names.
    """
    return int(get_dictionary(dictionary).bytesList.shape[0])


def check_marker_id(dictionary: str, marker_id: int) -> None:
    """Raise InputError unless `marker_id` is an id of `dictionary`."""
    n = dictionary_size(dictionary)
    if isinstance(marker_id, bool) or not isinstance(marker_id, int | np.integer):
        raise InputError(f"marker id must be an integer, got {marker_id!r}", field="id")
    if not 0 <= marker_id < n:
        raise InputError(
            f"marker id {marker_id} is outside {dictionary}, whose ids are 0..{n - 1}",
            field="id",
        )


def marker_modules(dictionary: str, border_bits: int = 1) -> int:
    """Modules (bits) across a marker including its black border."""
    return int(get_dictionary(dictionary).markerSize) + 2 * border_bits


def marker_image(
    dictionary: str, marker_id: int, size_px: int, border_bits: int = 1
) -> npt.NDArray[np.uint8]:
    """The canonical marker image, black border to black border.

    Args:
        dictionary: predefined dictionary name, e.g. "DICT_4X4_50".
        marker_id: id within the dictionary.
        size_px: side of the square image [px]; at least one pixel per module. A
            multiple of `marker_modules(dictionary, border_bits)` gives equal modules.
        border_bits: width of the black border, in modules.

    Returns:
        (size_px, size_px) uint8, 0 black and 255 white.
    """
    d = get_dictionary(dictionary)
    check_marker_id(dictionary, marker_id)
    if border_bits < 1:
        raise InputError(f"border_bits must be at least 1, got {border_bits}", field="border_bits")
    modules = marker_modules(dictionary, border_bits)
    if size_px < modules:
        raise InputError(
            f"size_px {size_px} is below the marker's {modules} modules", field="size_px"
        )
    img = cv2.aruco.generateImageMarker(d, int(marker_id), int(size_px), borderBits=border_bits)
    return np.asarray(img, dtype=np.uint8)


@dataclass(frozen=True)
class PrintedMarker:
    """What `write_marker` wrote.

    Attributes:
        path: the file.
        dictionary: the dictionary name.
        marker_id: the marker's id.
        size_mm: [mm] printed side of the marker, black border to black border (for a
            PNG, size_px at the pHYs resolution: size_mm to about 1e-4 relative).
        size_px: [px] side of the marker image (in the PNG, or embedded in the PDF):
            round(size_mm / 25.4 * dpi) for a PNG, the next multiple of the marker's
            module count for a PDF.
        dpi: [px/inch] the image's effective resolution at size_mm (close to the dpi
            asked for, not equal: the pixel count is whole).
    """

    path: Path
    dictionary: str
    marker_id: int
    size_mm: float
    size_px: int
    dpi: float


def write_marker(
    path: str | Path, dictionary: str, marker_id: int, size_mm: float, dpi: float = 300.0
) -> PrintedMarker:
    """Write a printable marker as `.png` or `.pdf`, chosen by the suffix of `path`.

    Args:
        path: output file; `.png` (marker only, pHYs set) or `.pdf` (A4 page).
        dictionary: predefined dictionary name, e.g. "DICT_4X4_50".
        marker_id: id within the dictionary.
        size_mm: [mm] side of the printed marker, black border to black border.
        dpi: [px/inch] resolution of the marker image.

    Raises:
        InputError: unknown dictionary, id out of range, a size that does not fit on
            the page, an unknown suffix, or a file that cannot be written.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MARKER_FORMATS:
        raise InputError(
            f"unknown marker file type {path.suffix!r}; valid: {', '.join(MARKER_FORMATS)}",
            path=path,
        )
    name = dictionary
    check_marker_id(name, marker_id)
    if not (math.isfinite(size_mm) and size_mm > 0.0):
        raise InputError(f"size_mm must be positive, got {size_mm!r}", field="size_mm")
    if not (math.isfinite(dpi) and dpi > 0.0):
        raise InputError(f"dpi must be positive, got {dpi!r}", field="dpi")
    if suffix == ".png":
        data, size_px, printed_mm = _marker_png(name, marker_id, size_mm, dpi)
    else:
        data, size_px = _marker_pdf(name, marker_id, size_mm, dpi)
        printed_mm = float(size_mm)
    out_dpi = size_px / (printed_mm / MM_PER_INCH)
    try:
        path.write_bytes(data)
    except OSError as e:
        raise InputError(f"cannot write: {e.strerror or e}", path=path) from None
    return PrintedMarker(path, name, int(marker_id), printed_mm, size_px, out_dpi)


# --- PNG -------------------------------------------------------------------------------


def _marker_png(name: str, marker_id: int, size_mm: float, dpi: float) -> tuple[bytes, int, float]:
    size_px = max(marker_modules(name), round(size_mm / MM_PER_INCH * dpi))
    # pHYs counts whole pixels per metre; choosing it from the pixel count (rather than
    # from dpi) makes the printed side size_mm to 1e-4 relative, not to half a pixel.
    px_per_m = round(size_px / (size_mm / 1000.0))
    img = marker_image(name, marker_id, size_px)
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise InputError("OpenCV could not encode the PNG", field="png")
    return png_with_phys(buf.tobytes(), px_per_m), size_px, size_px / px_per_m * 1000.0


def png_with_phys(png: bytes, px_per_m: int) -> bytes:
    """`png` with a pHYs chunk (square pixels, `px_per_m` pixels per metre).

    The chunk goes right after IHDR (it must precede IDAT); an existing pHYs is replaced.
    """
    signature = b"\x89PNG\r\n\x1a\n"
    if not png.startswith(signature):
        raise InputError("not a PNG stream", field="png")
    chunks: list[tuple[bytes, bytes]] = []
    pos = len(signature)
    while pos < len(png):
        (length,) = struct.unpack(">I", png[pos : pos + 4])
        ctype = png[pos + 4 : pos + 8]
        chunks.append((ctype, png[pos + 8 : pos + 8 + length]))
        pos += 12 + length
    phys = struct.pack(">IIB", px_per_m, px_per_m, _PNG_PHYS_UNIT_METRE)
    out = [signature]
    for ctype, data in chunks:
        if ctype == b"pHYs":
            continue
        out.append(_png_chunk(ctype, data))
        if ctype == b"IHDR":
            out.append(_png_chunk(b"pHYs", phys))
    return b"".join(out)


def _png_chunk(ctype: bytes, data: bytes) -> bytes:
    crc = zlib.crc32(ctype + data) & 0xFFFFFFFF
    return struct.pack(">I", len(data)) + ctype + data + struct.pack(">I", crc)


def png_phys(png: bytes) -> tuple[int, int, int] | None:
    """(x, y, unit) of the PNG's pHYs chunk, or None when it has none."""
    pos = 8
    while pos + 8 <= len(png):
        (length,) = struct.unpack(">I", png[pos : pos + 4])
        if png[pos + 4 : pos + 8] == b"pHYs":
            x, y, unit = struct.unpack(">IIB", png[pos + 8 : pos + 17])
            return x, y, unit
        pos += 12 + length
    return None


# --- PDF -------------------------------------------------------------------------------


def _pt(mm: float) -> float:
    return mm / MM_PER_INCH * PT_PER_INCH


def _pdf_text(s: str) -> str:
    return s.replace("\\", "\\\\").replace("(", "\\(").replace(")", "\\)")


def _marker_pdf(name: str, marker_id: int, size_mm: float, dpi: float) -> tuple[bytes, int]:
    modules = marker_modules(name)
    quiet_mm = QUIET_ZONE_MODULES * size_mm / modules
    frame_mm = size_mm + 2.0 * quiet_mm
    page_w_mm, page_h_mm = A4_SIZE_MM
    usable_w = page_w_mm - 2 * PAGE_MARGIN_MM
    usable_h = page_h_mm - 2 * PAGE_MARGIN_MM - CAPTION_GAP_MM - 2 * CAPTION_FONT_PT / 72 * 25.4
    if frame_mm > min(usable_w, usable_h):
        largest = min(usable_w, usable_h) / (1.0 + 2.0 * QUIET_ZONE_MODULES / modules)
        raise InputError(
            f"a {size_mm:g} mm marker with its quiet zone does not fit on A4; "
            f"the largest is {math.floor(largest)} mm",
            field="size_mm",
        )
    # An integer number of pixels per module keeps the modules equal; the page scales the
    # image to exactly size_mm, so the pixel count only sets the sharpness.
    px_per_module = max(1, math.ceil(size_mm / MM_PER_INCH * dpi / modules))
    size_px = modules * px_per_module
    img = marker_image(name, marker_id, size_px)

    page_w, page_h = _pt(page_w_mm), _pt(page_h_mm)
    side = _pt(size_mm)
    x0 = (page_w - side) / 2.0
    y0 = (page_h - side) / 2.0 + _pt(10.0)  # a little above centre, the caption below
    q = _pt(quiet_mm)
    caption = f"{name} id {marker_id}, {size_mm:g} mm"
    content = "\n".join(
        [
            "q",
            f"{CUT_FRAME_GREY:g} G {CUT_FRAME_WIDTH_PT:g} w",
            f"{x0 - q:.4f} {y0 - q:.4f} {side + 2 * q:.4f} {side + 2 * q:.4f} re S",
            "Q",
            "q",
            f"{side:.4f} 0 0 {side:.4f} {x0:.4f} {y0:.4f} cm",
            "/Im0 Do",
            "Q",
            "BT",
            f"/F1 {CAPTION_FONT_PT:g} Tf",
            f"{x0 - q:.4f} {y0 - q - _pt(CAPTION_GAP_MM) - CAPTION_FONT_PT:.4f} Td",
            f"({_pdf_text(caption)}) Tj",
            "ET",
        ]
    ).encode("ascii")
    image_data = zlib.compress(np.ascontiguousarray(img).tobytes())
    objects: list[bytes] = [
        b"<< /Type /Catalog /Pages 2 0 R >>",
        b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
        (
            f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {page_w:.4f} {page_h:.4f}] "
            f"/Resources << /XObject << /Im0 5 0 R >> /Font << /F1 6 0 R >> >> "
            f"/Contents 4 0 R >>"
        ).encode("ascii"),
        _pdf_stream(b"", content),
        _pdf_stream(
            (
                f"/Type /XObject /Subtype /Image /Width {size_px} /Height {size_px} "
                f"/ColorSpace /DeviceGray /BitsPerComponent 8 /Interpolate false "
                f"/Filter /FlateDecode"
            ).encode("ascii"),
            image_data,
        ),
        b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica /Encoding /WinAnsiEncoding >>",
    ]
    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for i, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += f"{i} 0 obj\n".encode("ascii") + body + b"\nendobj\n"
    xref = len(out)
    out += f"xref\n0 {len(objects) + 1}\n".encode("ascii")
    out += b"0000000000 65535 f \n"
    for off in offsets:
        out += f"{off:010d} 00000 n \n".encode("ascii")
    out += (
        f"trailer\n<< /Size {len(objects) + 1} /Root 1 0 R >>\nstartxref\n{xref}\n%%EOF\n"
    ).encode("ascii")
    return bytes(out), size_px


def _pdf_stream(extra_dict: bytes, data: bytes) -> bytes:
    head = b"<< " + extra_dict + (b" " if extra_dict else b"") + f"/Length {len(data)} >>".encode()
    return head + b"\nstream\n" + data + b"\nendstream"
