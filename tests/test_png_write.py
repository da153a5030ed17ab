"""write_png: both deflate levels give PNGs that read back pixel for pixel."""
import numpy as np
from PIL import Image

from shadelab.io.images import write_png


def test_write_png_round_trips_at_both_levels(tmp_path):
    rng = np.random.default_rng(3)
    for shape in [(1, 1, 3), (1, 7, 3), (5, 1, 3), (33, 17, 3), (64, 64, 3)]:
        img = rng.integers(0, 256, shape, dtype=np.uint8)
        img[: shape[0] // 2] = img[: shape[0] // 2] // 16 * 16      # some runs and smooth parts too
        for fast in (False, True):
            p = tmp_path / f"w{fast}.png"
            write_png(str(p), img, fast=fast)
            with Image.open(p) as im:
                im.verify()                                    # chunk CRCs and structure
            with Image.open(p) as im:
                assert im.mode == "RGB" and im.size == (shape[1], shape[0])
                np.testing.assert_array_equal(np.asarray(im), img)
