"""Turn camera frames into pictures: depth and id colourisation, view labels, a depth
colour bar, tiled sheets."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont


def depth_to_rgb(depth: np.ndarray, max_depth: float = 5.0) -> np.ndarray:
    """Metric depth (H, W) to an RGB image: near is bright yellow, far is dark blue."""
    t = np.clip(depth / max_depth, 0.0, 1.0)
    r = (1.0 - t) ** 0.8
    g = (1.0 - t) ** 1.6 * 0.9
    b = 0.35 + 0.4 * t
    return (np.stack([r, g, b], axis=-1) * 255).astype(np.uint8)


def labelled(image: np.ndarray, text: str) -> np.ndarray:
    """A copy of `image` with `text` in white on a dark band at its top-left corner, in a
    font 1/18 of the image's height."""
    pic = Image.fromarray(image)
    draw = ImageDraw.Draw(pic)
    font = _font(max(12, image.shape[0] // 18))
    x0, y0, x1, y1 = draw.textbbox((0, 0), text, font=font)
    pad = font.size // 3
    draw.rectangle([0, 0, x1 - x0 + 2 * pad, y1 - y0 + 2 * pad], fill=(20, 20, 20))
    draw.text((pad - x0, pad - y0), text, fill="white", font=font)
    return np.asarray(pic)


def depth_colour_bar(width: int, min_depth: float, max_depth: float) -> np.ndarray:
    """A horizontal bar `width` pixels wide: the colours of `depth_to_rgb` from 0 to
    `max_depth` metres, ticked every metre, with its range (depth is clipped to
    [min_depth, max_depth])."""
    size = max(12, width // 60)
    strip = depth_to_rgb(np.linspace(0.0, max_depth, width)[None, :].repeat(size * 2, 0),
                         max_depth)  # fmt: skip
    bar = Image.new("RGB", (width, size * 6), "white")
    bar.paste(Image.fromarray(strip), (0, 0))
    draw, font = ImageDraw.Draw(bar), _font(size)
    for metre in range(int(max_depth) + 1):
        x = min(round(metre / max_depth * (width - 1)), width - 1)
        draw.line([(x, size * 2), (x, size * 2 + size // 2)], fill="black", width=2)
        anchor = "la" if metre == 0 else "ra" if x >= width - 1 else "ma"
        draw.text((x, size * 2 + size // 2), f"{metre} m", fill="black", font=font, anchor=anchor)
    note = f"metric depth, clipped to {min_depth:g}-{max_depth:g} m: near is yellow, far is blue"
    draw.text((width // 2, size * 5), note, fill="black", font=font, anchor="mm")
    return np.asarray(bar)


def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


def ids_to_rgb(ids: np.ndarray) -> np.ndarray:
    """Integer ids (H, W) to distinct pseudo-random colours; id 0 is black."""
    v = ids.astype(np.uint64)
    h = (v * np.uint64(2654435761)) & np.uint64(0xFFFFFF)
    rgb = np.stack([(h >> np.uint64(16)) & np.uint64(255), (h >> np.uint64(8)) & np.uint64(255),
                    h & np.uint64(255)], axis=-1).astype(np.uint8)  # fmt: skip
    rgb = (rgb // 2 + 100).astype(np.uint8)
    rgb[ids == 0] = 0
    return rgb


def tile(images: Sequence[np.ndarray], cols: int, gap: int = 4) -> np.ndarray:
    """Images of one size laid out on a grid with `cols` columns and white gaps."""
    if not images:
        raise ValueError("tile needs at least one image")
    h, w = images[0].shape[:2]
    rows = -(-len(images) // cols)
    sheet = np.full((rows * h + (rows - 1) * gap, cols * w + (cols - 1) * gap, 3), 255, np.uint8)
    for k, im in enumerate(images):
        r, c = divmod(k, cols)
        im3 = im if im.ndim == 3 else np.repeat(im[..., None], 3, axis=-1)
        sheet[r * (h + gap) : r * (h + gap) + h, c * (w + gap) : c * (w + gap) + w] = im3
    return sheet


def save_png(array: np.ndarray, path) -> None:
    Image.fromarray(array).save(path)
