"""The world corpus: real extracts plus synthetic preset tagsets, every row labelled by source."""
import pyarrow.parquet as pq
import pytest

from tagbert.config import DataConfig
from tagbert.data.corpus import SYNTHETIC, read_sources, write_corpus
from tagbert.errors import InputError
from tagbert.data.extract import extract_tagsets
from tagbert.data.tagsets import iter_tagsets, read_tagsets
from tagbert.files.bundled import expand_inputs
from tagbert.relevance import KeyMatcher


def test_bundled_name_picks_one_extract(helsinki_pbf):
    assert expand_inputs(["bundled:helsinki"]) == [helsinki_pbf]
    assert expand_inputs(["bundled:helsinki.osm.pbf"]) == [helsinki_pbf]
    with pytest.raises(InputError, match="no bundled extract 'bundled:oakland'.*bundled:helsinki"):
        expand_inputs(["bundled:oakland"])


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    out = tmp_path_factory.mktemp("corpus") / "tagsets.parquet"
    cfg = DataConfig(inputs=["bundled"], synthetic_tagsets=3000, synthetic_irrelevant=0.5, heldout_presets=0.2)
    return out, cfg, write_corpus(cfg, out)


def test_real_rows_equal_the_extract_and_come_first(corpus):
    path, cfg, report = corpus
    real = extract_tagsets(["bundled"])
    table = read_tagsets(path)   # any reader of an extract reads the corpus
    sources = read_sources(path)
    n = real.num_rows
    assert table.slice(0, n).equals(real.select(table.column_names).cast(table.schema).replace_schema_metadata(
        table.schema.metadata))
    assert set(sources[:n]) == {"real:helsinki.osm.pbf", "real:southeast-finland.osm.pbf"}
    assert set(sources[n:]) == {SYNTHETIC} and len(sources) == table.num_rows
    assert report["sources"][SYNTHETIC] == table.num_rows - n
    assert report["objects"] == sum(c for _, c in iter_tagsets(real))  # real objects only


def test_synthetic_rows_are_new_unique_and_partly_carry_irrelevant_tags(corpus):
    path, _, _ = corpus
    sources = read_sources(path)
    tagsets = [ts for ts, _ in iter_tagsets(read_tagsets(path))]
    assert len(set(tagsets)) == len(tagsets)  # unique across sources: a real tagset stays real
    synthetic = [ts for ts, s in zip(tagsets, sources) if s == SYNTHETIC]
    m = KeyMatcher.default()
    with_irrelevant = sum(len(m.irrelevant_subset(ts)) > 0 for ts in synthetic) / len(synthetic)
    assert 0.3 < with_irrelevant < 0.7  # synthetic_irrelevant=0.5
    assert all(len(m.relevant_subset(ts)) for ts in synthetic)


def test_same_config_same_bytes_and_held_out_presets_are_excluded(corpus, tmp_path, monkeypatch):
    import tagbert.synth.preset_sampler as sampler_module
    import tagbert.synth.presets as synthetic

    path, cfg, _ = corpus
    again = tmp_path / "again.parquet"
    write_corpus(cfg, again)
    assert again.read_bytes() == path.read_bytes()
    excluded = []
    real_init = sampler_module.PresetSampler.__init__

    def spy(self, presets, *, exclude=frozenset(), **kw):
        excluded.append(set(exclude))
        real_init(self, presets, exclude=exclude, **kw)

    monkeypatch.setattr(sampler_module.PresetSampler, "__init__", spy)
    write_corpus(cfg, tmp_path / "spied.parquet")
    presets = synthetic.load_presets()
    assert excluded == [synthetic.heldout_presets(presets, cfg.heldout_presets, cfg.seed)]
    assert 0.1 < len(excluded[0]) / len(presets) < 0.3


def test_plain_extract_reads_as_one_real_source(tmp_path, helsinki_pbf):
    from tagbert.data.extract import extract

    out = tmp_path / "t.parquet"
    extract([helsinki_pbf], out, progress=False)
    assert set(read_sources(out)) == {"real:helsinki.osm.pbf"}
    assert "source" not in pq.ParquetFile(out).schema_arrow.names


def test_real_values_come_from_the_real_inputs(corpus, tmp_path):
    """With ``real_values``, synthetic roads get surfaces the real extracts use and no preset
    field lists (Helsinki's ``cobblestone``); without it they never do."""
    path, cfg, _ = corpus
    out = tmp_path / "real_values.parquet"
    write_corpus(DataConfig(inputs=["bundled"], synthetic_tagsets=3000, synthetic_irrelevant=0.5, heldout_presets=0.2,
                            real_values=0.5), out)

    def synthetic_surfaces(p):
        return {ts["surface"] for ts, s in zip((ts for ts, _ in iter_tagsets(read_tagsets(p))), read_sources(p))
                if s == SYNTHETIC and "surface" in ts}
    assert "cobblestone" not in synthetic_surfaces(path)
    assert "cobblestone" in synthetic_surfaces(out)
