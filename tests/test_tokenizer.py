import json
import random

import pytest

from tagbert.config import TokenizerConfig
from tagbert.errors import ConfigError, InputError
from tagbert.tags import serialize
from tagbert.data.pretokenize import class_tag_tokens, respell_rare_class_tags
from tagbert.data.tokenizer import (SPECIAL_TOKENS, build_tokenizer_model, load_tokenizer, train_tokenizer,
                                    unique_tagsets_with_sources)
from tagbert.data.wordpiece import train_wordpiece, word_counts

from ._data import bundled_tagsets


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    tagsets = bundled_tagsets(tmp_path_factory)
    out = tmp_path_factory.mktemp("tok") / "tokenizer"
    report = train_tokenizer(tagsets, out, TokenizerConfig(vocab_size=2000))
    return tagsets, out, report


def test_pre_tokenizer_keeps_keys_whole_and_separators_apart():
    pieces = [p for p, _ in build_tokenizer_model().pre_tokenizer.pre_tokenize_str(
        "highway=primary;lanes=2;maxspeed=fi:urban;cuisine=pizza;burger")]
    assert pieces == ["highway=", "primary", ";", "lanes=", "2", ";", "maxspeed=", "fi", ":", "urban",
                      ";", "cuisine=", "pizza", ";", "burger"]


def test_whole_tags_pre_tokenizer_binds_values_to_keys():
    text = "highway=primary;lanes=2;maxspeed=30 mph;oneway=yes;width=3.5;name=Main Street;cuisine=pizza;burger"
    numbers = [p for p, _ in build_tokenizer_model("numbers").pre_tokenizer.pre_tokenize_str(text)]
    assert numbers == ["highway=", "primary", ";", "lanes=2", ";", "maxspeed=", "30", "mph", ";", "oneway=yes",
                       ";", "width=3.5", ";", "name=", "Main", "Street", ";", "cuisine=", "pizza", ";", "burger"]
    every = [p for p, _ in build_tokenizer_model("all").pre_tokenizer.pre_tokenize_str(text)]
    assert every[:7] == ["highway=primary", ";", "lanes=2", ";", "maxspeed=", "30", "mph"]
    assert "cuisine=pizza" in every and "name=" in every  # a value with a space stays split


def test_numbers_tokenizer_has_whole_number_tags_and_spells_unseen_ones(tmp_path, bundled_tagsets_path):
    out = tmp_path / "tok"
    train_tokenizer(bundled_tagsets_path, out, TokenizerConfig(vocab_size=3000, whole_tags="numbers"))
    tok = load_tokenizer(out)
    assert tok.tokenize("highway=primary;lanes=2;oneway=yes") == ["highway=", "primary", ";", "lanes=2", ";",
                                                                  "oneway=yes"]
    unseen = tok.tokenize("lanes=97")  # a number never seen with its key: key plus pieces, no [UNK]
    assert unseen[0] == "lanes=" and "[UNK]" not in unseen and len(unseen) >= 2
    assert json.loads((out / "tagbert_tokenizer.json").read_text())["config"]["whole_tags"] == "numbers"


def test_classes_pre_tokenizer_binds_class_values_only():
    text = ("highway=primary;lanes=2;amenity=restaurant;cuisine=thai;name=Thai Palace;surface=paving_stones;"
            "shop=books;cuisine=pizza\\;burger;craft=x y")
    pieces = [p for p, _ in build_tokenizer_model("classes").pre_tokenizer.pre_tokenize_str(text)]
    assert pieces == ["highway=", "primary", ";", "lanes=2", ";", "amenity=restaurant", ";", "cuisine=thai", ";",
                      "name=", "Thai", "Palace", ";", "surface=paving_stones", ";", "shop=books", ";",
                      "cuisine=", "pizza", "\\", ";", "burger", ";", "craft=", "x", "y"]


