"""The Tagset type and its text format (rules in tagbert/tags.py's docstring)."""
from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tagbert.errors import TagbertError, TagParseError
from tagbert.tags import Tagset, parse, parse_json, serialize


# -- parse: the ordinary cases ----------------------------------------------------------------------
def test_simple():
    t = parse("highway=primary;lanes=2")
    assert dict(t) == {"highway": "primary", "lanes": "2"}
    assert list(t) == ["highway", "lanes"] and len(t) == 2 and t["lanes"] == "2"


def test_single_tag():
    assert dict(parse("building=yes")) == {"building": "yes"}


def test_whitespace_around_keys_and_values_is_stripped():
    assert parse("  lanes = 2 ; oneway=yes  ") == parse("lanes=2;oneway=yes")
    assert parse("\tname =\tFoo Bar \n") == Tagset({"name": "Foo Bar"})  # inner spaces kept


@pytest.mark.parametrize("text, tags", [
    ("a=1;", {"a": "1"}), ("a=1; ", {"a": "1"}), ("a=1;\n", {"a": "1"}),
    ("a=1;b=2;", {"a": "1", "b": "2"}),
])
def test_trailing_semicolon_is_ignored(text, tags):
    assert parse(text) == Tagset(tags)


def test_semicolon_inside_value_continues_it():
    t = parse("cuisine=pizza;burger;takeaway=yes")
    assert len(t) == 2
    assert t["cuisine"] == "pizza;burger" and t["takeaway"] == "yes"


def test_real_opening_hours_with_semicolons():
    text = "amenity=restaurant;opening_hours=We-Th 11:00-23:00;Fr 11:00-24:00; Sa 12:00-24:00"
    assert parse(text)["opening_hours"] == "We-Th 11:00-23:00;Fr 11:00-24:00; Sa 12:00-24:00"


def test_equals_inside_value_belongs_to_the_value():
    t = parse("url=http://a?b=c;x=1==2")
    assert t["url"] == "http://a?b=c" and t["x"] == "1==2"


@pytest.mark.parametrize("tags, text", [
    ({"a;b": "1"}, r"a\;b=1"),
    ({"a=b": "1"}, r"a\=b=1"),
    ({"a\\b": "1"}, r"a\\b=1"),
    ({"k": "x;y=z"}, r"k=x\;y=z"),
    ({"k": "x;"}, r"k=x\;"),
    ({"k": "x;;y"}, r"k=x\;;y"),
    ({"k": "a\\;b"}, r"k=a\\;b"),
    ({"k": "pizza;burger"}, "k=pizza;burger"),  # the common case is not escaped
    ({"k": "=x"}, "k==x"),
    # an '=' after several ';' escapes every ';' before it (regression: "a;b\;c=d" read as 2 tags)
    ({"k": "a;b;c=d"}, r"k=a\;b\;c=d"),
    ({"k": "a;b; ;c"}, r"k=a;b\; ;c"),
    ({"k": ";\\;="}, r"k=\;\\\;="),
])
def test_escaping_round_trips(tags, text):
    t = Tagset(tags)
    assert serialize(t) == text
    assert parse(text) == t and parse(serialize(t)) == t


def test_value_with_query_string_round_trips():
    t = Tagset({"website": "https://x.org/?p=1;q;r=2", "amenity": "cafe"})
    assert parse(serialize(t)) == t
    assert parse(t.to_text(sort=True)) == t


def test_escapes_in_typed_text():
    assert parse(r"a\;b=c\=d")["a;b"] == "c=d"
    assert parse(r"k=v\\") == Tagset({"k": "v\\"})
    assert parse(r"k=a\;b=c") == Tagset({"k": "a;b=c"})  # escaped ';' does not start a tag


