"""Fault injection: a table of attacks on the command line, each run in its own process.

Every row asserts the exit status, the one-line message (``localshade: <where>: <problem>``), that
no traceback is printed, and the state of every file in the working folder afterwards: what was
there is unchanged (a symlink still a symlink, a FIFO still a FIFO, an old output byte for byte),
and nothing else appeared but the expected outputs.  Checks that must happen *before* rendering
run against a scene that would take minutes to render, under a short timeout.

Slow rows (Ctrl-C and kill -9 during renders, concurrent writers) are marked ``slow``.
"""
from __future__ import annotations

import hashlib
import os
import re
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import interrupt_cli

SCENE = """<scene version="3.0.0">
  <sensor type="perspective">
    <float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="{spp}"/></sampler>
    <film type="hdrfilm"><integer name="width" value="{w}"/><integer name="height" value="{h}"/></film>
  </sensor>
  {shape}
  <emitter type="point" id="bulb"><point name="position" x="2" y="2" z="4"/><rgb name="intensity" value="20"/></emitter>
</scene>
"""
BALL = '<shape type="sphere" id="ball"><bsdf type="diffuse" id="mat"/></shape>'
BUMP = ('<shape type="sphere" id="ball"><bsdf type="bumpmap" id="bumpy"><texture type="checkerboard" '
        'name="arbitrary"/><bsdf type="diffuse" id="inner"/></bsdf></shape>')


def scene(path: Path, *, spp=2, w=16, h=12, shape=BALL) -> Path:
    path.write_text(SCENE.format(spp=spp, w=w, h=h, shape=shape))
    return path


def cli(args, cwd, timeout=120, env=None):
    """Run ``python -m localshade ARGS`` in ``cwd``; return (exit status, stdout, stderr)."""
    r = subprocess.run([sys.executable, "-m", "localshade", *[os.fsdecode(a) if isinstance(a, bytes) else str(a)
                                                              for a in args]],
                       cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env,
                       errors="backslashreplace")
    return r.returncode, r.stdout, r.stderr


def state(root: Path) -> dict:
    """Every entry under ``root``: kind, and the symlink target or the content hash."""
    out = {}
    for p in sorted(root.rglob("*")):
        st = p.lstat()
        key = os.fsdecode(p.relative_to(root))
        if stat.S_ISLNK(st.st_mode):
            out[key] = ("link", os.readlink(p))
        elif stat.S_ISREG(st.st_mode):
            out[key] = ("file", hashlib.sha256(p.read_bytes()).hexdigest())
        elif stat.S_ISDIR(st.st_mode):
            out[key] = ("dir",)
        elif stat.S_ISFIFO(st.st_mode):
            out[key] = ("fifo",)
        else:
            out[key] = ("other",)
    return out


def one_line(err: str, pattern: str):
    text = err.strip()
    assert "Traceback" not in text, text
    assert len(text.splitlines()) == 1, text
    assert text.startswith("localshade: "), text
    assert re.search(pattern, text), f"{pattern!r} not in {text!r}"


def exr_ok(path: Path) -> bool:
    from localshade.io.exr import read_exr
    return read_exr(path).size[0] > 0


@pytest.fixture
def work(tmp_path):
    scene(tmp_path / "s.xml")
    scene(tmp_path / "slow.xml", spp=65536, w=512, h=512)   # minutes to render: checks must come first
    return tmp_path


# ---- bad input refused before anything renders: exit 2, one line, nothing changed ------------------

def _fifo(d):
    os.mkfifo(d / "f.exr")
    return ["render", "slow.xml", "-o", "f.exr"]


def _dir(d):
    (d / "d.exr").mkdir()
    return ["render", "slow.xml", "-o", "d.exr"]


def _devnull(d):
    (d / "n.exr").symlink_to("/dev/null")
    return ["render", "slow.xml", "-o", "n.exr"]


def _under_file(d):
    (d / "plain").write_text("x")
    return ["render", "slow.xml", "-o", "plain/o.exr"]


def _existing(d):
    (d / "keep.exr").write_bytes(b"old contents")
    return ["render", "s.xml", "-o", "keep.exr", "--set", "attenuation=1e-50,0,0", "--set", "attenuation_clamp=false"]