def test_classes_tokenizer_has_whole_class_tags(tmp_path, bundled_tagsets_path):
    out = tmp_path / "tok"
    train_tokenizer(bundled_tagsets_path, out, TokenizerConfig(vocab_size=3000, whole_tags="classes"))
    tok = load_tokenizer(out)
    assert tok.tokenize("amenity=parking;lanes=2;highway=primary") == ["amenity=parking", ";", "lanes=2", ";",
                                                                       "highway=", "primary"]
    vocab = tok.get_vocab()
    assert len(vocab) <= 3000
    counts = {"shop=books": 25, "amenity=bar": 20, "cuisine=thai": 19, "name=x": 99, "lanes=2": 99,
              "highway=primary": 99}
    assert class_tag_tokens(counts, 20) == ["shop=books", "amenity=bar"]   # class keys only, not highway
    texts = [serialize(ts) for ts in unique_tagsets_with_sources(bundled_tagsets_path)[0]]
    frequent = class_tag_tokens(word_counts(build_tokenizer_model("classes"), texts), 40)
    assert len(frequent) > 20 and all(w in vocab for w in frequent)   # 95% of the texts train it
    unseen = tok.tokenize("shop=zzyzxq")  # a value never seen: key plus pieces, no [UNK]
    assert unseen[0] == "shop=" and "[UNK]" not in unseen and len(unseen) >= 2
    # a rare class tag is the key plus the word pieces its value shares with other tags, as numbers
    # spells it, never ## continuation pieces of one word
    rare = "amenity=parking_centre"
    assert rare not in vocab
    numbers = load_tokenizer(out)   # the same vocabulary through the numbers pre-tokeniser
    numbers.backend_tokenizer.pre_tokenizer = build_tokenizer_model("numbers").pre_tokenizer
    assert tok.tokenize(rare) == numbers.tokenize(rare)
    assert tok.tokenize(rare)[0] == "amenity=" and "parking" in tok.tokenize(rare)
    with pytest.raises(ConfigError, match="tokenizer.whole_tags"):
        TokenizerConfig(whole_tags="words")


def test_classes_pre_tokenizer_keeps_listed_class_tags_whole_only():
    listed = build_tokenizer_model("classes", ["amenity=restaurant", "shop=books", "shop=e-bikes"])
    text = "amenity=restaurant;shop=bookshop;shop=books;shop=e-bikes;cuisine=thai;lanes=2;amenity=conference_centre"
    assert [p for p, _ in listed.pre_tokenizer.pre_tokenize_str(text)] == [
        "amenity=restaurant", ";", "shop=", "bookshop", ";", "shop=books", ";", "shop=e-bikes", ";", "cuisine=",
        "thai", ";", "lanes=2", ";", "amenity=", "conference", "_", "centre"]
    none_listed = build_tokenizer_model("classes", [])
    assert ([p for p, _ in none_listed.pre_tokenizer.pre_tokenize_str(text)]
            == [p for p, _ in build_tokenizer_model("numbers").pre_tokenizer.pre_tokenize_str(text)])
    # the counts of the final pre-tokeniser, from those counted with every class tag whole
    counts = {"amenity=conference_centre": 3, "shop=books": 30, "amenity=": 2, "name=": 5, "centre": 1}
    assert respell_rare_class_tags(counts, ["shop=books"]) == {
        "shop=books": 30, "amenity=": 5, "conference": 3, "_": 3, "centre": 4, "name=": 5}


def test_report_measures_heldout_unk_rate_and_length(trained):
    _, out, report = trained
    assert report["heldout_tagsets"] > 0 and report["train_tagsets"] > 10 * report["heldout_tagsets"]
    assert 0.0 <= report["unk_rate"] < 0.01  # real held-out tags are almost all covered
    assert 5 < report["mean_tokens_per_tagset"] < 100
    assert report["p50_tokens"] <= report["p95_tokens"] <= report["max_tokens"]
    saved = json.loads((out / "tagbert_tokenizer.json").read_text())
    assert saved["report"]["unk_rate"] == report["unk_rate"]


def test_autotokenizer_loads_and_tokenizes_tags(trained):
    from transformers import AutoTokenizer

    _, out, _ = trained
    tok = AutoTokenizer.from_pretrained(str(out))
    assert tok.vocab_size == 2000
    ids = tok("Lanes=2;oneway=yes")["input_ids"]
    assert ids[0] == tok.cls_token_id and ids[-1] == tok.sep_token_id
    assert tok.unk_token_id not in ids
    # case folding: keys typed in capitals are the same tokens
    assert ids == tok("lanes=2;oneway=yes")["input_ids"]
    # lanes=2 and lanes=3 differ in exactly one token
    a, b = tok("lanes=2")["input_ids"], tok("lanes=3")["input_ids"]
    assert len(a) == len(b) and sum(x != y for x, y in zip(a, b)) == 1
    assert load_tokenizer(out).vocab_size == tok.vocab_size