@pytest.mark.parametrize("tags", [
    {"name": "Hämeenlinnanväylä", "name:sv": "Tavastehusleden", "öljy": "ääkköset"},
    {"name:zh": "北京市", "name:ja": "東京都", "name:ko": "서울"},
    {"amenity": "cafe", "note": "☕🍰 best", "🚲": "yes"},
    {"name:ar": "القاهرة", "name:ru": "Москва"},
])
def test_unicode_keys_and_values(tags):
    t = Tagset(tags)
    assert parse(serialize(t)) == t
    assert dict(parse(";".join(f"{k}={v}" for k, v in tags.items()))) == tags


# -- the Tagset value ---------------------------------------------------------------------------------
def test_equality_and_hash_ignore_order():
    a, b = parse("a=1;b=2;c=3"), parse("c=3;a=1;b=2")
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    assert list(a) == ["a", "b", "c"] and list(b) == ["c", "a", "b"]  # given order is kept
    assert a != parse("a=1;b=2") and a != parse("a=1;b=2;c=4")


def test_equality_with_mappings_and_other_types():
    assert parse("a=1;b=2") == {"b": "2", "a": "1"}
    assert parse("a=1") != {"a": "2"}
    assert parse("a=1") != "a=1" and parse("a=1") != [("a", "1")]


def test_canonical_form_is_sorted_by_key():
    t = parse("z=1;a=2;m=3")
    assert t.canonical == (("a", "2"), ("m", "3"), ("z", "1"))
    assert t.pairs == (("z", "1"), ("a", "2"), ("m", "3"))
    assert serialize(t, sort=True) == "a=2;m=3;z=1" and t.to_text() == "z=1;a=2;m=3"


def test_to_text_shuffles_but_round_trips():
    t = Tagset({f"k{i}": f"v;{i}" for i in range(12)})
    rng = random.Random(0)
    texts = {t.to_text(rng=rng) for _ in range(20)}
    assert len(texts) > 1  # the order changes
    assert all(parse(x) == t for x in texts)
    assert t.to_text(rng=random.Random(5)) == t.to_text(rng=random.Random(5))  # seeded


def test_tagset_is_immutable_mapping():
    t = parse("a=1")
    with pytest.raises(TypeError):
        t["a"] = "2"  # type: ignore[index]
    with pytest.raises(AttributeError):
        t.x = 1  # type: ignore[attr-defined]


def test_repr_and_subset():
    t = parse("highway=primary;name=X;lanes=2")
    assert repr(t) == "Tagset('highway=primary;name=X;lanes=2')"
    assert t.subset(lambda k: k != "name") == parse("highway=primary;lanes=2")
    assert list(t.subset(lambda k: k != "name")) == ["highway", "lanes"]


def test_coerce():
    t = parse("a=1")
    assert Tagset.coerce(t) is t
    assert Tagset.coerce("a=1") == t == Tagset.coerce({"a": "1"}) == Tagset.coerce([("a", "1")])
    with pytest.raises(TagParseError):
        Tagset.coerce("")


def test_from_osm_drops_empty_tags():
    t = Tagset.from_osm(["highway", "", "name", " ", "lanes ", "x"], ["primary", "v", "", "y", " 2", "  "])
    assert t == Tagset({"highway": "primary", "lanes": "2"})
    assert Tagset.from_osm([], []) == Tagset()


# -- JSON ---------------------------------------------------------------------------------------------
def test_parse_json_object_and_text():
    assert parse_json({"highway": "primary"}) == parse("highway=primary")
    expected = Tagset({"highway": "primary", "name": "a;b=c"})
    assert parse_json('{"highway": "primary", "name": "a;b=c"}') == expected


@pytest.mark.parametrize("obj", [
    '{"highway": ', "not json", '["highway", "primary"]', "42", '"a=1"', "null",
    ["highway", "primary"], 42, None, '{"a": 1}', {"a": None}, {"a": ""}, {"": "x"}, {" a": "x"},
])
def test_parse_json_errors(obj):
    with pytest.raises(TagParseError):
        parse_json(obj)


def test_malformed_json_message():
    with pytest.raises(TagParseError, match="malformed JSON.*line 1 column"):
        parse_json('{"a": ')