def _multipart(d):
    import numpy as np
    import OpenEXR
    z = np.zeros((4, 4), np.float32)
    parts = [OpenEXR.Part({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                          {"R": z, "G": z, "B": z}, name=n) for n in ("a", "b")]
    with OpenEXR.File(parts) as f:
        f.write(str(d / "multi.exr"))
    _plain_exr(d / "ok.exr")
    return ["compare", "multi.exr", "ok.exr"]


def _uint(d):
    import numpy as np
    import OpenEXR
    z = np.zeros((4, 4), np.float32)
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                      {"R": np.zeros((4, 4), np.uint32), "G": z, "B": z}) as f:
        f.write(str(d / "uint.exr"))
    _plain_exr(d / "ok.exr")
    return ["compare", "ok.exr", "uint.exr"]


def _mipmap(d):
    import numpy as np
    import OpenEXR
    z = np.zeros((4, 4), np.float32)
    t = OpenEXR.TileDescription()
    t.xSize, t.ySize, t.mode = 2, 2, OpenEXR.MIPMAP_LEVELS
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.tiledimage, "tiles": t},
                      {"R": z, "G": z, "B": z}) as f:
        f.write(str(d / "mip.exr"))
    _plain_exr(d / "ok.exr")
    return ["compare", "mip.exr", "ok.exr"]


def _folder_exr(d):
    (d / "folder.exr").mkdir()
    _plain_exr(d / "ok.exr")
    return ["compare", "ok.exr", "folder.exr"]


def _sizes(d):
    _plain_exr(d / "a.exr", 4, 4)
    _plain_exr(d / "b.exr", 5, 4)
    return ["compare", "a.exr", "b.exr", "--json", "c.json"]


def _plain_exr(path, w=4, h=4):
    import numpy as np
    from localshade.io.exr import write_exr
    from localshade.io.frame import Frame
    write_exr(path, Frame({c: np.full((h, w), 0.5, np.float32) for c in "RGBA"}))


def _non_utf8_scene(d):
    name = os.fsdecode(b"\xff\xfe.xml")
    (d / name).write_text((d / "s.xml").read_text())
    return ["render", name, "-o", "o.exr"]


def _non_utf8_folder(d):
    folder = d / os.fsdecode(b"dir\xff")
    folder.mkdir()
    return ["render", "slow.xml", "-o", os.path.join(os.fsdecode(b"dir\xff"), "o.exr")]


LONG = "a" * 300

