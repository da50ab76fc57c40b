import numpy as np
import pytest

from tagbert.cli import main
from tagbert.inference.embedding import Embedder
from tagbert.errors import InputError
from tagbert.inference.store import EmbeddingStore, write_store
from tagbert.tags import parse


def test_store_roundtrip_dedup_and_lookup(tmp_path):
    ts = [parse("b=2;a=1"), parse("z=9"), parse("a=1;b=2"), parse("k=ä")]
    vec = np.arange(4 * 3, dtype=np.float32).reshape(4, 3)
    write_store(tmp_path / "s.parquet", ts, vec)
    s = EmbeddingStore(tmp_path / "s.parquet")
    assert len(s) == 3 and s.dim == 3  # the two orders of one tagset are one row
    np.testing.assert_array_equal(s["a=1;b=2"], vec[0])
    np.testing.assert_array_equal(s.lookup(["z=9", {"k": "ä"}]), vec[[1, 3]])
    assert "z=9" in s and "z=8" not in s
    with pytest.raises(KeyError, match="z=8"):
        s.lookup(["z=8"])
    assert not s.vectors.flags.writeable  # numpy views the Arrow buffer, no per-row copy


def test_embed_extract_into_store(tmp_path, untrained_model, bundled_tagsets_path):
    tagsets = bundled_tagsets_path
    out = tmp_path / "emb.parquet"
    assert main(["embed", "--model", str(untrained_model), "-i", str(tagsets), "-o", str(out), "-q"]) == 0
    s = EmbeddingStore(out)
    assert len(s) > 6000 and s.dim == 144
    probe = "highway=residential"
    if probe in s:
        np.testing.assert_allclose(s[probe], Embedder(untrained_model).embed([probe])[0], atol=1e-5)


def test_not_a_store(tmp_path):
    (tmp_path / "x.parquet").write_text("nope")
    with pytest.raises(InputError):
        EmbeddingStore(tmp_path / "x.parquet")
    with pytest.raises(InputError):
        EmbeddingStore(tmp_path / "missing.parquet")