def test_sentence_transformers_transformer_module_loads_tokenizer(trained):
    from sentence_transformers.sentence_transformer.modules import Transformer  # noqa: F401
    from transformers import AutoTokenizer, BertConfig, BertModel

    _, out, _ = trained
    tok = AutoTokenizer.from_pretrained(str(out))
    model = BertModel(BertConfig(vocab_size=tok.vocab_size, hidden_size=16, num_hidden_layers=1,
                                 num_attention_heads=2, intermediate_size=32))
    batch = tok(["highway=primary", "lanes=2;oneway=yes"], padding=True, return_tensors="pt")
    assert model(**batch).last_hidden_state.shape[:2] == batch["input_ids"].shape


def test_same_seed_same_tokenizer_bytes(trained, tmp_path):
    """In one process; tests/test_determinism.py checks two processes at the default 8,000."""
    tagsets, out, _ = trained
    again = tmp_path / "again"
    train_tokenizer(tagsets, again, TokenizerConfig(vocab_size=2000))
    assert (again / "tokenizer.json").read_bytes() == (out / "tokenizer.json").read_bytes()


def test_bad_inputs(tmp_path, trained):
    tagsets, _, _ = trained
    with pytest.raises(InputError):
        train_tokenizer(tmp_path / "missing.parquet", tmp_path / "t")
    with pytest.raises(ConfigError, match="tokenizer.vocab_size: must be at least 55"):
        TokenizerConfig(vocab_size=10)  # checked where the config is built, before any work
    with pytest.raises(InputError):
        load_tokenizer(tmp_path)
    assert not (tmp_path / "t").exists()


# -- the trainer on corpora small enough to follow by hand ------------------------------------------
def _train(counts, vocab_size=100, min_frequency=0):
    vocab = train_wordpiece(counts, vocab_size, min_frequency=min_frequency, special_tokens=["[UNK]"])
    assert len(vocab) == len(set(vocab))
    return vocab


def test_trainer_alphabet_then_most_frequent_merges():
    # alphabet: every character bare (sorted), then the ## form of each character seen after the
    # first position (sorted). Pairs: (a, ##b) 5+2, (##b, ##c) 2, (c, ##b) 1
    vocab = _train({"ab": 5, "abc": 2, "cb": 1}, min_frequency=2)
    assert vocab[:7] == ["[UNK]", "a", "b", "c", "##b", "##c", "ab"]
    # then (ab, ##c) 2 -> "abc"; (c, ##b) 1 is below min_frequency
    assert vocab[7:] == ["abc"]
    assert _train({"ab": 5, "abc": 2, "cb": 1}, min_frequency=1)[6:] == ["ab", "abc", "cb"]


def test_trainer_breaks_ties_by_token_ids():
    # ids: [UNK] 0, a 1, b 2, z 3, ##a 4, ##b 5. All three pairs occur twice:
    # (b, ##a) = (2, 4) < (z, ##a) = (3, 4) < (##a, ##b) = (4, 5)
    vocab = _train({"ba": 2, "zab": 2})
    assert vocab[:6] == ["[UNK]", "a", "b", "z", "##a", "##b"]
    # "ba"; then "za", after which zab is (za, ##b) and (##a, ##b) is gone; then "zab".
    # (A string order would merge (##a, ##b) first, as "#" sorts before letters.)
    assert vocab[6:] == ["ba", "za", "zab"]
    # ids number tokens in the order they entered the vocabulary, merges after the alphabet
    vocab = _train({"abx": 1, "ab": 2, "cd": 1, "xcd": 1})
    assert vocab[:10] == ["[UNK]", "a", "b", "c", "d", "x", "##b", "##c", "##d", "##x"]
    # (a, ##b) occurs 3 times: "ab" (id 10). Then all pairs occur once:
    # (c, ##d) = (3, 8) < (x, ##c) = (5, 7) < (##c, ##d) = (7, 8) < (ab, ##x) = (10, 9):
    # "cd", then "xc" (xcd becomes xc ##d, so (##c, ##d) is gone and (xc, ##d) = (12, 8) appears),
    # then "abx" before "xcd": the older left token wins although ##d is older than ##x
    assert vocab[10:] == ["ab", "cd", "xc", "abx", "xcd"]


def test_trainer_stops_at_min_frequency():
    assert _train({"ab": 3, "cd": 1}, min_frequency=2)[7:] == ["ab"]
    assert _train({"ab": 3, "cd": 1}, min_frequency=4)[7:] == []
    assert _train({"ab": 3, "cd": 1}, min_frequency=1)[7:] == ["ab", "cd"]


