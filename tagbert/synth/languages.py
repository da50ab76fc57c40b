"""The languages of generated names: how each of the 24 languages makes words (syllable
inventories, stems, Han characters with readings, kana, Hangul composed from jamo, Vietnamese
syllables with tones) and the templates that pour them into names, each with its Latin
transcription."""
from __future__ import annotations

import random
import re
import unicodedata
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import lru_cache

from .random_values import cap, iso_date, slug, tidy
from .scripts import RENDERERS
from .tables import (GROUPS, JA, JA_TEMPLATES, KANA_ROWS, KO_FINAL, KO_FINAL_USED, KO_INITIAL, KO_MEDIAL,
                     KO_MEDIAL_USED, KO_TEMPLATES, LATIN, ROMAJI, SYLLABIC, VI_ONSETS, VI_RHYMES, VI_TEMPLATES,
                     VI_TONES, ZH, ZH_TEMPLATES)

# Katakana moras with their romaji, from the consonant rows (romaji exceptions applied).
_KANA = tuple((k, ROMAJI.get(c + v, c + v)) for c, row in KANA_ROWS for k, v in zip(row, "aiueo") if k != "・")

Word = tuple[str, str]  # (native text, Latin transcription)


def _split(text: str) -> list[str]:
    return [t.replace("_", " ") if t != "-" else "" for t in text.split()]


@dataclass(frozen=True)
class _Lang:
    """One language: how to make words and which templates turn them into names."""

    code: str
    latin_script: bool
    word: Callable[[random.Random], Word]       # a word, real stems included
    coined: Callable[[random.Random], Word]     # a made-up word (surnames, brands)
    compound: Callable[[random.Random], Word]   # a place-like word ("Ashford", "Lindendorf")
    templates: Mapping[str, tuple[tuple[str, str], ...]]
    sep: str = " "                              # between given and family name

    def fill(self, rng: random.Random, native: str, english: str) -> Word:
        """Fill a template pair; only the fields it uses are drawn, in a fixed order."""
        fields: dict[str, Word] = {}
        for f in _fields(native + english):
            if f in ("w", "k", "x"):
                fields[f] = {"w": self.word, "k": self.coined, "x": self.compound}[f](rng)
            elif f in ("p", "ph"):
                given, family = self.coined(rng), self.coined(rng)
                join = self.sep if f == "p" else "-"
                fields[f] = (given[0] + join + family[0], given[1] + ("-" if f == "ph" else " ") + family[1])
            elif f in ("y", "z"):  # a year, and a later one ("{p} {y}–{z}")
                if "y" not in fields:
                    year = rng.randint(1850, 2010)
                    fields["y"], fields["z"] = (str(year),) * 2, (str(year + rng.randint(1, 80)),) * 2
            else:
                value = {"n": lambda: str(rng.randint(1, 120)), "d": lambda: iso_date(rng),
                         "c": lambda: str(rng.randint(10_000_000, 150_000_000))}[f]()
                fields[f] = (value, value)
        return (tidy(native.format(**{k: v[0] for k, v in fields.items()})),
                tidy(english.format(**{k: v[1] for k, v in fields.items()})))

    def name(self, rng: random.Random, group: str) -> Word:
        return self.fill(rng, *rng.choice(self.templates[group]))


@lru_cache(maxsize=None)
def _fields(template: str) -> tuple[str, ...]:
    """The fields of a template, each once, in order of appearance."""
    return tuple(dict.fromkeys(re.findall(r"\{(\w+)\}", template)))


def _templates(groups: tuple[str, ...]) -> dict[str, tuple[tuple[str, str], ...]]:
    def pair(t: str) -> tuple[str, str]:
        native, _, english = t.partition("=")
        return native, english or native
    return {g: tuple(pair(t) for t in text.split("|")) for g, text in zip(GROUPS, groups)}


def _latin_lang(code, onsets, vowels, codas, stems, suffixes, groups) -> _Lang:
    on, vo, co, st, su = _split(onsets), _split(vowels), _split(codas), _split(stems), _split(suffixes)

    def coined(rng):
        n = rng.randint(2, 3)  # consonant clusters mostly at the end keep the words pronounceable
        w = cap("".join(rng.choice(on) + rng.choice(vo)
                         + (rng.choice(co) if rng.random() < (0.4 if i == n - 1 else 0.1) else "") for i in range(n)))
        return w, w

    def word(rng):
        if rng.random() < 0.25:
            s = rng.choice(st)
            return s, s
        return coined(rng)

    def compound(rng):
        w = (rng.choice(st) if rng.random() < 0.3 else coined(rng)[0]) + rng.choice(su)
        return w, w
    return _Lang(code, True, word, coined, compound, _templates(groups))


