"""The image reader: plain TIFFs by tifffile, everything else by OpenCV, the same pixels
and the same verdicts on bad files."""
import cv2
import numpy as np
import pytest
import tifffile

from thermocarve.errors import ReadError
from thermocarve.images import _plain_tiff, image_size, read_image


@pytest.mark.parametrize("dtype", [np.float32, np.uint16, np.int16, np.uint8])
@pytest.mark.parametrize("rows_per_strip", [None, 7])
def test_a_plain_tiff_reads_as_opencv_reads_it(tmp_path, dtype, rows_per_strip):
    rng = np.random.default_rng(3)
    pixels = (rng.normal(40, 15, (61, 83)) * (1 if dtype == np.float32 else 100)).astype(dtype)
    path = tmp_path / "frame.tiff"
    tifffile.imwrite(path, pixels, rowsperstrip=rows_per_strip)
    assert _plain_tiff(path, read=False) == (83, 61)
    image = read_image(path)
    assert image.dtype == dtype and np.array_equal(image, pixels)
    assert np.array_equal(image, cv2.imread(str(path), cv2.IMREAD_UNCHANGED)) and image_size(path) == (83, 61)


def test_other_tiffs_go_to_opencv(tmp_path):
    # colour (OpenCV's BGR order kept), several pages (the first), compressed, rotated:
    # not plain, so OpenCV reads them as it always did
    rng = np.random.default_rng(4)
    rgb = rng.integers(0, 255, (20, 30, 3), dtype=np.uint8)
    gray = rng.normal(30, 5, (20, 30)).astype(np.float32)
    cases = {
        "rgb.tif": lambda p: tifffile.imwrite(p, rgb, photometric="rgb"),
        "pages.tif": lambda p: tifffile.imwrite(p, np.stack([gray, gray + 1])),
        "deflate.tif": lambda p: tifffile.imwrite(p, gray, compression="zlib"),
        "rotated.tif": lambda p: tifffile.imwrite(p, gray, extratags=[(274, "H", 1, 6, True)]),
    }
    for name, write in cases.items():
        path = tmp_path / name
        write(path)
        assert _plain_tiff(path, read=True) is None, name
        expected = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if expected is None:  # (OpenCV 4.11 reads no float TIFF with an orientation: refused as before)
            with pytest.raises(ReadError, match=name):
                read_image(path)
        else:
            assert np.array_equal(read_image(path), expected), name
    assert np.array_equal(read_image(tmp_path / "rgb.tif")[..., ::-1], rgb)
    assert read_image(tmp_path / "pages.tif").shape == (20, 30)


def test_a_cut_or_false_tiff_is_refused_as_before(tmp_path):
    path = tmp_path / "cut.tiff"
    tifffile.imwrite(path, np.ones((64, 80), np.float32))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    assert _plain_tiff(path, read=True) is None
    with pytest.raises(ReadError, match="cut.tiff"):
        read_image(path)
    fake = tmp_path / "fake.tif"
    fake.write_bytes(b"II*\x00 not really a tiff")
    with pytest.raises(ReadError, match="fake.tif"):
        read_image(fake)
    assert image_size(fake) is None
