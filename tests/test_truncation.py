"""A tagset's text is cut to the tags the encoder can read before it is tokenized (#34,
:mod:`tagbert.inference.truncation`): the same token ids, the same truncation and the same count
of dropped tags as the whole text, on every bundled tagset in both text formats and on large
synthetic tagsets (escapes, long values, SDTagNet's commas), for each pre-tokeniser mode; and the
same vectors on ONNX and torch. A cut text is at most ``TextCut.max_chars`` long, which no valid OSM
tagset reaches (the longest keys and values, every character escaped); a longer one is refused
before it is tokenized. Timings are not tested here (docs/reliability.md has them)."""
from __future__ import annotations

import copy
import json
import random

import numpy as np
import pytest
from tokenizers import Tokenizer, normalizers

from tagbert.data.pretokenize import pre_token_pattern
from tagbert.data.tokenizer import unique_tagsets_with_sources
from tagbert.inference.embedding import Embedder
from tagbert.inference.pretrained import pretrained_path
from tagbert.errors import TagParseError
from tagbert.inference.truncation import (MAX_TAG_CHARS, OSM_MAX_CHARS, TAGS_PER_TOKEN, TextCut, cut_formats,
                                          dropped_tags, tag_ends)
from tagbert.tags import Tagset, serialize, serialize_sdtagnet

BASE_JSON = json.loads((pretrained_path("tagbert-base") / "tokenizer.json").read_text(encoding="utf-8"))
CLASS_TAGS = ["amenity=cafe", "amenity=fast_food", "shop=supermarket", "cuisine=pizza", "building=yes"]


def _tokenizer(data: dict, max_length: int | None = None) -> Tokenizer:
    tok = Tokenizer.from_str(json.dumps(data))
    tok.no_padding()
    if max_length is None:
        tok.no_truncation()
    else:
        tok.enable_truncation(max_length)
    return tok


def _variant(pattern: str | None = None, steps: bool = True) -> dict:
    """tagbert-base's tokenizer.json with another split pattern, or without the SDTagNet steps."""
    data = copy.deepcopy(BASE_JSON)
    if pattern is not None:
        data["pre_tokenizer"]["pretokenizers"][0]["pattern"]["Regex"] = pattern
    if not steps:
        data["normalizer"]["normalizers"] = data["normalizer"]["normalizers"][:2]
    return data


VARIANTS = {
    "tagbert-base": BASE_JSON,
    **{mode: _variant(pre_token_pattern(mode)) for mode in ("none", "all", "classes")},
    "listed classes": _variant(pre_token_pattern("classes", CLASS_TAGS)),
    "no SDTagNet steps": _variant(steps=False),
}


def _pool(i: int) -> list[tuple[str, str]]:
    """Tags of every kind that the formats treat specially (the ``i``-th of each, distinct keys)."""
    return [(f"k{i}", f"v{i}"), (f"lanes{i}", str(i)), (f"oneway{i}", "yes"), (f"a;b{i}", "x=y"), (f"k={i}", "v;w"),
            (f"p{i}", "a;b=c"), (f"q{i}", "x;"), (f"r{i}", "back\\slash\\"), (f"note{i}", "a, b: c"),
            (f"n{i}", "x, y"), (f"g\u037e{i}", "q\u037e"), (f"long{i}", "w" * 150 + " " + "é" * 120),
            (f"nl{i}", "a\nb"), (f"ΟΔΟΣ{i}", "ΑΣ"), (f"\u0301k{i}", "v"), (f"\u212a{i}", "\u212b"),
            (f"name en{i}", "Foo"), (f"tiger:county{i}", "Alameda, CA"), (f"x=y{i}", "z"), (f"e{i}", "=;=")]


def _big_tagsets(seed: int = 34) -> list[Tagset]:
    """Tagsets of 600 to 1,500 tags drawn from :func:`_pool`, and of one kind each."""
    rng = random.Random(seed)
    out = [Tagset([rng.choice(_pool(i)) for i in range(n)]) for n in (600, 1100, 1500)]
    out += [Tagset([_pool(i)[kind] for i in range(700)]) for kind in range(len(_pool(0)))]
    return out


@pytest.fixture(scope="module")
def bundled(bundled_tagsets_path):
    return unique_tagsets_with_sources(bundled_tagsets_path)[0]


def _cut_reads_the_same(data: dict, texts: list[str], max_length: int) -> int:
    """Each text cut as the Embedder cuts it gives the whole text's token ids, truncation and
    dropped-tag count at ``max_length``, and every cut keeps more tokens than the encoder reads;
    returns how many texts were cut."""
    whole, short = _tokenizer(data), _tokenizer(data, max_length)
    cut = TextCut(whole, max_length)
    cuts = [cut(t) for t in texts]
    for t, c, a, b in zip(texts, cuts, short.encode_batch(texts), short.encode_batch(cuts)):
        assert (a.ids, bool(a.overflowing)) == (b.ids, bool(b.overflowing)), (t[:200], c[-200:])
    for t, c, full, kept in zip(texts, cuts, whole.encode_batch(texts), whole.encode_batch(cuts)):
        if c != t:
            assert t.startswith(c) and len(kept.ids) - 2 >= TAGS_PER_TOKEN * max_length - 1, c[-200:]
        if len(full.ids) > max_length:
            ends = tag_ends(t)
            assert (dropped_tags(ends, kept.offsets[max_length - 2][1])
                    == dropped_tags(ends, full.offsets[max_length - 2][1])), t[:200]
    return sum(c != t for t, c in zip(texts, cuts))


