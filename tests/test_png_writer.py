"""The PNG writer (``fbwhq._png``, issue 16 session 9) used by ``plots.save_png`` / ``plots.save_figure``
against its reference, matplotlib's writer (``matplotlib.image.imsave`` -> Pillow; ``plots._FAST_PNG =
False``), and against the PNG specification (ISO/IEC 15948:2004) read by an independent decoder written
here (chunks and CRC-32, zlib, the five row filters of 9.2 undone in numpy).

What must hold:
* the decoded pixels (Pillow's decoder and this file's) are the Agg buffer, for every figure the report
  draws for three cases with designs (1a, 1d, 2e: every page figure kind and the index figures), and for
  hypothesis-generated buffers (1x1 to 300x200, random, flat, and flat with random patches);
* the file is a valid PNG: CRCs (Pillow's ``verify()`` and the decoder here), the chunks matplotlib writes
  (IHDR, the metadata's text, pHYs) byte for byte as Pillow writes them, one IDAT, IEND;
* the same pixels give the same bytes, and the report's files are at most 5 % larger in all than
  matplotlib's writer makes them (the goal of the change; measured +0.7 %);
* the standard library's zlib stream writes the pixels, with Pillow's other chunks.
"""

from __future__ import annotations

import io
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from fbwhq import _png, plots  # noqa: E402
from fbwhq.errors import FbwhqError  # noqa: E402

SIGNATURE = b"\x89PNG\r\n\x1a\n"
CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}          # colour type -> channels (ISO/IEC 15948 11.2.2, 8-bit only)


# --------------------------------------------------------------------------- an independent decoder

def _chunks(png: bytes) -> list[tuple[bytes, bytes]]:
    """[(type, data)] of a PNG file, every CRC-32 checked (ISO/IEC 15948 5.3, 5.5)."""
    assert png[:8] == SIGNATURE
    i, out = 8, []
    while i < len(png):
        n, kind = struct.unpack(">I4s", png[i:i + 8])
        data = png[i + 8:i + 8 + n]
        (crc,) = struct.unpack(">I", png[i + 8 + n:i + 12 + n])
        assert crc == zlib.crc32(kind + data), f"bad CRC of {kind!r}"
        out.append((kind, data))
        i += 12 + n
    assert i == len(png) and out[-1] == (b"IEND", b"")
    return out


def _paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = np.abs(p - a), np.abs(p - b), np.abs(p - c)
    return np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c))


def decode(png: bytes) -> tuple[np.ndarray, list[int]]:
    """(pixels (height, width, channels) uint8, the filter type of each row) of an 8-bit, non-interlaced
    PNG: the IDATs' zlib stream inflated and each row's filter (9.2: None, Sub, Up, Average, Paeth) undone."""
    chunks = _chunks(png)
    assert chunks[0][0] == b"IHDR"
    w, h, depth, ctype, comp, filt, inter = struct.unpack(">IIBBBBB", chunks[0][1])
    assert (depth, comp, filt, inter) == (8, 0, 0, 0) and ctype in CHANNELS
    bpp = CHANNELS[ctype]
    raw = np.frombuffer(zlib.decompress(b"".join(d for k, d in chunks if k == b"IDAT")), np.uint8)
    assert raw.size == h * (w * bpp + 1)
    rows = raw.reshape(h, w * bpp + 1)
    out = np.zeros((h, w * bpp), np.int64)
    prior = np.zeros(w * bpp, np.int64)
    types = []
    for y in range(h):
        ftype, line = int(rows[y, 0]), rows[y, 1:].astype(np.int64)
        types.append(ftype)
        if ftype == 0:
            cur = line
        elif ftype == 1:       # Sub: the byte bpp to the left, a running sum per channel
            cur = np.cumsum(line.reshape(w, bpp), axis=0).reshape(-1) % 256
        elif ftype == 2:       # Up
            cur = (line + prior) % 256
        elif ftype in (3, 4):  # Average, Paeth: pixel by pixel (each needs the one decoded to its left)
            cur = np.zeros_like(line)
            for x in range(w):
                s = slice(x * bpp, (x + 1) * bpp)
                left = cur[s.start - bpp:s.start] if x else np.zeros(bpp, np.int64)
                up = prior[s]
                upleft = prior[s.start - bpp:s.start] if x else np.zeros(bpp, np.int64)
                pred = (left + up) // 2 if ftype == 3 else _paeth(left, up, upleft)
                cur[s] = (line[s] + pred) % 256
        else:
            raise AssertionError(f"filter type {ftype}")
        out[y] = prior = cur
    return out.astype(np.uint8).reshape(h, w, bpp), types


