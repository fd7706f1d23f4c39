"""Hostile images read by compare (photographs, renders, masks): size claims refused from the
header before decoding, PNG and JPEG files cut inside or before their end marker, special files."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import OpenImageIO as oiio
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from usd_brdf.compare import CompareError
from usd_brdf.compare.images import read_pixels
from usd_brdf.imageio import MAX_PIXELS, write_image
from tests.hostile.util import SPECIAL, check_refused, refuse, special_file

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def big_png(path, width: int = 16000, height: int = 16000) -> None:
    """A valid 1-bit greyscale PNG of ``width`` x ``height``, all black: a few tens of KB on disk."""
    row = b"\x00" + bytes((width + 7) // 8)
    z = zlib.compressobj(9)
    idat = b"".join(z.compress(row) for _ in range(height)) + z.flush()
    ihdr = struct.pack(">IIBBBBB", width, height, 1, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", idat) + _chunk(b"IEND", b""))


@pytest.fixture(scope="module")
def images(tmp_path_factory):
    folder = tmp_path_factory.mktemp("images")
    pixels = np.random.default_rng(2).random((48, 64, 3)).astype(np.float32)
    for name, fmt in (("small.png", oiio.UINT8), ("small.jpg", oiio.UINT8), ("small.exr", oiio.FLOAT)):
        write_image(folder / name, pixels, fmt)
    big_png(folder / "big.png")
    return folder


def test_a_small_png_declaring_16000x16000_is_refused_before_decoding(images):
    assert (images / "big.png").stat().st_size < 300_000 and 16000 * 16000 > MAX_PIXELS
    refuse(lambda: read_pixels(images / "big.png", "photograph"), "big.png", "photograph", "16000x16000",
           error=CompareError)


def test_the_pixel_limit_can_be_raised_and_lowered(images):
    refuse(lambda: read_pixels(images / "small.png", "mask", max_pixels=100), "small.png", "mask", "64x48",
           error=CompareError)
    assert read_pixels(images / "small.png", "mask", max_pixels=64 * 48)[0].shape == (48, 64, 3)


@pytest.mark.parametrize("cut", range(1, 13))
def test_a_png_cut_inside_its_end_marker_is_refused(images, tmp_path, cut):
    data = (images / "small.png").read_bytes()
    path = tmp_path / "cut.png"
    path.write_bytes(data[:-cut])
    refuse(lambda: read_pixels(path, "photograph"), "cut.png", "photograph", "truncated", error=CompareError)


@FAST
@given(fraction=st.floats(0.0, 0.999))
def test_a_png_or_jpeg_cut_anywhere_is_refused(images, tmp_path, fraction):
    for name in ("small.png", "small.jpg"):
        data = (images / name).read_bytes()
        path = tmp_path / f"cut-{name}"
        path.write_bytes(data[: int(len(data) * fraction)])
        refuse(lambda: read_pixels(path, "photograph"), path.name, "photograph", error=CompareError)


@FAST
@given(byte=st.integers(0, 10_000), bit=st.integers(0, 7))
def test_a_bit_flipped_image_is_read_finite_or_refused(images, tmp_path, byte, bit):
    data = bytearray((images / "small.exr").read_bytes())
    data[byte % len(data)] ^= 1 << bit
    path = tmp_path / "flip.exr"
    path.write_bytes(bytes(data))
    try:
        pixels, _ = read_pixels(path, "CG render")
    except CompareError as e:
        assert "\n" not in str(e) and "flip.exr" in str(e)
    else:
        assert np.all(np.isfinite(pixels))


@pytest.mark.parametrize("kind", SPECIAL)
def test_images_only_from_regular_files(tmp_path, kind):
    path = special_file(tmp_path, kind, ".png")
    refuse(lambda: read_pixels(path, "mask"), "special.png", "mask", kind, error=CompareError)


def test_cli_compare_refuses_hostile_images(images, tmp_path):
    out = tmp_path / "report"
    check_refused(tmp_path, ["compare", "--cg", images / "small.exr", "--photo", images / "big.png", "--out", out],
                  "big.png", "photograph", "16000x16000")
    data = (images / "small.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[:-4])
    check_refused(tmp_path, ["compare", "--cg", images / "small.exr", "--photo", tmp_path / "cut.png", "--out", out],
                  "cut.png", "truncated")
    bad = tmp_path / "t.toml"
    bad.write_text("[thresholds]\nflip_mean = { warn = nan, fail = 0.1 }\n")
    check_refused(tmp_path, ["compare", "--cg", images / "small.exr", "--photo", images / "small.exr",
                             "--thresholds", bad, "--out", out], "t.toml", "flip_mean")
    assert not out.exists()


def test_a_small_png_within_the_pixel_limit_that_decodes_to_400_mib_is_refused(tmp_path, images):
    """5792 x 5792 is inside MAX_PIXELS, but 45 KB of black decoding to 384 MiB of float RGB is a bomb:
    refused from the header (before decoding, well under the memory budget), and readable once the
    limit is raised."""
    side = int(MAX_PIXELS ** 0.5)
    big_png(tmp_path / "bomb.png", side, side)
    assert (tmp_path / "bomb.png").stat().st_size < 100_000
    out = tmp_path / "report"
    line = check_refused(tmp_path, ["compare", "--cg", images / "small.exr", "--photo", tmp_path / "bomb.png",
                                    "--out", out], "bomb.png", "photograph", "decompression bomb")
    assert "--max-pixels" in line and not out.exists()
    small = tmp_path / "flat.png"       # a flat matte under the free size is read whatever its compression
    big_png(small, 2048, 2048)
    assert read_pixels(small, "mask")[0].shape == (2048, 2048, 3)


def test_a_photograph_sized_image_that_compresses_like_a_photograph_is_read(tmp_path):
    """12 M pixels (a 4K x 3K plate, 144 MiB decoded) of noise: not a bomb."""
    rng = np.random.default_rng(5)
    noise = rng.random((3000, 4000, 3), np.float32)
    write_image(tmp_path / "plate.jpg", noise, oiio.UINT8)
    assert read_pixels(tmp_path / "plate.jpg", "photograph")[0].shape == (3000, 4000, 3)


def test_raising_the_pixel_limit_lifts_the_inflation_check(tmp_path):
    big_png(tmp_path / "flat.png", 4096, 4096)          # 192 MiB decoded from a few KB
    refuse(lambda: read_pixels(tmp_path / "flat.png", "mask"), "flat.png", "mask", "decompression bomb",
           error=CompareError)
    assert read_pixels(tmp_path / "flat.png", "mask", max_pixels=MAX_PIXELS + 1)[0].shape == (4096, 4096, 3)