# -- errors ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text", [
    "",                 # empty
    "   ",              # whitespace only
    "\n\t",
    ";",                # nothing but a separator
    "highway",          # first part without '='
    "primary;highway=x",
    "=x",               # empty key
    " = x",
    "a=1;=2",
    "k=",               # empty value
    "k= ;a=1",
    "a=1;;b=2",         # empty part
    "a=1; ;b=2",
    ";a=1",
    "a=1;b=2;;",
    "a=1;a=2",          # one key twice, different values
    "a=1;b=2;a=3",
])
def test_parse_errors(text):
    with pytest.raises(TagParseError):
        parse(text)


@pytest.mark.parametrize("obj", [None, 1, b"a=1", ["a=1"], {"a": "1"}])
def test_parse_non_str_is_tag_parse_error(obj):
    with pytest.raises(TagParseError, match="must be str"):
        parse(obj)  # type: ignore[arg-type]


def test_duplicate_key_with_same_value_is_accepted():
    t = parse("a=1;b=2;a=1")
    assert t == parse("a=1;b=2") and len(t) == 2 and list(t) == ["a", "b"]


@pytest.mark.parametrize("pairs", [
    [("a", "1"), ("a", "2")], [("", "1")], [("a", "")], [(" a", "1")], [("a", "1 ")],
    [("a", 1)], [(1, "a")], [("a",)], ["ab"], [("a", "1", "2")],
])
def test_constructor_errors(pairs):
    with pytest.raises(TagParseError):
        Tagset(pairs)


def test_tag_parse_error_is_a_value_error_and_a_tagbert_error():
    with pytest.raises(ValueError):
        parse("")
    assert issubclass(TagParseError, TagbertError)


# -- property-based -----------------------------------------------------------------------------------
# text with the characters that matter to the format, plus arbitrary unicode (control chars too)
_special = st.sampled_from([";", "=", "\\", " ", "\t", "\n", "\r", "\x00", "\x1c", "\x85", "\u2028",
                            "\u3000", "a", "b", "ä", "北", "🚲", "\\;", "\\=", ";=", "=;"])
# no lone surrogates: they are not text, and parse refuses them with one line (test_hostile.py)
_chars = st.one_of(_special, st.characters(blacklist_categories=("Cs",)))
_text = st.lists(_chars, max_size=12).map("".join)
# mostly valid tags (stripped, non-empty), sometimes raw ones that the Tagset constructor
# rejects (surrounding whitespace, empty, one key twice with different values)
_valid = st.lists(_chars, min_size=1, max_size=12).map("".join).map(str.strip).filter(bool)
_good_pairs = st.lists(st.tuples(_valid, _valid), min_size=1, max_size=5)
_raw_pairs = st.lists(st.tuples(_text, _text), min_size=1, max_size=3)
_pairs = st.one_of(_good_pairs, _good_pairs, _good_pairs, _raw_pairs)

SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])


def _tagset(pairs) -> Tagset:
    try:
        t = Tagset(pairs)
    except TagParseError:
        assume(False)
    assume(len(t) > 0)
    return t


@SETTINGS
@given(_pairs)
def test_round_trip_property(pairs):
    t = _tagset(pairs)
    text = serialize(t)
    back = parse(text)
    assert back == t
    assert back.pairs == t.pairs  # order is kept too
    assert parse(serialize(t, sort=True)) == t
    assert serialize(back) == text
    unchecked = Tagset.from_valid_pairs(t.pairs)  # the sampler's constructor: the same tagset
    assert unchecked.pairs == t.pairs and unchecked.canonical == t.canonical and hash(unchecked) == hash(t)
    assert serialize(unchecked) == text and dict(unchecked) == dict(t)


@SETTINGS
@given(_pairs, st.integers(0, 2**32))
def test_round_trip_shuffled_property(pairs, seed):
    t = _tagset(pairs)
    assert parse(t.to_text(rng=random.Random(seed))) == t