def _pillow(png: bytes) -> np.ndarray:
    from PIL import Image

    im = Image.open(io.BytesIO(png))
    im.verify()                        # (CRCs and the chunk structure)
    im = Image.open(io.BytesIO(png))
    im.load()
    a = np.asarray(im)
    return a[:, :, None] if a.ndim == 2 else a


def _matplotlib_png(pixels, metadata=None, dpi=100) -> bytes:
    """The reference: matplotlib's writer as plots wrote every PNG before (Pillow at PNG_COMPRESS_LEVEL)."""
    import matplotlib.image as mimage

    b = io.BytesIO()
    mimage.imsave(b, pixels, format="png", origin="upper", dpi=dpi, metadata=metadata,
                  pil_kwargs={"compress_level": plots.PNG_COMPRESS_LEVEL})
    return b.getvalue()


def _without_idat(chunks):
    """The chunk sequence with the IDAT run as one entry (Pillow splits the stream into 64 KiB chunks)."""
    out = []
    for k, d in chunks:
        if k != b"IDAT" or not out or out[-1][0] != b"IDAT":
            out.append((k, None if k == b"IDAT" else d))
    return out


def _png_with_filters(a: np.ndarray, types) -> bytes:
    """An RGBA PNG of ``a`` whose row ``y`` has filter ``types[y]``, filtered byte by byte as ISO/IEC 15948
    9.2 writes it (Filt(x) = Orig(x) - predictor; a, b, c the bytes left, above and above-left)."""
    h, w, bpp = a.shape
    rows, prior = [], [0] * (w * bpp)
    for y in range(h):
        line, out = [int(v) for v in a[y].reshape(-1)], [types[y]]
        for i, v in enumerate(line):
            left, up = (line[i - bpp] if i >= bpp else 0), prior[i]
            upleft = prior[i - bpp] if i >= bpp else 0
            pa, pb, pc = abs(up - upleft), abs(left - upleft), abs(left + up - 2 * upleft)
            paeth = left if pa <= pb and pa <= pc else (up if pb <= pc else upleft)
            out.append((v - (0, left, up, (left + up) // 2, paeth)[types[y]]) % 256)
        rows.append(bytes(out))
        prior = line
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0)
    return SIGNATURE + b"".join(struct.pack(">I", len(d)) + k + d + struct.pack(">I", zlib.crc32(k + d))
                                for k, d in ((b"IHDR", ihdr), (b"IDAT", zlib.compress(b"".join(rows))), (b"IEND", b"")))


def test_the_decoder_here_reads_all_five_filters_as_pillow_does():
    # rows filtered None, Sub, Up, Average, Paeth by the spec's formulas, in a random order: Pillow and the
    # decoder here give the original pixels (so each branch of the decoder is checked against Pillow)
    rng = np.random.default_rng(15948)
    y, x = np.mgrid[0:20, 0:13]
    a = np.stack([(3 * x + 5 * y) % 256, rng.integers(0, 256, x.shape), (x * y) % 256,
                  np.where(y < 5, 255, 16 * x % 256)], axis=-1).astype(np.uint8)
    types = [int(t) for t in rng.permutation(np.arange(20) % 5)]
    png = _png_with_filters(a, types)
    pixels, seen = decode(png)
    assert seen == types and set(types) == {0, 1, 2, 3, 4}
    np.testing.assert_array_equal(pixels, a)
    np.testing.assert_array_equal(_pillow(png), a)
    # and Pillow's own files (its adaptive choice per row) read the same as Pillow reads them
    from PIL import Image

    for img in (a, a[:, :, :3], a[:, :, 0], a[:, :, :2]):
        b = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(img)).save(b, format="png")
        np.testing.assert_array_equal(decode(b.getvalue())[0], _pillow(b.getvalue()))


# --------------------------------------------------------------------------- the writer itself

def _check(pixels, png):
    a = np.asarray(pixels)
    a = a[:, :, None] if a.ndim == 2 else a
    mine, types = decode(png)
    np.testing.assert_array_equal(mine, a)
    np.testing.assert_array_equal(_pillow(png), a)
    assert set(types) == {2}                       # every row Up-filtered
    kinds = [k for k, _ in _chunks(png)]
    assert kinds[0] == b"IHDR" and kinds[-2:] == [b"IDAT", b"IEND"] and kinds.count(b"IDAT") == 1


@st.composite
def _buffers(draw):
    h, w = draw(st.integers(1, 200)), draw(st.integers(1, 300))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    kind = draw(st.sampled_from(["random", "flat", "patches"]))
    colour = rng.integers(0, 256, 4, dtype=np.uint8)
    a = np.broadcast_to(colour, (h, w, 4)).copy()
    if kind == "random":
        a = rng.integers(0, 256, (h, w, 4), dtype=np.uint8)
    elif kind == "patches":
        for _ in range(int(rng.integers(1, 6))):
            y0, x0 = int(rng.integers(0, h)), int(rng.integers(0, w))
            a[y0:y0 + int(rng.integers(1, 40)), x0:x0 + int(rng.integers(1, 60))] = rng.integers(0, 256, 4)
    return a


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_buffers(), st.sampled_from([None, 72, 100, 150.5]), st.integers(0, 9))
def test_hypothesis_buffers_decode_to_the_same_pixels_by_pillow_and_by_the_spec(a, dpi, level):
    png = _png.encode_png(a, dpi=dpi, level=level)
    _check(a, png)
    assert _png.encode_png(a, dpi=dpi, level=level) == png          # the same bytes again
    from PIL import Image

    info = Image.open(io.BytesIO(png)).info
    if dpi is None:
        assert "dpi" not in info
    else:                                      # pHYs as Pillow writes it: int(dpi / 0.0254 + 0.5) per metre
        ref = Image.open(io.BytesIO(_matplotlib_png(a, {"Software": None}, dpi))).info["dpi"]
        assert info["dpi"] == ref


