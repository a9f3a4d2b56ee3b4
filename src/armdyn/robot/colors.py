"""The colours of generated robots: the base and one distinct hue per link."""

from __future__ import annotations

import colorsys

BASE_COLOR = (0.35, 0.35, 0.38, 1.0)
# Saturated, well separated hues (first the matplotlib tab10 family), so a test can find
# each link's colour in a screenshot.
PALETTE = (
    (0.122, 0.467, 0.706, 1.0),
    (1.000, 0.498, 0.055, 1.0),
    (0.173, 0.627, 0.173, 1.0),
    (0.839, 0.153, 0.157, 1.0),
    (0.580, 0.404, 0.741, 1.0),
    (0.090, 0.745, 0.812, 1.0),
)


def link_color(i: int) -> tuple[float, float, float, float]:
    """Return the default RGBA colour of link ``i`` (0-based), distinct for every link."""
    if i < len(PALETTE):
        return PALETTE[i]
    hue = (i * 0.618033988749895) % 1.0
    return (*colorsys.hsv_to_rgb(hue, 0.75, 0.85), 1.0)
