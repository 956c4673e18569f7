"""The map-quality curves as a PNG (drawn with OpenCV): lateral error p50 and p90 (m, left
axis) and AP@1.0 m (right axis, 0-1) against the number of traversals fused (log scale)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

SIZE, MARGIN = (720, 440), 70
BLACK, BLUE, LIGHT, GREEN = (0, 0, 0), (200, 90, 30), (230, 180, 140), (40, 150, 40)
FONT = cv2.FONT_HERSHEY_SIMPLEX


def draw_curves(rows: list[dict], path: Path) -> None:
    w, h = SIZE
    img = np.full((h, w, 3), 255, np.uint8)
    n = np.array([r["traversals"] for r in rows], dtype=float)
    p50 = np.array([r["lateral_p50_m"] for r in rows])
    p90 = np.array([r["lateral_p90_m"] for r in rows])
    ap = np.array([r["ap_1_0"] for r in rows])
    top = max(float(np.nanmax(p90)) * 1.1, 0.5) if len(rows) else 1.0
    x_of = lambda v: MARGIN + np.log(v) / np.log(max(n.max(), 2)) * (w - 2 * MARGIN)  # noqa: E731
    y_m = lambda v: h - MARGIN - v / top * (h - 2 * MARGIN)  # noqa: E731
    y_ap = lambda v: h - MARGIN - v * (h - 2 * MARGIN)  # noqa: E731
    cv2.rectangle(img, (MARGIN, MARGIN), (w - MARGIN, h - MARGIN), BLACK, 1)
    for values, y_of, colour in ((p50, y_m, BLUE), (p90, y_m, LIGHT), (ap, y_ap, GREEN)):
        pts = np.stack([x_of(n), y_of(values)], 1).astype(np.int32)
        cv2.polylines(img, [pts], False, colour, 2, cv2.LINE_AA)
        for p in pts:
            cv2.circle(img, (int(p[0]), int(p[1])), 4, colour, -1, cv2.LINE_AA)
    for v in n:
        cv2.putText(img, f"{v:g}", (int(x_of(v)) - 6, h - MARGIN + 20), FONT, 0.45, BLACK, 1)
    for v in np.linspace(0, top, 5):
        cv2.putText(img, f"{v:.2f}", (10, int(y_m(v)) + 4), FONT, 0.4, BLUE, 1)
    for v in np.linspace(0, 1, 5):
        cv2.putText(img, f"{v:.2f}", (w - MARGIN + 8, int(y_ap(v)) + 4), FONT, 0.4, GREEN, 1)
    cv2.putText(img, "lateral error p50 / p90 (m)", (MARGIN, 30), FONT, 0.5, BLUE, 1, cv2.LINE_AA)
    cv2.putText(img, "AP@1.0 m", (w - MARGIN - 80, 30), FONT, 0.5, GREEN, 1, cv2.LINE_AA)
    cv2.putText(img, "traversals fused", (w // 2 - 60, h - 20), FONT, 0.5, BLACK, 1, cv2.LINE_AA)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)