def test_the_zlib_stream_writes_the_pixels_and_the_same_chunks_as_pillow(rng):
    for a in (rng.integers(0, 256, (41, 67, 4), dtype=np.uint8), np.full((120, 90, 4), 255, np.uint8)):
        a[5:9, 3:30] = (10, 20, 30, 255)
        png = _png.encode_png(a, dpi=100)
        _check(a, png)
        assert _png.encode_png(a, dpi=100) == png
        assert _without_idat(_chunks(png)) == _without_idat(_chunks(_matplotlib_png(a, {"Software": None})))


@pytest.mark.parametrize("channels", [None, 1, 2, 3, 4])
def test_grey_grey_alpha_and_rgb_buffers_as_well(channels, rng):
    a = rng.integers(0, 256, (37, 53) if channels is None else (37, 53, channels), dtype=np.uint8)
    a[10:20] = 7
    _check(a, _png.encode_png(a))


def test_a_non_contiguous_buffer_is_written_as_its_pixels(rng):
    a = rng.integers(0, 256, (50, 80, 4), dtype=np.uint8)
    v = a[::2, ::3]
    _check(v, _png.encode_png(v))
    b = a[..., 3]
    _check(b, _png.encode_png(b))


@pytest.mark.parametrize("metadata", [
    None,                                                   # matplotlib's default: its "Software" text
    {"Software": None},                                     # plots.PNG_METADATA: no text chunk
    {"Software": None, "Title": "Case 1a: loops", "Author": "fbwhq"},
    {"Title": "ζ and ω", "Description": "Ünïcode"},         # iTXt where not Latin-1
])
def test_chunks_other_than_the_image_data_are_pillows_bytes(metadata, rng):
    a = rng.integers(0, 256, (30, 40, 4), dtype=np.uint8)
    ref = _matplotlib_png(a, metadata)
    png = _png.encode_png(a, dpi=100, text=plots._png_text(metadata))
    assert _without_idat(_chunks(png)) == _without_idat(_chunks(ref))
    np.testing.assert_array_equal(_pillow(png), _pillow(ref))
    from PIL import Image

    assert Image.open(io.BytesIO(png)).info == Image.open(io.BytesIO(ref)).info