def test_only_the_greek_question_mark_normalises_into_the_characters_the_cut_looks_at():
    """The claim of the module docstring, on every code point, through the tokenizer's own NFC and
    Lowercase: no other character becomes one of ``\\s=;,:\\``, and those stay what they are."""
    white = {"\t", "\n", "\v", "\f", "\r", " ", "\x85", "\xa0", "\u1680", "\u2028", "\u2029", "\u202f", "\u205f",
             "\u3000", *map(chr, range(0x2000, 0x200B))}
    looked_at = white | set("=;,:\\")
    chars = [chr(c) for c in range(0x110000) if not 0xD800 <= c < 0xE000 and c != 1]
    images = normalizers.Sequence([normalizers.NFC(), normalizers.Lowercase()]).normalize_str("\x01".join(chars))
    odd = [(c, image) for c, image in zip(chars, images.split("\x01"))
           if (c in white and not set(image) <= white) or (c in looked_at - white and image != c)
           or (c not in looked_at and set(image) & looked_at)]
    assert odd == [("\u037e", ";")]


def test_the_cut_is_made_only_for_tokenizers_it_is_proven_for(untrained_model):
    both = {"tagbert", "sdtagnet"}
    assert {name: set(cut_formats(_tokenizer(data))) for name, data in VARIANTS.items()} == {
        **{name: both for name in VARIANTS}, "no SDTagNet steps": {"tagbert"}}
    assert cut_formats(Embedder(untrained_model).tokenizer) == both
    crossing = _variant(r"[^=]+=|[^\s]")  # a piece that runs over ";"
    normalised_special = copy.deepcopy(BASE_JSON)
    normalised_special["added_tokens"][4]["normalized"] = True
    bert_normaliser = copy.deepcopy(BASE_JSON)
    bert_normaliser["normalizer"] = {"type": "BertNormalizer", "clean_text": True, "handle_chinese_chars": True,
                                     "strip_accents": None, "lowercase": True}
    for data in (crossing, normalised_special, bert_normaliser, _variant(pre_token_pattern("classes", ["a=b;c"]))):
        assert cut_formats(_tokenizer(data)) == frozenset()
        assert TextCut(_tokenizer(data), 4)(";".join(f"k{i}=v" for i in range(100))).count(";") == 99


