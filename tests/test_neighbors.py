"""`tagbert neighbors` / `tagbert index`: the lasting index answers like a brute-force search, is
reused while model and corpus are unchanged, and is rebuilt (never reused) when either changes."""
import shutil

import numpy as np
import pyarrow.parquet as pq
import pytest

from tagbert.cli import main
from tagbert.errors import InputError
from tagbert.inference.index import build_index, cache_dir, find_neighbors, is_index, open_index


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TAGBERT_CACHE", str(tmp_path / "cache"))


@pytest.fixture
def corpus(tmp_path, bundled_tagsets_path):
    """Every 5th bundled tagset, as a tagsets Parquet of its own (so tests can rewrite it)."""
    table = pq.read_table(bundled_tagsets_path)
    out = tmp_path / "corpus.parquet"
    pq.write_table(table.take(list(range(0, table.num_rows, 5))).replace_schema_metadata(table.schema.metadata), out)
    return out


def _cached() -> list:
    root = cache_dir() / "neighbors"
    return sorted(p.name for p in root.iterdir()) if root.is_dir() else []


def test_index_matches_brute_force_and_is_reused(corpus, untrained_model):
    index, built = open_index(corpus, str(untrained_model))
    assert built and len(_cached()) == 1
    again, built_again = open_index(corpus, str(untrained_model))
    assert not built_again and again.folder == index.folder
    # a brute-force cosine search over a fresh embedding of the corpus gives the same answer
    from tagbert.inference.embedding import Embedder

    emb = Embedder(str(untrained_model))
    query = "highway=primary;lanes=2"
    vecs = emb.embed_texts(index.texts)
    vecs /= np.linalg.norm(vecs, axis=1, keepdims=True)
    q = emb.embed_texts([query])[0]
    q /= np.linalg.norm(q)
    scores = vecs @ q
    got = find_neighbors(query, str(untrained_model), k=5, corpus=corpus)
    # the same top-5 cosines, and each returned text has the cosine reported for it (texts
    # truncated to the same tokens tie, so the order among equal scores is not compared)
    np.testing.assert_allclose([c for c, _ in got], np.sort(scores)[::-1][:5], atol=1e-5)
    position = {t: i for i, t in enumerate(index.texts)}
    np.testing.assert_allclose([scores[position[t]] for _, t in got], [c for c, _ in got], atol=1e-5)
    assert len(_cached()) == 1  # the query reused the index


def test_changed_corpus_rebuilds(corpus, bundled_tagsets_path):
    first, _ = open_index(corpus, "bag-of-tags")
    table = pq.read_table(bundled_tagsets_path)
    pq.write_table(table.take(list(range(1, table.num_rows, 7))).replace_schema_metadata(table.schema.metadata),
                   corpus)  # same path, other tagsets
    second, built = open_index(corpus, "bag-of-tags")
    assert built and second.folder != first.folder and second.texts != first.texts
    assert len(_cached()) == 2


def test_changed_model_rebuilds(corpus, untrained_model, tmp_path):
    import torch
    from safetensors.torch import load_file, save_file

    open_index(corpus, str(untrained_model))
    other = tmp_path / "other-model"
    shutil.copytree(untrained_model, other)
    [weights] = other.glob("*.safetensors")
    state = load_file(str(weights))
    name = next(k for k in state if "word_embeddings" in k)
    state[name] = state[name] + 0.5 * torch.randn_like(state[name])
    save_file(state, str(weights), metadata={"format": "pt"})
    index, built = open_index(corpus, str(other))
    assert built and len(_cached()) == 2
    # and the new index holds the new model's vectors, not the old ones
    from tagbert.inference.embedding import Embedder

    fresh = Embedder(str(other)).embed_texts(index.texts[:3])
    fresh /= np.linalg.norm(fresh, axis=1, keepdims=True)
    np.testing.assert_allclose(index.embeddings[:3], fresh, atol=1e-5)


def test_index_folder_is_a_corpus_and_stale_ones_are_not_reused(corpus, bundled_tagsets_path, tmp_path, capsys):
    folder = tmp_path / "idx"
    assert main(["index", str(corpus), "--model", "bag-of-tags", "-o", str(folder), "-q"]) == 0
    assert is_index(folder) and "indexed" in capsys.readouterr().out
    assert main(["neighbors", "highway=primary", "--model", "bag-of-tags", "--corpus", str(folder), "--k", "3"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 3 and all("\t" in line for line in lines)
    assert _cached() == []  # the given index folder answered; nothing was built
    # its source corpus changes: the folder is stale; it is refused, not re-embedded (its texts are old)
    table = pq.read_table(bundled_tagsets_path)
    pq.write_table(table.take(list(range(2, table.num_rows, 9))).replace_schema_metadata(table.schema.metadata), corpus)
    with pytest.raises(InputError, match="which has changed since"):
        open_index(folder, "bag-of-tags")
    assert _cached() == []
    # the source is gone: the folder is the corpus now, and is used as is
    corpus.unlink()
    index, built = open_index(folder, "bag-of-tags")
    assert not built and index.folder == folder


def test_other_model_on_an_index_folder_re_embeds_its_texts(corpus, untrained_model, tmp_path):
    folder = tmp_path / "idx"
    build_index(corpus, "bag-of-tags", folder)
    index, built = open_index(folder, str(untrained_model))
    assert built and index.embeddings.shape[1] == 144
    assert index.texts == build_index(corpus, "bag-of-tags", tmp_path / "again").texts


def test_osm_file_as_corpus(southeast_finland_pbf):
    got = find_neighbors("highway=residential", "bag-of-relevant-tags", k=3, corpus=southeast_finland_pbf)
    assert len(got) == 3 and got[0][0] >= got[-1][0]
    assert all("highway=residential" in text for _, text in got[:1])
