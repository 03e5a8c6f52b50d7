"""envs.video: the demo's MP4 is H.264 in yuv420p (what browsers decode), frames kept."""

import numpy as np
import pytest

from envs.video import Mp4Writer, side_by_side


def frames(n: int, h: int, w: int) -> list[np.ndarray]:
    """A red bar growing left to right on black: (h, w, 3) uint8 RGB each."""
    out = []
    for i in range(n):
        f = np.zeros((h, w, 3), np.uint8)
        f[:, : (w * i) // n] = (200, 30, 30)
        out.append(f)
    return out


def read_back(path) -> tuple[dict, list[np.ndarray]]:
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    return meta, [np.frombuffer(b, np.uint8).reshape(h, w, 3) for b in reader]


def test_the_mp4_is_h264_yuv420p_with_the_index_first(tmp_path):
    path = tmp_path / "demo.mp4"
    with Mp4Writer(path, fps=25.0) as writer:
        for f in frames(10, 48, 64):
            writer.write(f)
    assert writer.frames == 10
    data = path.read_bytes()
    assert b"avc1" in data  # the sample entry of an H.264 track (ISO 14496-15)
    assert b"mp4v" not in data
    assert data.find(b"moov") < data.find(b"mdat")  # +faststart: playable while loading
    meta, back = read_back(path)
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p")
    assert meta["fps"] == pytest.approx(25.0)
    assert len(back) == 10


def test_odd_sides_are_padded_not_rescaled(tmp_path):
    path = tmp_path / "odd.mp4"
    written = frames(6, 47, 61)
    with Mp4Writer(path, fps=10.0) as writer:
        for f in written:
            writer.write(f)
    meta, back = read_back(path)
    assert meta["size"] == (62, 48)
    for a, b in zip(written, back, strict=True):
        # Lossy, but the picture sits where it was: the bar's edge is within a pixel or two.
        err = np.abs(a.astype(int) - b[:47, :61].astype(int)).mean()
        assert err < 6.0
        assert np.abs(b[:, 61].astype(int)).mean() < 40  # the padded column is black


def test_a_frame_of_another_size_or_type_is_refused(tmp_path):
    writer = Mp4Writer(tmp_path / "x.mp4", fps=10.0)
    writer.write(np.zeros((32, 32, 3), np.uint8))
    with pytest.raises(ValueError, match="frame of size"):
        writer.write(np.zeros((16, 32, 3), np.uint8))
    with pytest.raises(ValueError, match="uint8 RGB"):
        writer.write(np.zeros((32, 32, 3), float))
    writer.close()


def test_side_by_side_matches_heights():
    left = np.zeros((60, 80, 3), np.uint8)
    right = np.zeros((120, 100, 3), np.uint8)
    assert side_by_side(left, right).shape == (120, 160 + 100, 3)