def test_trainer_stops_at_vocab_size_but_keeps_the_whole_alphabet():
    # [UNK] a b c ##b ##c: 6 tokens; (a, ##b) and (##b, ##c) tie at 3, ids (1, 4) < (4, 5)
    assert _train({"abc": 3}, vocab_size=7) == ["[UNK]", "a", "b", "c", "##b", "##c", "ab"]
    assert _train({"abc": 3}, vocab_size=8)[6:] == ["ab", "abc"]
    assert _train({"abc": 3}, vocab_size=100)[6:] == ["ab", "abc"]  # no pairs left
    # a vocabulary smaller than the alphabet: no merges, but no character dropped either
    assert _train({"abc": 3}, vocab_size=3) == ["[UNK]", "a", "b", "c", "##b", "##c"]


def test_trainer_word_of_one_character():
    # "a" alone contributes no pair: (a, ##b) occurs once, below min_frequency 2.
    # b is in the alphabet bare although only seen after the first position
    assert _train({"a": 5, "ab": 1}, min_frequency=2) == ["[UNK]", "a", "b", "##b"]
    assert _train({"a": 5}) == ["[UNK]", "a"]


def test_trainer_merges_left_to_right_without_overlap():
    # a ##a ##a ##a: (##a, ##a) occurs twice, (a, ##a) once. Merging gives a ##aa ##a (not a ##a
    # ##aa, and not three ##aa): then (a, ##aa) = (1, 3) and (##aa, ##a) = (3, 2) tie at 1
    assert _train({"aaaa": 1}) == ["[UNK]", "a", "##a", "##aa", "aaa", "aaaa"]


def test_trainer_pairs_spelling_an_existing_token_add_nothing():
    # word "##b": '#' bare, then '#' and 'b' continued: # ### ##b. Merging (#, ###) spells "##",
    # and then (##, ##b) spells "##b", already the continued b: the vocabulary does not grow
    vocab = _train({"##b": 1, "ab": 1})
    assert vocab == ["[UNK]", "#", "a", "b", "###", "##b", "##", "ab"]


def _naive_wordpiece(counts, vocab_size, min_frequency):
    """The same rules with a full recount per merge: the reference for the incremental trainer."""
    vocab = ["[UNK]"] + sorted({c for w in counts for c in w}) + sorted({"##" + c for w in counts for c in w[1:]})
    ids = {t: i for i, t in enumerate(vocab)}
    words = {w: [ids[w[0]]] + [ids["##" + c] for c in w[1:]] for w in counts}
    while len(vocab) < vocab_size:
        pairs = {}
        for w, symbols in words.items():
            for pair in zip(symbols, symbols[1:]):
                pairs[pair] = pairs.get(pair, 0) + counts[w]
        if not pairs:
            break
        (a, b), n = min(pairs.items(), key=lambda kv: (-kv[1], kv[0]))
        if n < min_frequency:
            break
        token = vocab[a] + vocab[b][2:]
        if token not in ids:
            ids[token] = len(vocab)
            vocab.append(token)
        for w, symbols in words.items():
            out, i = [], 0
            while i < len(symbols):
                if i + 1 < len(symbols) and symbols[i] == a and symbols[i + 1] == b:
                    out.append(ids[token])
                    i += 2
                else:
                    out.append(symbols[i])
                    i += 1
            words[w] = out
    return vocab


@pytest.mark.parametrize("seed", range(20))
def test_trainer_matches_a_full_recount_on_random_corpora(seed):
    rng = random.Random(seed)
    counts = {}
    for _ in range(rng.randint(1, 40)):
        word = "".join(rng.choice("aab#c") for _ in range(rng.randint(1, 9)))
        counts[word] = counts.get(word, 0) + rng.randint(1, 5)
    vocab_size, min_frequency = rng.randint(5, 80), rng.randint(0, 3)
    assert _train(counts, vocab_size, min_frequency) == _naive_wordpiece(counts, vocab_size, min_frequency)


def test_word_counts_use_the_tokenizers_normaliser_and_pre_tokeniser():
    counts = word_counts(build_tokenizer_model(), ["Highway=Primary;lanes=2", "highway=primary"])
    assert counts == {"highway=": 2, "primary": 2, ";": 1, "lanes=": 1, "2": 1}


def test_trainer_progress_bar(capsys):
    vocab = train_wordpiece({"abc": 3}, 100, special_tokens=SPECIAL_TOKENS, progress=True)
    assert vocab[:5] == SPECIAL_TOKENS and vocab[-1] == "abc"
    assert "WordPiece merges" in capsys.readouterr().err
