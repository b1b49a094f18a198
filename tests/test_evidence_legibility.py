"""Retrieved evidence is legible as the model receives it: movement key frames tiled at
least `MOVEMENT_TILE` in size with captions at least 14 px tall, boxes labelled after the
view is scaled, and every evidence image sent at its own size (not shrunk to the camera
views' limit)."""

from __future__ import annotations

from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from navprobe.drawing.marks import caption_height
from navprobe.memory.evidence_images import (
    CAPTION_BAND,
    LABEL_MIN_PX,
    LABEL_SCALE,
    LANDMARK_COLORS,
    MOVEMENT_TILE,
    SHEET_COLUMNS,
    VIEW_SIZE,
)
from navprobe.memory.index import build_index
from navprobe.memory.records import RecordStore
from navprobe.memory.retrieval import Retriever
from navprobe.reasoning.messages import MAX_IMAGE_SIZE, Message, encode_messages
from navprobe.reasoning.openai_reasoner import _round_images
from test_bev_legibility import _ink_height
from test_memory_graph import walk_episode
from test_retrieval import GridBev

GAP = 4  # white pixels between tiles


@pytest.fixture(scope="module")
def retrieved(tmp_path_factory):
    walk = walk_episode(RecordStore(tmp_path_factory.mktemp("episode")))
    index = build_index(walk.graph, walk.knowledge, walk.current)
    retriever = Retriever(walk.graph, index, GridBev(walk.graph))

    def batch(field: str):
        refs = [r for r, e in index.entries.items() if field in e.retrievable()]
        assert refs, field
        items = [{"ref": r, "fields": [field]} for r in refs]
        return retriever.retrieve({"query": "what was there?", "items": items})

    return batch


def _sent(batch) -> list[np.ndarray]:
    """The evidence images of `batch` as the OpenAI reasoner encodes them for the model
    (with the camera views' default size limit)."""
    ctx = SimpleNamespace(evidence=batch, approach_frames=[], inspected_bev=None)
    pictures = [image for _, image in _round_images(ctx)][: len(batch.images)]
    (message,) = encode_messages([Message.user("evidence", *pictures)], max_size=MAX_IMAGE_SIZE)
    images = [p for p in message.parts if not isinstance(p, str)]
    return [cv2.imdecode(np.frombuffer(p.jpeg, np.uint8), cv2.IMREAD_COLOR) for p in images]


def _tiles(sheet: np.ndarray, count: int) -> list[np.ndarray]:
    """The tiles of a movement sheet of `count` key frames, cut at the white gaps."""
    cols = min(count, SHEET_COLUMNS)
    rows = -(-count // cols)
    tw = (sheet.shape[1] - (cols - 1) * GAP) // cols
    th = (sheet.shape[0] - (rows - 1) * GAP) // rows
    return [sheet[r * (th + GAP) : r * (th + GAP) + th, c * (tw + GAP) : c * (tw + GAP) + tw]
            for r, c in (divmod(k, cols) for k in range(count))]  # fmt: skip


def test_movement_sheet_tiles_sent_to_the_model_are_large_with_legible_captions(retrieved):
    batch = retrieved("movement_rgb")
    sent = _sent(batch)
    assert len(sent) == len(batch.images) >= 1
    for im, picture in zip(batch.images, sent, strict=True):
        assert picture.shape == im.image.shape  # sent at its own size, not shrunk
        assert max(picture.shape[1], picture.shape[0]) > max(MAX_IMAGE_SIZE)
        count = len(im.records)
        tiles = _tiles(im.image, count)
        for k, tile in enumerate(tiles):
            h, w = tile.shape[:2]
            assert w >= MOVEMENT_TILE[0] and h >= MOVEMENT_TILE[1], (im.label, k, tile.shape)
            band = tile[: caption_height(LABEL_SCALE), :60]  # the caption's dark band
            assert _ink_height(band, (255, 255, 255)) >= LABEL_MIN_PX, (im.label, k)
        rows, cols = -(-count // SHEET_COLUMNS), min(count, SHEET_COLUMNS)
        assert im.image.shape[:2] == (rows * MOVEMENT_TILE[1] + (rows - 1) * GAP,
                                      cols * MOVEMENT_TILE[0] + (cols - 1) * GAP)  # fmt: skip


@pytest.mark.parametrize("field", ["landmarks", "rgb"])
def test_view_evidence_is_scaled_before_drawing_and_sent_at_its_size(retrieved, field):
    batch = retrieved(field)
    for im, picture in zip(batch.images, _sent(batch), strict=True):
        h, w = im.image.shape[:2]
        assert picture.shape == im.image.shape, im.label
        assert w <= VIEW_SIZE[0] and h - CAPTION_BAND <= VIEW_SIZE[1], im.label
        band = im.image[:CAPTION_BAND, :60]
        assert _ink_height(band, (255, 255, 255)) >= LABEL_MIN_PX, im.label


def test_landmark_box_labels_are_at_least_14_px_tall(retrieved):
    batch = retrieved("landmarks")
    im = batch.images[0]
    content = im.image[CAPTION_BAND:]
    # the label tab of the first box: black text on the landmark colour
    tab = [c for c in LANDMARK_COLORS if (np.abs(content.astype(int) - c) < 8).all(2).sum() > 200]
    assert tab, "no labelled box drawn"
    mask = (np.abs(content.astype(int) - tab[0]) < 8).all(2)
    rows = np.flatnonzero(mask.sum(1) > 40)  # the filled tab's rows
    cols = np.flatnonzero(mask[rows[0]])
    region = content[rows[0] : rows[0] + caption_height(LABEL_SCALE), cols[0] : cols[0] + 60]
    assert _ink_height(region, (0, 0, 0)) >= LABEL_MIN_PX
