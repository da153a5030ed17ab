"""The command's PNG encoder (io.images.encode_png): PNGs that Pillow reads back pixel for pixel."""
import numpy as np
import pytest
from PIL import Image

from shadelab.io.images import encode_png, write_png


def test_encode_png_round_trips(tmp_path):
    rng = np.random.default_rng(3)
    for shape in [(1, 1, 3), (1, 7, 3), (5, 1, 3), (33, 17, 3), (64, 64, 3)]:
        img = rng.integers(0, 256, shape, dtype=np.uint8)
        img[: shape[0] // 2] = img[: shape[0] // 2] // 16 * 16      # some runs and smooth parts too
        data = encode_png(img)
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        p = tmp_path / "x.png"
        p.write_bytes(data)
        with Image.open(p) as im:
            im.verify()                                    # chunk CRCs and structure
        with Image.open(p) as im:
            assert im.mode == "RGB" and im.size == (shape[1], shape[0])
            np.testing.assert_array_equal(np.asarray(im), img)
    for fast in (False, True):
        write_png(str(tmp_path / f"w{fast}.png"), img, fast=fast)
        np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / f"w{fast}.png")), img)
    with pytest.raises(ValueError):
        encode_png(np.zeros((0, 4, 3), np.uint8))


def test_encode_png_splits_the_data_into_idat_chunks(tmp_path, monkeypatch):
    from shadelab.io import images
    monkeypatch.setattr(images, "_IDAT_BYTES", 1000)
    img = np.random.default_rng(5).integers(0, 256, (40, 50, 3), dtype=np.uint8)
    data = encode_png(img)
    assert data.count(b"IDAT") > 5
    (tmp_path / "m.png").write_bytes(data)
    with Image.open(tmp_path / "m.png") as im:
        np.testing.assert_array_equal(np.asarray(im), img)
