"""A tiny numpy rasteriser of filled circles, for ``render()`` of the particle envs.

No display, window or pygame is needed (rendering also works on headless training machines).
"""

from __future__ import annotations

import numpy as np

OUTLINE_PX = 1.5  # width of the dark outline drawn around every circle


def rasterise_circles(
    centres: np.ndarray,
    radii: np.ndarray,
    colors: np.ndarray,
    size: int = 400,
    min_extent: float = 1.0,
) -> np.ndarray:
    """Draw circles (world units) on a white square image ``[size, size, 3]`` uint8.

    The view is centred on the origin and spans ``±extent`` with
    ``extent = 1.1 * max(min_extent, max |centre|)``, so everything stays in frame (like mpe2's
    camera, which also zooms out to the farthest entity). Circles are drawn in order, later ones
    on top; image rows go top to bottom, so world ``y`` points up.
    """
    if len(centres) != len(radii) or len(centres) != len(colors):
        raise ValueError("rasterise_circles: need one radius and one colour per centre")
    extent = 1.1 * max(min_extent, float(np.abs(centres).max(initial=0.0)))
    px_per_unit = size / (2.0 * extent)
    pixel_centres = (np.arange(size) + 0.5) / px_per_unit - extent  # world coordinate of pixels
    x = pixel_centres[None, :]
    y = -pixel_centres[:, None]
    image = np.full((size, size, 3), 255, dtype=np.uint8)
    outline = OUTLINE_PX / px_per_unit
    for (cx, cy), radius, color in zip(centres, radii, colors, strict=True):
        dist = np.sqrt((x - cx) ** 2 + (y - cy) ** 2)
        image[dist <= radius + outline] = 0
        image[dist <= radius] = np.clip(np.asarray(color) * 255.0, 0, 255).astype(np.uint8)
    return image
