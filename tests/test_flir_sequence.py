"""FLIR .seq sequences: the real SC660 file of Thermimage against its published values."""
import numpy as np
import pytest

from thermocarve.readers import kind_of, read
from thermocarve.readers.errors import ReadError
from thermocarve.readers.flir_sequence import read_seq

from .conftest import shared_data

SEQ = ("thermal", "thermimage_seq")


def test_the_real_sequence_gives_its_published_temperatures():
    seq = read(shared_data(*SEQ, "SampleSEQ.seq"))
    assert kind_of(shared_data(*SEQ, "SampleSEQ.seq")) == "sequence"
    assert seq.temperatures.shape == (2, 480, 640)
    # the Thermimage README: frame 1's first six pixels
    assert np.allclose(seq.temperatures[0].ravel()[:6], [22.46279, 22.24723, 22.10131, 22.22390, 22.22390, 22.41040], atol=1e-4)
    # Thermimage's float32 export of both frames (its own raw-to-temperature conversion)
    ref = np.fromfile(shared_data(*SEQ, "SampleSEQ_W640_H480_F2_I3.97.raw"), dtype="<f4").reshape(2, 480, 640)
    assert np.abs(seq.temperatures - ref).max() < 1e-3
    # the frame interval in the file's name (3.97 s), from each frame's own capture time
    assert seq.times[0] == 0.0 and seq.times[1] == pytest.approx(3.97, abs=0.01)
    assert seq.metadata[0]["camera_model"] == "FLIR SC660"


def test_a_cut_short_sequence_keeps_its_complete_frames(tmp_path):
    data = shared_data(*SEQ, "SampleSEQ.seq").read_bytes()
    cut = tmp_path / "cut.seq"
    cut.write_bytes(data[: int(len(data) * 0.75)])  # the second frame cut in its middle
    with pytest.warns(UserWarning, match="frame 2 is incomplete"):
        seq = read_seq(cut)
    assert seq.temperatures.shape == (1, 480, 640)
    (tmp_path / "junk.seq").write_bytes(b"not a sequence" * 100)
    with pytest.raises(ReadError, match="not a FLIR sequence"):
        read_seq(tmp_path / "junk.seq")
    (tmp_path / "head.seq").write_bytes(data[:200])
    with pytest.raises(ReadError, match="junk|out of bounds|cut-short|truncated"):
        read_seq(tmp_path / "head.seq")


def test_a_sequence_replays_frame_by_frame_with_its_capture_times():
    from thermocarve.acquisition.cameras import ReplayCamera
    from thermocarve.errors import DeviceError

    camera = ReplayCamera(shared_data(*SEQ, "SampleSEQ.seq")).open()
    first, second = camera.grab(), camera.grab()
    assert first.time_utc == "2012-06-13T14:52:08.699000-05:00"
    assert np.allclose(first.temperature.ravel()[:2], [22.46279, 22.24723], atol=1e-4)
    assert second.temperature.shape == (480, 640)
    with pytest.raises(DeviceError, match="no frame left"):
        camera.grab()
