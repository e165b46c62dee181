"""Synthetic test images: a photograph-like sheet of dark discs with known centres."""

import cv2
import numpy as np

SUPERSAMPLE = 8


def _to_fine(x: float) -> int:
    """Image coordinate (pixel centres at integers) to a fixed-point fine coordinate."""
    return round((SUPERSAMPLE * x + (SUPERSAMPLE - 1) / 2) * 16)


def photo_like_discs(seed: int = 0, width: int = 640, height: int = 480):
    """A 6 x 6 grid of dark discs as a camera would see a printed sheet.

    Sensor noise, blur, a light gradient, a bright glare mark inside some discs, a dark
    bar and a dark triangle (not discs) and a few dark specks (too small).

    Returns
    -------
    image : ndarray (H, W) uint8
    centres : ndarray (36, 2), the true disc centres (u, v) in pixels
    """
    rng = np.random.default_rng(seed)
    s = SUPERSAMPLE
    fine = np.full((height * s, width * s), 205, np.uint8)
    centres = []
    for row in range(6):
        for col in range(6):
            u = 70 + 90 * col + rng.uniform(-0.5, 0.5)
            v = 45 + 68 * row + rng.uniform(-0.5, 0.5)
            radius = rng.uniform(9.0, 12.0)
            cv2.circle(fine, (_to_fine(u), _to_fine(v)), round(radius * s * 16), 35,
                       cv2.FILLED, cv2.LINE_AA, shift=4)
            if (row + col) % 3 == 0:
                du, dv = rng.uniform(-3.0, 3.0, 2)
                cv2.circle(fine, (_to_fine(u + du), _to_fine(v + dv)), round(2.0 * s * 16),
                           240, cv2.FILLED, cv2.LINE_AA, shift=4)
            centres.append((u, v))
    cv2.rectangle(fine, (20 * s, 455 * s), (140 * s, 463 * s), 30, cv2.FILLED)
    triangle = np.array([[600, 440], [630, 470], [580, 470]]) * s
    cv2.fillPoly(fine, [triangle], 30)
    for x, y in ((300, 462), (420, 15), (15, 240)):
        cv2.circle(fine, (x * s, y * s), 2 * s, 20, cv2.FILLED)
    image = cv2.resize(fine, (width, height), interpolation=cv2.INTER_AREA).astype(np.float64)
    image = cv2.GaussianBlur(image, (0, 0), 1.0)
    x = np.linspace(0.0, 1.0, width)[np.newaxis, :]
    y = np.linspace(0.0, 1.0, height)[:, np.newaxis]
    image *= (0.55 + 0.45 * x) * (0.85 + 0.15 * y)
    image += rng.normal(0.0, 2.5, image.shape)
    return np.clip(np.round(image), 0, 255).astype(np.uint8), np.array(centres)


def disc_image(centre, radius: float, *, width=640, height=480, background=250,
               disc=5, cover=None):
    """A rendered-looking image of one black disc; ``cover`` = (x0, y0, x1, y1) white box."""
    image = np.full((height, width, 4), background, np.uint8)
    image[:, :, 3] = 255
    cv2.circle(image, (round(centre[0] * 16), round(centre[1] * 16)), round(radius * 16),
               (disc, disc, disc, 255), cv2.FILLED, cv2.LINE_8, shift=4)
    if cover is not None:
        x0, y0, x1, y1 = cover
        image[y0:y1, x0:x1, :3] = background
    return image
