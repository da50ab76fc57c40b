"""Generic fixtures shared by the test modules: the bundled OSM extracts, looked up by name."""
from __future__ import annotations

from pathlib import Path

import pytest

from tagbert.files.bundled import bundled_osm_files


def _bundled(name: str) -> Path:
    for path in bundled_osm_files():
        if path.name == name:
            return path
    raise FileNotFoundError(f"bundled extract {name} is not installed with the package")


@pytest.fixture(scope="session", autouse=True)
def _tagbert_cache(tmp_path_factory):
    """Index folders that 'tagbert neighbors' builds go to a temporary cache, not ~/.cache."""
    import os

    old = os.environ.get("TAGBERT_CACHE")
    os.environ["TAGBERT_CACHE"] = str(tmp_path_factory.mktemp("tagbert-cache"))
    yield
    if old is None:
        os.environ.pop("TAGBERT_CACHE", None)
    else:
        os.environ["TAGBERT_CACHE"] = old


@pytest.fixture(scope="session")
def helsinki_pbf() -> Path:
    """tagbert/resources/osm/helsinki.osm.pbf (© OpenStreetMap contributors, ODbL 1.0); read-only."""
    return _bundled("helsinki.osm.pbf")


@pytest.fixture(scope="session")
def southeast_finland_pbf() -> Path:
    """tagbert/resources/osm/southeast-finland.osm.pbf (© OpenStreetMap contributors, ODbL 1.0); read-only."""
    return _bundled("southeast-finland.osm.pbf")


@pytest.fixture(scope="session")
def untrained_model(tmp_path_factory) -> Path:
    """A randomly initialised tagbert model folder (small tokenizer, 1 layer): enough to test
    loading, embedding and the CLI without training."""
    from tagbert.config import ModelConfig, TokenizerConfig
    from tagbert.inference.model import build_model
    from tagbert.data.tokenizer import train_tokenizer

    from ._data import bundled_tagsets

    root = tmp_path_factory.mktemp("untrained")
    train_tokenizer(bundled_tagsets(tmp_path_factory), root / "tokenizer", TokenizerConfig(vocab_size=800))
    model = build_model(root / "tokenizer", ModelConfig(num_layers=1, max_seq_length=32))
    model.save(str(root / "model"), create_model_card=False)
    return root / "model"


@pytest.fixture(scope="session")
def bundled_tagsets_path(tmp_path_factory) -> Path:
    """tagsets.parquet of both bundled extracts, extracted once per session."""
    from ._data import bundled_tagsets

    return bundled_tagsets(tmp_path_factory)


@pytest.fixture(scope="session")
def small(tmp_path_factory, bundled_tagsets_path) -> Path:
    """Every 20th bundled tagset (321 rows): a corpus the baselines index in well under a second.
    Tests read it or copy it, never change it."""
    import pyarrow.parquet as pq

    table = pq.read_table(bundled_tagsets_path)
    out = tmp_path_factory.mktemp("small") / "small.parquet"
    pq.write_table(table.take(list(range(0, table.num_rows, 20))).replace_schema_metadata(table.schema.metadata), out)
    return out