@pytest.mark.parametrize("bad, what", [
    (np.zeros((4, 4, 4), np.float64), "dtype float64"),
    (np.zeros((4, 4, 5), np.uint8), "shape (4, 4, 5)"),
    (np.zeros((0, 4, 4), np.uint8), "shape (0, 4, 4)"),
    (np.zeros(4, np.uint8), "shape (4,)"),
])
def test_bad_buffers_are_named(bad, what):
    with pytest.raises(FbwhqError, match=__import__("re").escape(what)):
        _png.encode_png(bad)


@pytest.mark.parametrize("kw, what", [
    ({"level": 10}, "zlib level 10"), ({"level": 2.5}, "zlib level 2.5"), ({"level": True}, "zlib level True"),
    ({"dpi": 0}, "dpi 0"), ({"dpi": -3}, "dpi -3"), ({"dpi": "x"}, "dpi 'x'"), ({"dpi": float("nan")}, "dpi nan"),
    ({"text": {"": "x"}}, "key ''"), ({"text": {"Title": 3}}, "value 3"), ({"text": {"ζ": "x"}}, "key 'ζ'"),
])
def test_bad_options_are_named(kw, what):
    with pytest.raises(FbwhqError, match=__import__("re").escape(what)):
        _png.encode_png(np.zeros((2, 2, 4), np.uint8), **kw)


def test_write_png_writes_the_encoded_bytes(tmp_path, rng):
    a = rng.integers(0, 256, (9, 11, 4), dtype=np.uint8)
    p = _png.write_png(tmp_path / "a.png", a, dpi=100)
    assert p.read_bytes() == _png.encode_png(a, dpi=100)
    assert [q.name for q in tmp_path.iterdir()] == ["a.png"]
    with pytest.raises(FileNotFoundError):                       # (as matplotlib's writer: open's error)
        _png.write_png(tmp_path / "no" / "a.png", a)


# --------------------------------------------------------------------------- the save path

def _figure():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 3), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot([0, 1, 2], [2, 0, 1], "o-")
    ax.set_title("ζ = 0.7")
    return fig


def _spy(monkeypatch):
    """Record (path, a copy of the Agg buffer, dpi, metadata) of every PNG plots writes."""
    seen = []
    real = plots._write_png

    def spy(path, canvas, dpi, metadata=None):
        seen.append((Path(path), np.array(canvas.buffer_rgba()), dpi, metadata))
        return real(path, canvas, dpi, metadata)

    monkeypatch.setattr(plots, "_write_png", spy)
    return seen