def _syllabic_lang(code, script, cons, vowels, codas, syllables, groups) -> _Lang:
    C, V, K, render = cons.split(), vowels.split(), codas.split(), RENDERERS[script]

    def coined(rng):
        n = rng.randint(*syllables)
        sylls = [("" if i == 0 and rng.random() < 0.15 else rng.choice(C), rng.choice(V),
                  rng.choice(K) if rng.random() < (0.4 if i == n - 1 else 0.2) else "") for i in range(n)]
        native = render(sylls)
        # Cyrillic, Greek and Armenian names are capitalised; Georgian upper case (Mtavruli) is not
        # used in running text, and the other scripts have no case.
        return (cap(native) if script in ("cyrl", "grek", "armn") else native,
                cap("".join(o + v + c for o, v, c in sylls)))
    return _Lang(code, False, coined, coined, coined, _templates(groups))


def _han_lang(code, table, groups, extra=None) -> _Lang:
    chars = [(t[0], t[1:]) for t in table.split()]

    def word(rng):
        picked = [rng.choice(chars) for _ in range(rng.choice((1, 2, 2, 2, 3)))]
        return "".join(c for c, _ in picked), cap("".join(r for _, r in picked))
    return _Lang(code, False, word, extra or word, word, _templates(groups), sep="")


def _katakana(rng: random.Random) -> Word:
    moras = [rng.choice(_KANA) for _ in range(rng.randint(2, 4))]
    if rng.random() < 0.2:
        moras.insert(rng.randint(1, len(moras)), ("ン", "n"))
    kana = "".join(k for k, _ in moras)
    if rng.random() < 0.15:  # hiragana: the same moras 0x60 code points lower
        kana = "".join(chr(ord(c) - 0x60) for c in kana)
    return kana, cap("".join(r for _, r in moras))


def _hangul(rng: random.Random) -> Word:
    text, latin = [], []
    for _ in range(rng.choice((1, 2, 2, 2, 3))):
        i, m, f = rng.randrange(19), rng.choice(KO_MEDIAL_USED), rng.choice(KO_FINAL_USED)
        text.append(chr(0xAC00 + (i * 21 + m) * 28 + f))
        latin.append(KO_INITIAL[i].strip("-") + KO_MEDIAL[m] + KO_FINAL[f])
    return "".join(text), cap("".join(latin))


def _vi_syllable(rng: random.Random) -> str:
    onset, rhyme = rng.choice(VI_ONSETS), rng.choice(VI_RHYMES)
    if onset == "c" and rhyme[0] in "eêi":
        onset = "k"
    tone = rng.choice(("\u0301", "\u0323") if rhyme[-1] in "ct" else VI_TONES)
    return cap(unicodedata.normalize("NFC", onset + rhyme.replace("*", tone)))


def _vi_words(lo: int, hi: int):
    def make(rng):
        text = " ".join(_vi_syllable(rng) for _ in range(rng.randint(lo, hi)))
        return text, slug(text, " ").title()
    return make


def _build_langs() -> dict[str, _Lang]:
    langs = {code: _latin_lang(code, *spec) for code, spec in LATIN.items()}
    langs |= {code: _syllabic_lang(code, *spec) for code, spec in SYLLABIC.items()}
    langs["zh"] = _han_lang("zh", ZH, ZH_TEMPLATES)
    langs["ja"] = _han_lang("ja", JA, JA_TEMPLATES, extra=_katakana)
    langs["ko"] = _Lang("ko", False, _hangul, _hangul, _hangul, _templates(KO_TEMPLATES), "")
    langs["vi"] = _Lang("vi", True, _vi_words(2, 2), _vi_words(1, 2), _vi_words(2, 2), _templates(VI_TEMPLATES))
    return langs


LANGS = _build_langs()
"""Every language of generated names by code (``en``, ``ru``, ``zh`` ...)."""