@SETTINGS
@given(st.one_of(_text, st.text()))
def test_parse_never_raises_anything_but_tag_parse_error(text):
    try:
        t = parse(text)
    except TagParseError:
        return
    assert isinstance(t, Tagset) and len(t) > 0
    assert parse(serialize(t)) == t  # whatever parses is canonical after one round


# -- the fast splitter is the character loop it replaced (#34) ------------------------------------------
def _loop_split(text: str, sep: str, maxsplit: int = -1) -> list[str]:
    """split_unescaped as it was: one character at a time (seconds for a 100,000-tag text)."""
    parts, cur, i, n = [], [], 0, len(text)
    while i < n:
        c = text[i]
        if c == "\\" and i + 1 < n:
            cur.append(text[i : i + 2])
            i += 2
            continue
        if c == sep and (maxsplit < 0 or len(parts) < maxsplit):
            parts.append("".join(cur))
            cur = []
        else:
            cur.append(c)
        i += 1
    parts.append("".join(cur))
    return parts


def _loop_unescape(text: str) -> str:
    out, i, n = [], 0, len(text)
    while i < n:
        if text[i] == "\\" and i + 1 < n:
            out.append(text[i + 1])
            i += 2
        else:
            out.append(text[i])
            i += 1
    return "".join(out)


_TRICKY = ["", ";", "\\", "\\\\", "a\\", "a\\\\", "\\;", "\\\\;", "\\\\\\;", ";;", "a;b\\;c;", "k\\=v=w;x=y\\",
           "a=b\\\\;c=d", "\\\n;\\\\\n", "=;=\\=;\\", "x=1;\\", "é\\é;北\\;🚲", "a=b;c\\"]


@pytest.mark.parametrize("text", _TRICKY)
def test_split_unescaped_equals_the_character_loop_on_tricky_text(text):
    from tagbert.tags import _unescape, split_unescaped

    for sep in (";", "=", "\\"):
        for maxsplit in (-1, 0, 1, 2):
            assert split_unescaped(text, sep, maxsplit) == _loop_split(text, sep, maxsplit), (text, sep, maxsplit)
    assert _unescape(text) == _loop_unescape(text)


@SETTINGS
@given(st.one_of(_text, st.text()), st.sampled_from([";", "="]), st.integers(-1, 3))
def test_split_unescaped_equals_the_character_loop(text, sep, maxsplit):
    from tagbert.tags import _unescape, split_unescaped

    assert split_unescaped(text, sep, maxsplit) == _loop_split(text, sep, maxsplit)
    assert _unescape(text) == _loop_unescape(text)


def _escape_value_prepending(value: str) -> str:
    """The value escaping as written before it was linear: strings prepended from the right."""
    if "\\" not in value and ";" not in value:
        return value
    segments = value.replace("\\", "\\\\").split(";")
    tail, rest = segments[-1], ""
    for seg in reversed(segments[:-1]):
        if "=" in tail or not tail.strip():
            tail = seg + "\\;" + tail
        else:
            rest = ";" + tail + rest
            tail = seg
    return tail + rest


def test_value_escaping_is_the_prepending_one_and_linear():
    """_escape_value gives what the quadratic original gave, on every mix of ';', '=', blanks and
    backslashes, and a value of 400,000 ';' (4.7 s before) parses back to itself."""
    from tagbert.tags import _escape_value

    rng = random.Random(0)
    alphabet = [";", ";", "=", " ", "\\", "a", "b", "\t"]
    for _ in range(20000):
        value = "".join(rng.choice(alphabet) for _ in range(rng.randint(1, 14)))
        assert _escape_value(value) == _escape_value_prepending(value), repr(value)
    for value in (";", ";;", "a;", ";a", "a;b=c", "a; ;b", "x=1;y", " ; ", "a\\;b"):
        assert _escape_value(value) == _escape_value_prepending(value), repr(value)
    big = ";".join(["x"] * 400_000)
    assert parse(serialize({"a": big})).pairs == (("a", big),)