@pytest.mark.parametrize("save", ["save_png", "save_figure", "_save_figure_two_draws"])
def test_each_save_path_writes_the_agg_buffer_with_the_writer(save, tmp_path, monkeypatch):
    seen = _spy(monkeypatch)
    out = getattr(plots, save)(_figure(), tmp_path / "a.png")
    png = (tmp_path / "a.png").read_bytes()
    assert out in (tmp_path / "a.png", [tmp_path / "a.png", tmp_path / "a.svg"])
    [(path, buf, dpi, md)] = seen
    assert path == tmp_path / "a.png" and dpi == 100 and md == plots.PNG_METADATA
    assert png == _png.encode_png(buf, dpi=100, text=plots._png_text(plots.PNG_METADATA))
    _check(buf, png)
    # the reference (matplotlib's writer): the same pixels and chunks, other bytes
    monkeypatch.setattr(plots, "_FAST_PNG", False)
    getattr(plots, save)(_figure(), tmp_path / "r.png")
    ref = (tmp_path / "r.png").read_bytes()
    assert ref != png and ref == _matplotlib_png(buf, plots.PNG_METADATA)     # (the figure drawn again: the same buffer)
    np.testing.assert_array_equal(_pillow(ref), _pillow(png))
    assert _without_idat(_chunks(ref)) == _without_idat(_chunks(png))


def test_the_same_figure_saved_again_gives_the_same_bytes(tmp_path):
    fig = _figure()
    a = plots.save_figure(fig, tmp_path / "a.png")[0].read_bytes()
    b = plots.save_figure(fig, tmp_path / "b.png")[0].read_bytes()
    c = plots.save_figure(_figure(), tmp_path / "c.png")[0].read_bytes()
    assert a == b == c


def test_other_targets_and_pillow_options_go_to_matplotlibs_writer(tmp_path):
    fig = _figure()
    with plots._png_writer(fig.canvas):
        b = io.BytesIO()
        fig.savefig(b, format="png", metadata=dict(plots.PNG_METADATA))          # a file object
        fig.savefig(tmp_path / "o.png", format="png", pil_kwargs={"optimize": True})
        assert "print_png" in vars(fig.canvas)
    assert "print_png" not in vars(fig.canvas)                                  # (taken off again)
    assert [k for k, _ in _chunks(b.getvalue())].count(b"IDAT") >= 1
    assert set(decode(b.getvalue())[1]) != {2}                                  # Pillow's filters, not Up only
    assert set(decode((tmp_path / "o.png").read_bytes())[1]) != {2}


@pytest.fixture(scope="module")
def report_pngs(tmp_path_factory):
    """[(file, Agg buffer, dpi, metadata)] of every PNG of ``fbwhq report 1a 1d 2e --design`` (all page
    figure kinds: s-planes, design s-planes, loops, steps, LOES, bandwidth, c.g. loci; the index figures)."""
    from fbwhq.report import build_report

    mp = pytest.MonkeyPatch()
    seen = _spy(mp)
    try:
        out = Path(build_report(["1a", "1d", "2e"], tmp_path_factory.mktemp("r") / "report", design=True, quiet=True))
    finally:
        mp.undo()
    return [(out / p.name, *rest) for p, *rest in seen]     # (drawn in a build folder, then moved)


def test_report_figures_decode_to_the_agg_buffers(report_pngs):
    stems = {p.stem for p, *_ in report_pngs}
    for kind in ("splane", "design-splane", "design-loops", "design-steps", "loes", "bandwidth"):
        assert {f"{c}-{kind}" for c in ("1a", "1d", "2e")} <= stems, kind
    assert {"cg-1a-1b", "cg-1c-1d", "cg-2e-2f"} <= stems
    assert any(s.startswith("ladder-") for s in stems) and any(s.startswith("cap-") for s in stems)
    for path, buf, dpi, md in report_pngs:
        png = path.read_bytes()
        assert png == _png.encode_png(buf, dpi=dpi, text=plots._png_text(md)), path.name
        _check(buf, png)


def test_report_figures_are_at_most_5_percent_larger_than_matplotlibs(report_pngs):
    new = sum(p.stat().st_size for p, *_ in report_pngs)
    ref = sum(len(_matplotlib_png(buf, md, dpi)) for _, buf, dpi, md in report_pngs)
    print(f"{len(report_pngs)} PNGs: {new} bytes, matplotlib's writer {ref} ({100 * (new / ref - 1):+.1f} %)")
    assert new <= 1.05 * ref
