"""EXR output: channels, compression, chromaticities, provenance, bit-exact round trips."""
from __future__ import annotations

import numpy as np
import pytest

from localshade.io.exr import REC709_D65, read_exr, write_exr
from localshade.io.frame import Frame


def sample_frame(h=7, w=5):
    rng = np.random.default_rng(1)
    f = Frame({})
    f.set_layer("", rng.random((h, w, 4), dtype=np.float32) * 10, ("R", "G", "B", "A"))
    for layer in ("ambient", "diffuse", "specular", "albedo"):
        f.set_layer(layer, rng.random((h, w, 3), dtype=np.float32), ("R", "G", "B"))
    f.set_layer("N", rng.standard_normal((h, w, 3)).astype(np.float32), ("X", "Y", "Z"))
    f.set_layer("depth", rng.random((h, w), dtype=np.float32), ("Z",))
    f.attributes.update({"spp": 4, "seed": 7, "scene": "x.xml", "settings": '{"model": "physical"}'})
    return f


@pytest.mark.parametrize("compression", ["zip", "piz", "zips", "rle", "none"])
def test_round_trip_bit_exact(tmp_path, compression):
    f = sample_frame()
    out = tmp_path / "a.exr"
    write_exr(out, f, compression=compression)
    g = read_exr(out)
    assert list(g.channels)[:4] == ["R", "G", "B", "A"]
    assert set(g.channels) == set(f.channels)
    for k, v in f.channels.items():
        assert g.channels[k].dtype == np.float32
        assert np.array_equal(g.channels[k].view(np.uint32), v.view(np.uint32)), k
    assert g.attributes["spp"] == 4 and g.attributes["scene"] == "x.xml"


def test_header_chromaticities_and_compression(tmp_path):
    import OpenEXR
    out = tmp_path / "a.exr"
    write_exr(out, sample_frame())
    with OpenEXR.File(str(out)) as fh:
        h = dict(fh.header())
    assert h["compression"] == OpenEXR.ZIP_COMPRESSION
    np.testing.assert_allclose(h["chromaticities"], REC709_D65, atol=1e-6)
    assert h["localshade:seed"] == 7


def test_mitsuba_bitmap_reads_the_file(tmp_path, mi):
    f = sample_frame()
    out = tmp_path / "a.exr"
    write_exr(out, f)
    bmp = mi.Bitmap(str(out))
    st = bmp.struct_()
    names = [st[i].name for i in range(len(st))]
    assert set(names) == set(f.channels)
    arr = np.array(bmp)
    i = names.index("diffuse.G")
    assert np.array_equal(arr[..., i], f.channels["diffuse.G"])


def test_transposed_input_written_correctly(tmp_path):
    data = np.arange(12, dtype=np.float32).reshape(3, 4)
    f = Frame({"R": data.T, "G": data.T, "B": data.T})  # a non-contiguous view
    write_exr(tmp_path / "t.exr", f)
    g = read_exr(tmp_path / "t.exr")
    assert np.array_equal(g.channels["R"], data.T)


def test_lossy_compression_only_on_request(tmp_path):
    from localshade.errors import InputError
    with pytest.raises(InputError, match="unknown EXR compression"):
        write_exr(tmp_path / "x.exr", sample_frame(), compression="jpeg")
    assert not (tmp_path / "x.exr").exists()


@pytest.mark.parametrize("damage", ["truncate", "garble", "empty", "text"])
def test_corrupt_files_raise_input_error(tmp_path, damage):
    from localshade.errors import InputError
    good = tmp_path / "good.exr"
    write_exr(good, sample_frame(32, 32))
    data = good.read_bytes()
    bad = tmp_path / "bad.exr"
    if damage == "truncate":
        bad.write_bytes(data[: len(data) // 2])
    elif damage == "garble":
        b = bytearray(data)
        for i in range(300, len(b), 7):
            b[i] ^= 0xA5
        bad.write_bytes(bytes(b))
    elif damage == "empty":
        bad.write_bytes(b"")
    else:
        bad.write_text("not an exr")
    try:
        read_exr(bad)
    except InputError as e:
        assert str(bad) in str(e)
    else:  # garbling pixel data may still decode; it must then be a well-formed frame
        assert damage == "garble"


def test_no_partial_file_when_writing_fails(tmp_path, monkeypatch):
    import OpenEXR
    out = tmp_path / "o.exr"

    class Boom(Exception):
        pass

    orig = OpenEXR.File

    def failing(*a, **k):
        if len(a) == 2:
            raise Boom("disk full")
        return orig(*a, **k)
    monkeypatch.setattr(OpenEXR, "File", failing)
    with pytest.raises(Boom):
        write_exr(out, sample_frame())
    assert list(tmp_path.iterdir()) == []
