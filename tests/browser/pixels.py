"""Reading what the browser drew: the map's canvas as an RGB array (from a screenshot of the
element, so it is what is on screen), and the share of it in given colours."""

from __future__ import annotations

import cv2
import numpy as np


def canvas_pixels(page, selector: str = "#map canvas") -> np.ndarray:
    png = page.locator(selector).screenshot()
    bgr = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    return bgr[..., ::-1]


def rgb(hex_colour: str) -> np.ndarray:
    return np.array([int(hex_colour[i : i + 2], 16) for i in (1, 3, 5)])


def colour_share(pixels: np.ndarray, colours: list[str], tolerance: int = 40) -> float:
    """The share of pixels within ``tolerance`` (sum of channel differences) of a colour."""
    px = pixels.reshape(-1, 3).astype(int)
    near = np.zeros(len(px), bool)
    for c in colours:
        near |= np.abs(px - rgb(c)).sum(1) <= tolerance
    return float(near.mean())