@pytest.mark.parametrize("name", list(VARIANTS))
@pytest.mark.parametrize("fmt", ["tagbert", "sdtagnet"])
def test_every_bundled_tagset_reads_the_same_cut(bundled, name, fmt):
    """Every bundled tagset on tagbert-base's tokenizer, every eighth on the other variants."""
    write = serialize if fmt == "tagbert" else serialize_sdtagnet
    texts = [write(t) for t in bundled[::1 if name == "tagbert-base" else 8]]
    data = VARIANTS[name]
    cut = {max_length: _cut_reads_the_same(data, texts, max_length) for max_length in (4, 12)}
    cuts_sdtagnet = fmt == "tagbert" or name != "no SDTagNet steps"
    assert (cut[4] > len(texts) // 6 and cut[12] > 5) if cuts_sdtagnet else cut == {4: 0, 12: 0}, cut


@pytest.mark.parametrize("name", list(VARIANTS))
def test_large_synthetic_tagsets_read_the_same_cut(name):
    tagsets = _big_tagsets()
    texts = [serialize(t) for t in tagsets] + [serialize_sdtagnet(t) for t in tagsets]
    texts.append(";".join(f"k{i}=v" for i in range(1000)) + ";x=[MASK]")  # a special token: kept whole
    for max_length in (256, 8):
        assert _cut_reads_the_same(VARIANTS[name], texts, max_length) >= len(tagsets)
    assert TextCut(_tokenizer(VARIANTS[name]), 8)(texts[-1]) == texts[-1]


def test_tag_ends_count_tags_as_the_parser_and_the_sdtagnet_steps_read_them():
    for ts in _big_tagsets()[:3] + [Tagset([("k\\", "v"), ("a", "b")])]:
        assert len(tag_ends(serialize(ts))) == len(ts)
    assert tag_ends("a=1;b=x;y;c\\;d=2") == [3, 9, 16]
    assert tag_ends("a: 1, b: x, y, tiger:county: z, c; d: 2, ") == [4, 13, 39]  # "b: x, y", "tiger:county: z, c; d: 2"
    assert tag_ends("highway=primary") == [15] and tag_ends("") == [0]


def _long_texts(bundled, limit: int) -> list[str]:
    texts = [write(t) for t in [*_big_tagsets()[:3], *sorted(bundled, key=len)[-3:]]
             for write in (serialize, serialize_sdtagnet)]
    assert sum(len(tag_ends(t)) > limit for t in texts) >= 5
    return texts


@pytest.mark.parametrize("model", ["tagbert-base", "untrained"])
def test_vectors_of_cut_texts_equal_those_of_whole_texts_on_onnx_and_torch(bundled, untrained_model, model):
    """tagbert-base reads 256 tokens, the untrained model 32 (its cut keeps 64 tags: the largest
    bundled tagsets are cut too). The encoders are given the whole texts for the reference."""
    folder = "tagbert-base" if model == "tagbert-base" else untrained_model
    onnx, torch = Embedder(folder), Embedder(folder, backend="torch")
    texts = _long_texts(bundled, TAGS_PER_TOKEN * onnx.max_length)
    assert sum(onnx.cut(t) != t for t in texts) >= 5 and sum(torch.cut(t) != t for t in texts) >= 5
    ours = onnx.embed_texts(texts, warn_truncation=False)
    np.testing.assert_allclose(ours, onnx.model.encode(texts), atol=1e-6)
    theirs = torch.embed_texts(texts, warn_truncation=False)
    np.testing.assert_allclose(theirs, torch.model.encode(texts, convert_to_numpy=True), atol=1e-6)
    np.testing.assert_allclose(ours, theirs, atol=1e-4)


def _longest_osm_tags(n: int, escaped: str = "\\=;") -> Tagset:
    """``n`` tags of OSM's longest keys and values, of characters tagbert's text escapes."""
    return Tagset([(f"{i:04d}" + escaped[i % len(escaped)] * (OSM_MAX_CHARS - 4), "\\" * OSM_MAX_CHARS)
                   for i in range(n)])


def test_no_valid_osm_tagset_reaches_the_bound():
    """Each tag of the longest keys and values, escaped, with its separator fits MAX_TAG_CHARS in
    both formats, so the 512 tags a cut keeps fit ``max_chars`` (and come within 1% of it). In
    SDTagNet's text a key holding ``=`` or ``;`` is no key to its steps (they join the tag to the
    one before), so there the keys hold backslashes."""
    tags, sdtagnet_tags = _longest_osm_tags(3 * TAGS_PER_TOKEN * 256), _longest_osm_tags(3 * TAGS_PER_TOKEN * 256, "\\")
    longest = max(len(serialize(Tagset([tag]))) + 1 for tag in tags.pairs)  # its ";"
    assert 2 * (2 * OSM_MAX_CHARS + 1) - 4 <= longest <= 2 * (2 * OSM_MAX_CHARS + 1) <= MAX_TAG_CHARS
    assert max(len(serialize_sdtagnet(Tagset([tag]))) for tag in tags.pairs) <= MAX_TAG_CHARS
    cut = TextCut(_tokenizer(BASE_JSON), 256)
    assert cut.max_chars == TAGS_PER_TOKEN * 256 * MAX_TAG_CHARS
    read = cut.read([serialize(tags), serialize_sdtagnet(sdtagnet_tags)])
    assert [len(tag_ends(r)) for r in read] == [cut.max_tags] * 2 and max(map(len, read)) <= cut.max_chars
    assert len(read[0]) > 0.99 * cut.max_chars and len(read[1]) > cut.max_chars / 2
    assert cut.read([serialize(Tagset(tags.pairs[:cut.max_tags]))]) == [read[0]]  # as many tags as a cut keeps: whole


@pytest.mark.parametrize("case", ["one value", "tags of 60 kB", "a special token", "another tokenizer"])
def test_a_text_longer_than_the_bound_is_refused_before_it_is_tokenized(case):
    """The bound holds on what is read: the cut of a text, or the whole text where it is not cut."""
    tok = None if case == "another tokenizer" else _tokenizer(BASE_JSON)
    cut = TextCut(tok, 8)
    long = {"one value": "a=" + "word " * 5000, "tags of 60 kB": ";".join(f"k{i}=" + "v" * 60_000 for i in range(20)),
            "a special token": ";".join(f"k{i}=v" for i in range(5000)) + ";x=[MASK]",
            "another tokenizer": ";".join(f"k{i}=v" for i in range(5000))}[case]
    fits = "a=" + "w" * (cut.max_chars - 2)
    assert cut.read(["a=b", fits]) == ["a=b", fits]
    with pytest.raises(TagParseError) as e:
        cut.read(["a=b", fits, long])
    assert str(e.value).startswith(f"tagset 3: {len(cut(long))} characters, more than the {cut.max_chars} that 16 tags ")
    assert "255 characters per key and per value" in str(e.value) and "\n" not in str(e.value)
