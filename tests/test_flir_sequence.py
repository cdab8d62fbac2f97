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


def _as_csq(seq_bytes):
    """A .csq from a .seq by FLIR's FFF layout: each frame's FFF record rebuilt
    (a 64-byte header, its directory of 32-byte entries: type, offset at 0x0C, length at
    0x10; then the records) with the raw image (a 32-byte raw header, then the image)
    JPEG-LS compressed, as FLIR's .csq stores it."""
    import struct

    import imagecodecs

    from thermocarve.readers.flir_sequence import MAGIC, _frame_end

    out, start = b"", 0
    while start != -1 and start < len(seq_bytes):
        end = _frame_end(seq_bytes, start, "seq")
        frame = seq_bytes[start:end]
        e = ">" if 100 <= struct.unpack_from(">i", frame, 0x14)[0] < 1000 else "<"
        dir_offset, dir_count = struct.unpack_from(e + "ii", frame, 0x18)
        entries = [bytearray(frame[dir_offset + 32 * i: dir_offset + 32 * (i + 1)]) for i in range(dir_count)]
        records = []
        for entry in entries:
            rtype = struct.unpack_from(e + "H", entry, 0)[0]
            off, length = struct.unpack_from(e + "ii", entry, 0x0C)
            data = frame[off: off + length] if length > 0 else b""
            if rtype == 0x01:  # the raw image: 16-bit samples in the .seq, JPEG-LS in the .csq
                re_ = ">" if struct.unpack_from(">H", data, 0)[0] == 2 else "<"
                w, h = struct.unpack_from(re_ + "HH", data, 2)
                raw = np.frombuffer(data[0x20: 0x20 + 2 * w * h], dtype=re_ + "u2").reshape(h, w).astype(np.uint16)
                data = data[:0x20] + bytes(imagecodecs.jpegls_encode(raw))
            records.append(data)
        header = bytearray(frame[:64])
        struct.pack_into(e + "ii", header, 0x18, 64, dir_count)
        body, offset = b"", 64 + 32 * dir_count
        for entry, data in zip(entries, records):
            if len(data):
                struct.pack_into(e + "ii", entry, 0x0C, offset, len(data))
                offset += len(data)
                body += data
        out += bytes(header) + b"".join(bytes(x) for x in entries) + body
        start = seq_bytes.find(MAGIC, end)
    return out


def test_a_csq_of_jpeg_ls_frames_reads_as_its_seq(tmp_path):
    seq_path = shared_data(*SEQ, "SampleSEQ.seq")
    csq = tmp_path / "SampleCSQ.csq"
    csq.write_bytes(_as_csq(seq_path.read_bytes()))
    assert kind_of(csq) == "sequence"
    a, b = read(seq_path), read(csq)
    # JPEG-LS is lossless: the same raw counts, the same temperatures and times
    assert np.array_equal(a.temperatures, b.temperatures)
    assert np.array_equal(a.times, b.times)
    assert csq.stat().st_size < 0.8 * seq_path.stat().st_size  # and it was compressed