BAD = {
    # output locations
    "output is a FIFO": (_fifo, r"f\.exr: -o is a FIFO"),
    "output is a folder": (_dir, r"d\.exr: -o names a folder"),
    "output links to /dev/null": (_devnull, r"n\.exr: -o is a device node \(the symbolic link points at /dev/null\)"),
    "output under /proc": (lambda d: ["render", "slow.xml", "-o", "/proc/x.exr"], r"/proc/x\.exr: cannot write: .*pseudo"),
    "output under /sys": (lambda d: ["render", "slow.xml", "-o", "/sys/x.exr"], r"/sys/x\.exr: cannot write: .*pseudo"),
    "output folder missing": (lambda d: ["render", "slow.xml", "-o", "no/such/o.exr"], r"folder 'no/such' does not exist"),
    "output under a file": (_under_file, r"plain/o\.exr: cannot write: .*'plain' is a file"),
    "output .png": (lambda d: ["render", "slow.xml", "-o", "x.png"], r"x\.png: -o must end in \.exr"),
    "output .hdr": (lambda d: ["reference", "slow.xml", "-o", "x.hdr"], r"x\.hdr: -o must end in \.exr"),
    "output without suffix": (lambda d: ["render", "slow.xml", "-o", "x"], r"x: -o must end in \.exr"),
    "output name of 300 characters": (lambda d: ["render", "slow.xml", "-o", LONG + ".exr"],
                                      r"the file name is 304 bytes, more than .* limit of 255"),
    "scene name of 300 characters": (lambda d: ["render", LONG + ".xml", "-o", "o.exr"], r"File name too long"),
    "non-UTF-8 scene name": (_non_utf8_scene, r"not valid UTF-8, which Mitsuba cannot open"),
    "non-UTF-8 output folder": (_non_utf8_folder, r"folder's name is not valid UTF-8"),
    "output is the scene": (lambda d: ["render", "s.xml", "-o", "s.xml"], r"s\.xml: output path is the same file as an input"),
    "ladder json under /proc": (lambda d: ["ladder", "slow.xml", "--json", "/proc/l.json"], r"pseudo file system"),
    # outputs of the other commands, refused before anything is read or rendered
    "check --report under /proc": (lambda d: ["check", "suite.toml", "--report", "/proc/rep"], r"/proc/rep: cannot write: .*pseudo"),
    "study --out under /sys": (lambda d: ["study", "study.toml", "--out", "/sys/st"], r"/sys/st: cannot write: .*pseudo"),
    "report --out is a file": (lambda d: ["report", "a.exr", "b.exr", "--out", "s.xml"], r"s\.xml: --out names a file, not a folder"),
    "check --json is a FIFO": (lambda d: [os.mkfifo(d / "j.json"), "check", "suite.toml", "--json", "j.json"][1:],
                               r"j\.json: --json is a FIFO"),
    "compare --png not .png": (lambda d: ["compare", "a.exr", "b.exr", "--png", "e.jpg"], r"e\.jpg: --png must end in \.png"),
    "compare --error-map not .exr": (lambda d: ["compare", "a.exr", "b.exr", "--error-map", "e.png"],
                                     r"e\.png: --error-map must end in \.exr"),
    # numeric options and the compression
    "compression foo": (lambda d: ["render", "slow.xml", "-o", "o.exr", "--compression", "foo"],
                        r"--compression: unknown EXR compression 'foo'"),
    "spp 0": (lambda d: ["render", "slow.xml", "-o", "o.exr", "--spp", "0"], r"--spp: spp must be an integer in 1"),
    "spp 2^32-1 (hung the stratified sampler)": (lambda d: ["render", "slow.xml", "-o", "o.exr", "--spp", "4294967295"],
                                                 r"--spp: .* got 4294967295"),
    "spp 2^32": (lambda d: ["reference", "slow.xml", "-o", "o.exr", "--spp", str(2**32)], r"--spp: .* got 4294967296"),
    "seed -1": (lambda d: ["render", "slow.xml", "-o", "o.exr", "--seed", "-1"], r"--seed: seed must be an integer in 0"),
    "seed 2^32": (lambda d: ["reference", "slow.xml", "-o", "o.exr", "--seed", str(2**32)], r"--seed: .* got 4294967296"),
    "ladder seed 2^31": (lambda d: ["ladder", "slow.xml", "--seed", str(2**31)], r"--seed: .* got 2147483648"),
    "resolution 0x10": (lambda d: ["render", "slow.xml", "-o", "o.exr", "--resolution", "0x10"], r"--resolution: .* >= 1"),
    "resolution huge": (lambda d: ["render", "slow.xml", "-o", "o.exr", "--resolution", "100000x10"],
                        r"--resolution: .* larger than 65536"),
    "resolution text": (lambda d: ["render", "slow.xml", "-o", "o.exr", "--resolution", "axb"], r"--resolution: expected"),
    "max-depth -5": (lambda d: ["reference", "slow.xml", "-o", "o.exr", "--integrator", "path", "--max-depth", "-5"],
                     r"--max-depth: must be -1 .* got -5"),
    "max-depth 2^40": (lambda d: ["reference", "slow.xml", "-o", "o.exr", "--max-depth", str(2**40)],
                       r"--max-depth: .* got 1099511627776"),
    "tessellate -5": (lambda d: ["reference", "slow.xml", "-o", "o.exr", "--tessellate", "-5"], r"--tessellate: .* got -5"),
    "tessellate 2": (lambda d: ["reference", "slow.xml", "-o", "o.exr", "--tessellate", "2"], r"--tessellate: .* got 2"),
    "tessellate 100000": (lambda d: ["ladder", "slow.xml", "--tessellate", "100000"], r"--tessellate: .* got 100000"),
    # scenes that cannot render
    "empty scene": (lambda d: ["render", scene(d / "e.xml", shape=""), "-o", "o.exr"], r"e\.xml: the scene has no shapes"),
    "empty scene in ladder": (lambda d: ["ladder", scene(d / "e.xml", shape="")], r"e\.xml: the scene has no shapes"),
    "bump map in the reference": (lambda d: ["reference", scene(d / "b.xml", shape=BUMP), "-o", "o.exr"],
                                  r"b\.xml: Mitsuba cannot render bsdf 'bumpy' \(BumpMap\) of shape 'ball'"),
    "bump map in the ladder": (lambda d: ["ladder", scene(d / "b.xml", shape=BUMP), "--spp", "1"],
                               r"b\.xml: Mitsuba cannot render bsdf 'bumpy' \(BumpMap\)"),
    "missing texture": (lambda d: ["render", scene(d / "t.xml", shape=BALL.replace(
        '<bsdf type="diffuse" id="mat"/>', '<bsdf type="diffuse"><texture type="bitmap" name="reflectance">'
        '<string name="filename" value="nope.png"/></texture></bsdf>')), "-o", "o.exr"], r"t\.xml: cannot load scene: .*nope\.png"),
    "mesh face index out of range (OBJ)": (lambda d: [(d / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n") and
                                                      "render", scene(d / "m.xml", shape='<shape type="obj" id="m"><string '
                                                      'name="filename" value="bad.obj"/></shape>'), "-o", "o.exr"],
                                           r"m\.xml: cannot load scene: .*invalid vertex 9"),
    # non-finite output, and an old output that must survive a failed render
    "non-finite output keeps the old file": (_existing, r"s\.xml: the render has non-finite \(inf/NaN\) values"),
    # compare inputs
    "multipart EXR": (_multipart, r"multi\.exr: a multipart EXR \(2 parts: 'a', 'b'\)"),
    "UINT channels": (_uint, r"uint\.exr: channel R holds UINT data"),
    "mipmapped EXR": (_mipmap, r"mip\.exr: a tiled EXR with mipmap levels"),
    "a folder as an EXR": (_folder_exr, r"folder\.exr: is a folder, not an EXR file"),
    "EXR sizes differ": (_sizes, r"(a|b)\.exr.*(4×4|5×4|4x4)"),
}


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    """Run every row of :data:`BAD` (four processes at a time), each in its own folder."""
    from concurrent.futures import ThreadPoolExecutor

    def prepare(row):                     # sequential: pytest's temporary folders are not thread-safe
        d = tmp_path_factory.mktemp("bad")
        scene(d / "s.xml")
        scene(d / "slow.xml", spp=65536, w=512, h=512)
        args = BAD[row][0](d)
        return row, d, args, state(d)

    def one(job):
        row, d, args, before = job
        t0 = time.monotonic()
        try:
            code, out, err = cli(args, d, timeout=90)
        except subprocess.TimeoutExpired:
            code, out, err = None, "", "timed out: the check came after the render"
        return row, (code, out, err, before, state(d), time.monotonic() - t0)

    jobs = [prepare(row) for row in sorted(BAD)]
    with ThreadPoolExecutor(4) as pool:
        return dict(pool.map(one, jobs))


@pytest.mark.parametrize("row", sorted(BAD))
def test_refused_before_rendering(row, bad_runs):
    code, out, err, before, after, seconds = bad_runs[row]
    print(row, "→", err.strip(), f"({seconds:.1f} s)")
    assert code == 2, (code, out, err)
    one_line(err, BAD[row][1])
    assert after == before, "no file may be created, replaced or removed"


# ---- special outputs that are written --------------------------------------------------------------

def test_symlink_output_writes_through_to_its_target(work):
    (work / "real").mkdir()
    (work / "real" / "target.exr").write_bytes(b"stale")
    (work / "link.exr").symlink_to("real/target.exr")
    code, _, err = cli(["render", "s.xml", "-o", "link.exr", "--spp", "1"], work)
    assert code == 0, err
    assert (work / "link.exr").is_symlink() and os.readlink(work / "link.exr") == "real/target.exr"
    assert exr_ok(work / "real" / "target.exr")
    assert sorted(p.name for p in (work / "real").iterdir()) == ["target.exr"]   # no temporary left
    assert sorted(p.name for p in work.iterdir()) == ["link.exr", "real", "s.xml", "slow.xml"]


def test_dangling_symlink_creates_its_target(work):
    (work / "link.exr").symlink_to("made.exr")
    code, _, err = cli(["render", "s.xml", "-o", "link.exr", "--spp", "1"], work)
    assert code == 0, err
    assert (work / "link.exr").is_symlink() and exr_ok(work / "made.exr")


def test_non_utf8_output_name_in_a_utf8_folder_is_written(work):
    name = os.fsdecode(b"o\xff.exr")
    code, _, err = cli(["render", "s.xml", "-o", name, "--spp", "1"], work)
    assert code == 0, err
    assert exr_ok(work / name)


def test_name_just_under_the_limit_is_written(work):
    name = "b" * 251 + ".exr"
    code, _, err = cli(["render", "s.xml", "-o", name, "--spp", "1"], work)
    assert code == 0, err
    assert exr_ok(work / name) and [p for p in work.iterdir() if p.name.startswith(".")] == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder(work):
    ro = work / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        code, _, err = cli(["render", "slow.xml", "-o", "ro/o.exr"], work, timeout=90)
    finally:
        ro.chmod(0o755)
    assert code == 2
    one_line(err, r"ro/o\.exr: cannot write: folder 'ro' is not writable")


# ---- argument order (#15 item 10) ---------------------------------------------------------------------

def test_options_anywhere_and_variant_after_the_subcommand(work):
    code, _, err = cli(["render", "s.xml", "--variant", "llvm_ad_rgb", "-o", "a.exr", "--spp", "1"], work)
    assert code == 0, err
    code, _, err = cli(["reference", "s.xml", "-o", "r.exr", "--spp", "1"], work)
    assert code == 0, err
    code, out, err = cli(["compare", "--fail", "relmse=10", "rmse=10", "r.exr", "a.exr"], work)
    assert code == 0, (out, err)
    code, out, err = cli(["compare", "--layers", "r.exr", "a.exr"], work)     # --layers of none: beauty only
    assert code == 0, (out, err)


# ---- Ctrl-C during start-up and kill -9 ------------------------------------------------------------

def _sigint_at(args, cwd, delay):
    return interrupt_cli(args, cwd, delay, timeout=120)


@pytest.mark.parametrize("delay", [0.15, 0.2, 0.3, 0.5, 0.8, 1.5])
def test_ctrl_c_during_start_up(delay, work):
    """From the first line of localshade on (Python's own start-up, its ``site`` imports in the
    first ~0.1 s, prints Python's KeyboardInterrupt: nothing of localshade has run then)."""
    (work / "old.exr").write_bytes(b"previous output")
    before = state(work)
    code, err = _sigint_at(["render", "slow.xml", "-o", "old.exr"], work, delay)
    print(delay, code, err.strip())
    assert code == 130, err
    one_line(err, r"^localshade: interrupted$")
    assert state(work) == before


@pytest.mark.slow
@pytest.mark.parametrize("delay", [2.0, 5.0])
def test_ctrl_c_and_kill_9_during_a_render_then_rerun(delay, work):
    """Interrupt a render, kill another one; the old output survives both, and a rerun gives
    the bits of an undisturbed render."""
    # long enough to be running at the latest delay on any machine (it took ~5 s before the
    # render got faster, and then finished before its interruption): it is never run to the end
    scene(work / "mid.xml", spp=16384, w=512, h=512)
    (work / "o.exr").write_bytes(b"previous output")
    before = state(work)
    code, err = _sigint_at(["render", "mid.xml", "-o", "o.exr"], work, delay)
    assert code == 130, err
    one_line(err, r"^localshade: interrupted$")
    assert state(work) == before
    p = subprocess.Popen([sys.executable, "-m", "localshade", "render", "mid.xml", "-o", "o.exr"], cwd=work,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(delay)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert (work / "o.exr").read_bytes() == b"previous output"
    # a writer killed during the rename window leaves a temporary: the next write removes it
    stale = work / f".localshade-{p.pid}-zzzz.tmp.exr"
    stale.write_bytes(b"partial")
    assert cli(["render", "s.xml", "-o", "o.exr", "--spp", "64"], work)[0] == 0
    first = (work / "o.exr").read_bytes()
    assert not stale.exists()
    assert cli(["render", "s.xml", "-o", "o.exr", "--spp", "64"], work)[0] == 0
    assert _pixels(work / "o.exr") == _pixels_of(first, work)


def _pixels(path):
    from localshade.io.exr import read_exr
    f = read_exr(path)
    return {k: v.tobytes() for k, v in f.channels.items()}


def _pixels_of(data, work):
    p = work / "copy.exr"
    p.write_bytes(data)
    try:
        return _pixels(p)
    finally:
        p.unlink()


# ---- determinism: two processes, a multi-pass render, the same bits ----------------------------------

DET = r"""
import hashlib, sys, localshade
localshade.init("llvm_ad_rgb")
from localshade.local.render import pass_schedule
from localshade.reference.direct import render_reference
from localshade.local.render import render_local
from localshade.local.config import preset
res, spp = (8, 8), int(sys.argv[2])
f = (render_reference(sys.argv[1], spp=spp, resolution=res) if sys.argv[3] == "ref"
     else render_local(sys.argv[1], preset("physical"), spp=spp, resolution=res))
print(len(pass_schedule(res, spp)), hashlib.sha256(b"".join(f.channels[c].tobytes() for c in sorted(f.channels))).hexdigest())
"""


@pytest.mark.parametrize("renderer", ["ref", "local"])
def test_multi_pass_render_is_bit_identical_across_processes(renderer, work):
    """8×8 at 2^19 spp = 2^25 samples: two passes (and pixels far wider than one Dr.Jit block),
    which used to differ by 1 ulp between runs."""
    outs = []
    for _ in range(2):
        r = subprocess.run([sys.executable, "-c", DET, "s.xml", str(1 << 19), renderer], cwd=work,
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        outs.append(r.stdout.split())
    print(outs)
    assert int(outs[0][0]) > 1                   # really split into passes
    assert outs[0] == outs[1]


def test_odd_sample_counts_are_bit_identical(work):
    """A stratified sampler's square count (8281 = 91²) has no power-of-two factor."""
    text = (work / "s.xml").read_text().replace('type="independent"', 'type="stratified"')
    (work / "st.xml").write_text(text)
    outs = []
    for _ in range(2):
        r = subprocess.run([sys.executable, "-c", DET, "st.xml", "8281", "ref"], cwd=work,
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        outs.append(r.stdout.split()[-1])
    assert outs[0] == outs[1]


# ---- concurrent writers on one output -------------------------------------------------------------

@pytest.mark.slow
def test_concurrent_writers_on_one_output(work):
    procs = [subprocess.Popen([sys.executable, "-m", "localshade", "render", "s.xml", "-o", "same.exr", "--spp", "16"],
                              cwd=work, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(4)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    assert all(code == 0 for code, _ in results), results
    assert exr_ok(work / "same.exr")
    assert sorted(p.name for p in work.iterdir()) == ["s.xml", "same.exr", "slow.xml"]


# ---- the checks themselves (for the folder outputs other commands take) -------------------------

def test_check_target_and_check_folder_target(tmp_path):
    from localshade.errors import InputError
    from localshade.io.atomic import check_folder_target, check_target
    (tmp_path / "file").write_text("x")
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "link.exr").symlink_to("real/t.exr")
    (tmp_path / "real").mkdir()
    assert check_target(tmp_path / "link.exr", suffix=".exr") == tmp_path / "real" / "t.exr"
    assert check_folder_target(tmp_path / "new", what="--report") == tmp_path / "new"
    bad = {
        (check_target, tmp_path / "fifo"): "is a FIFO",
        (check_target, tmp_path / "real"): "names a folder",
        (check_target, Path("/proc/x.json")): "pseudo file system",
        (check_target, tmp_path / "file" / "x.json"): "is a file",
        (check_folder_target, tmp_path / "file"): "--report names a file, not a folder",
        (check_folder_target, tmp_path / "fifo"): "--report names a FIFO",
        (check_folder_target, Path("/proc/rep")): "pseudo file system",
        (check_folder_target, Path("/sys/rep")): "pseudo file system",
        (check_folder_target, tmp_path / "no" / "rep"): "does not exist",
    }
    for (fn, path), text in bad.items():
        with pytest.raises(InputError) as e:
            fn(path, what="--report") if fn is check_folder_target else fn(path)
        print(e.value)
        assert text in str(e.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo", "file", "link.exr", "real"]   # probes removed


def test_ctrl_c_inside_a_python_plugin_is_an_interrupt_not_bad_input(tmp_path, mi):
    """A KeyboardInterrupt in a Python plugin's constructor crosses Mitsuba's C++ as another
    exception; it was reported as "cannot load scene" (bad input) and a check carried on."""
    from localshade.scene.loading import load_scene

    def interrupted(props):
        raise KeyboardInterrupt

    mi.register_bsdf("localshade_test_interrupt", interrupted)
    p = scene(tmp_path / "k.xml", shape='<shape type="sphere"><bsdf type="localshade_test_interrupt"/></shape>')
    with pytest.raises(KeyboardInterrupt):
        load_scene(p)
