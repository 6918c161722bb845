"""A picture of per-cable instances to check by eye: each cable its own colour, numbered.

Part of :mod:`cablekit.detect.cable_instances`. The image is dimmed; each cable's
pixels are tinted in its colour and its centre line drawn over them, with its
number at the middle of the line; crossings are ringed in white, rejected
pieces boxed in grey. A title bar above the image says how many cables,
crossings and rejected pieces there are, and a legend gives each cable's
colour, width and length.
"""

from __future__ import annotations

import cv2
import numpy as np

from cablekit.detect.cable_instances import CableInstances

#: Distinct colours (RGB), cycled for cables beyond their number.
PALETTE = np.array(
    [
        [230, 25, 75],
        [60, 180, 75],
        [255, 225, 25],
        [0, 130, 200],
        [245, 130, 48],
        [145, 30, 180],
        [70, 240, 240],
        [240, 50, 230],
        [210, 245, 60],
        [250, 190, 212],
        [0, 128, 128],
        [220, 190, 255],
        [170, 110, 40],
        [255, 250, 200],
        [128, 0, 0],
        [170, 255, 195],
    ],
    dtype=np.uint8,
)


def cable_colour(label: int) -> tuple[int, int, int]:
    """RGB colour of cable ``label`` (1, 2, ...)."""
    r, g, b = PALETTE[(int(label) - 1) % len(PALETTE)]
    return int(r), int(g), int(b)


def _text(img: np.ndarray, text: str, org: tuple[int, int], scale: float, colour) -> None:
    """Text with a dark outline, readable on any background."""
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)


def instances_overlay(
    rgb: np.ndarray | None, result: CableInstances, title: str = ""
) -> np.ndarray:
    """The overlay picture, ``(H + bar, W, 3)`` uint8 RGB (a title bar above the image).

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array, or None
        The image (None: a black background).
    result : CableInstances
    title : str
        Shown first in the title bar (e.g. the file name).
    """
    h, w = result.labels.shape
    base = np.zeros((h, w, 3), np.uint8) if rgb is None else np.asarray(rgb, np.uint8)
    img = (base.astype(np.float32) * 0.45).astype(np.uint8)
    lut = np.zeros((len(result.cables) + 1, 3), np.float32)
    for c in result.cables:
        lut[c.label] = cable_colour(c.label)
    on = result.labels > 0
    tint = lut[np.minimum(result.labels, len(result.cables))]
    img[on] = (0.35 * img[on] + 0.65 * tint[on]).astype(np.uint8)
    scale = max(0.4, min(w, h) / 900.0)
    for c in result.cables:
        pts = np.round(c.centre_line * 16).astype(np.int32)
        cv2.polylines(img, [pts], bool(c.closed), (255, 255, 255), 1, cv2.LINE_AA, shift=4)
    for r in result.rejected:
        x0, y0, x1, y1 = r.bbox
        cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), (128, 128, 128), 1)
    for x in result.crossings:
        centre = (round(x.position[0]), round(x.position[1]))
        cv2.circle(img, centre, max(6, int(8 * scale)), (255, 255, 255), 2, cv2.LINE_AA)
    for c in result.cables:
        mid = c.centre_line[len(c.centre_line) // 2]
        org = (int(mid[0]) + 4, int(mid[1]) - 4)
        _text(img, str(c.label), org, 0.6 * scale + 0.2, cable_colour(c.label))
    return np.vstack([_title_bar(result, w, title, scale), img])


def _title_bar(result: CableInstances, width: int, title: str, scale: float) -> np.ndarray:
    """Dark bar: counts, then a legend swatch per cable (as many rows as fit in four)."""
    line_h = int(22 * scale + 8)
    head = (
        f"{title + ': ' if title else ''}{len(result.cables)} cables, "
        f"{len(result.crossings)} crossings, {len(result.rejected)} rejected"
    )
    entries = [
        (c.label, f"{c.label}: {c.width:.0f} px wide, {c.length:.0f} px") for c in result.cables
    ]
    font = cv2.FONT_HERSHEY_SIMPLEX
    size = 0.45 * scale + 0.15
    rows: list[list[tuple[int, str, int]]] = [[]]
    x = 8
    for label, text in entries:
        tw = cv2.getTextSize(text, font, size, 1)[0][0] + 30
        if x + tw > width and rows[-1]:
            rows.append([])
            x = 8
        rows[-1].append((label, text, x))
        x += tw
    rows = rows[:4]
    bar = np.full((line_h * (1 + len(rows)) + 6, width, 3), 24, np.uint8)
    cv2.putText(bar, head, (8, line_h - 4), font, size + 0.1, (255, 255, 255), 1, cv2.LINE_AA)
    for r, row in enumerate(rows):
        y = line_h * (r + 2) - 4
        for label, text, x0 in row:
            colour = cable_colour(label)
            cv2.rectangle(bar, (x0, y - int(10 * scale) - 2), (x0 + 14, y), colour, -1)
            cv2.putText(bar, text, (x0 + 20, y), font, size, colour, 1, cv2.LINE_AA)
    return bar
