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


@pytest.mark.parametrize("threads", [0, 1, 4])
def test_threaded_writing_gives_the_same_bytes(tmp_path, threads, monkeypatch):
    """OpenEXR's thread pool compresses chunks in parallel; the file must not change."""
    import OpenEXR
    import localshade.io.exr as exr
    f = sample_frame(h=64, w=48)
    write_exr(tmp_path / "ref.exr", f)
    before = OpenEXR.global_thread_count()
    monkeypatch.setenv("LOCALSHADE_EXR_THREADS", str(threads))
    monkeypatch.setattr(exr, "_threads_set", False)
    try:
        write_exr(tmp_path / "t.exr", f)
        assert OpenEXR.global_thread_count() == threads
    finally:
        OpenEXR.set_global_thread_count(before)
    assert (tmp_path / "t.exr").read_bytes() == (tmp_path / "ref.exr").read_bytes()


def _zeros(w=4, h=4):
    return np.zeros((h, w), np.float32)


def test_inputs_that_are_not_one_radiance_image(tmp_path):
    """Multipart, mipmapped, UINT and non-file inputs: one InputError each, naming the problem."""
    import OpenEXR
    from localshade.errors import InputError
    hdr = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    z = _zeros()
    with OpenEXR.File([OpenEXR.Part(dict(hdr), {"R": z, "G": z, "B": z}, name=n) for n in ("left", "right")]) as f:
        f.write(str(tmp_path / "multi.exr"))
    with OpenEXR.File(hdr, {"R": np.zeros((4, 4), np.uint32), "G": z, "B": z}) as f:
        f.write(str(tmp_path / "uint.exr"))
    t = OpenEXR.TileDescription()
    t.xSize, t.ySize, t.mode = 2, 2, OpenEXR.MIPMAP_LEVELS
    with OpenEXR.File({**hdr, "type": OpenEXR.tiledimage, "tiles": t}, {"R": z, "G": z, "B": z}) as f:
        f.write(str(tmp_path / "mip.exr"))
    (tmp_path / "dir.exr").mkdir()
    expect = {"multi.exr": "multipart EXR (2 parts: 'left', 'right')", "uint.exr": "channel R holds UINT data",
              "mip.exr": "mipmap levels", "dir.exr": "is a folder", "none.exr": "no such EXR file"}
    for name, text in expect.items():
        with pytest.raises(InputError) as e:
            read_exr(tmp_path / name)
        print(e.value)
        assert text in str(e.value) and name in str(e.value)


def test_single_level_tiled_and_non_utf8_names_are_read(tmp_path):
    import OpenEXR
    import os
    t = OpenEXR.TileDescription()
    t.xSize, t.ySize, t.mode = 2, 2, OpenEXR.ONE_LEVEL
    ramp = np.arange(16, dtype=np.float32).reshape(4, 4)
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.tiledimage, "tiles": t},
                      {"R": ramp, "G": ramp, "B": ramp}) as f:
        f.write(str(tmp_path / "tiled.exr"))
    assert np.array_equal(read_exr(tmp_path / "tiled.exr").channels["G"], ramp)
    odd = tmp_path / os.fsdecode(b"n\xe9.exr")
    write_exr(odd, sample_frame())
    assert read_exr(odd).size == (5, 7)
