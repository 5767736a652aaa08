"""Files are verified whole: a seeded, bounded fuzz of a cell file (byte flips, truncations,
edited headers) gives the library's one file error naming the file, never another exception
and never a silently different cell."""

import json
import zipfile

import numpy as np
import pytest

from jaxseep import cell as jc
from jaxseep.dem.io import CheckpointError


@pytest.fixture(scope="module")
def cell_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz") / "cell.npz"
    jc.save_cell(path, jc.load_cell(0))
    return path


def _load(path):
    return jc.load_cell_file(path, config=jc.CellConfig(), seed=0)


def test_the_file_reads_back_bit_for_bit(cell_file):
    back, ref = _load(cell_file), jc.load_cell(0)
    np.testing.assert_array_equal(np.asarray(back.state.pos[0]), np.asarray(ref.state.pos[0]))
    assert back.diameter == ref.diameter


def test_byte_flips_and_truncations_are_refused_naming_the_file(cell_file, tmp_path):
    data = cell_file.read_bytes()
    rng = np.random.default_rng(18)
    bad = tmp_path / "bad.npz"
    tried = refused = 0
    for pos in rng.choice(len(data), size=120, replace=False):
        flipped = bytearray(data)
        flipped[pos] ^= 1 << int(rng.integers(8))
        bad.write_bytes(bytes(flipped))
        tried += 1
        try:
            cell = _load(bad)
        except CheckpointError as err:
            assert str(bad) in str(err)
            refused += 1
            continue
        # a flip the archive does not read (e.g. in a zip comment or timestamp) must leave the
        # cell exactly as it was
        np.testing.assert_array_equal(np.asarray(cell.state.pos[0]),
                                      np.asarray(_load(cell_file).state.pos[0]))
    for size in (0, 10, len(data) // 3, len(data) - 7):
        bad.write_bytes(data[:size])
        tried += 1
        with pytest.raises(CheckpointError, match="bad.npz"):
            _load(bad)
        refused += 1
    assert refused >= 0.9 * tried


def test_an_edited_header_is_caught(cell_file, tmp_path):
    with zipfile.ZipFile(cell_file) as z:
        members = {n: z.read(n) for n in z.namelist()}
    import io as _io

    header = json.loads(np.load(_io.BytesIO(members["__header__.npy"])).tobytes().decode())
    header["meta"]["summary"]["diameter"] *= 0.5
    blob = np.frombuffer(json.dumps(header, sort_keys=True).encode(), np.uint8)
    buf = _io.BytesIO()
    np.save(buf, blob)
    members["__header__.npy"] = buf.getvalue()
    edited = tmp_path / "edited.npz"
    with zipfile.ZipFile(edited, "w") as z:
        for name, raw in members.items():
            z.writestr(name, raw)
    with pytest.raises(CheckpointError, match="SHA-256"):
        _load(edited)


@pytest.mark.parametrize("content", [b"", b"not a zip", b"PK\x03\x04\x14\x00"])
def test_files_that_are_not_archives_are_refused(tmp_path, content):
    path = tmp_path / "x.npz"
    path.write_bytes(content)
    with pytest.raises(CheckpointError, match="x.npz"):
        _load(path)
