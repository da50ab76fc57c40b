"""Script renderers: the Latin syllables of a syllable language written in its own script
(Cyrillic, Greek, Georgian, Armenian, Arabic, Hebrew, Devanagari, Bengali, Thai, Ethiopic), with the
letters of ``resources/irrelevant/scripts.json``."""
from __future__ import annotations

from collections.abc import Callable

from .tables import ABUGIDAS, SCRIPTS

# Script renderers for the syllable languages: consonant and vowel letters per script.
_CYRL_C, _CYRL_V, _CYRL_YV = (SCRIPTS["cyrl"][t] for t in ("consonants", "vowels", "iotated"))
_GREK_C, _GREK_V = SCRIPTS["grek"]["consonants"], SCRIPTS["grek"]["vowels"]
_GEOR_C, _GEOR_V = SCRIPTS["geor"]["consonants"], SCRIPTS["geor"]["vowels"]
_ARMN_C, _ARMN_V = SCRIPTS["armn"]["consonants"], SCRIPTS["armn"]["vowels"]
_ARAB_C, _ARAB_V, _ARAB_INITIAL = (SCRIPTS["arab"][t] for t in ("consonants", "vowels", "initial"))
_HEBR_C, _HEBR_FINAL, _HEBR_INITIAL = (SCRIPTS["hebr"][t] for t in ("consonants", "final", "initial"))
_DEVA, _BENG = ABUGIDAS["deva"], ABUGIDAS["beng"]
_THAI_C, _THAI_FINAL = SCRIPTS["thai"]["consonants"], SCRIPTS["thai"]["final"]
# Ethiopic is a syllabary laid out arithmetically: base + vowel order (ä u i a e ə o).
_ETHI_BASE, _ETHI_ORDER = SCRIPTS["ethi"]["base"], SCRIPTS["ethi"]["order"]

Syllable = tuple[str, str, str]  # onset, vowel, coda (Latin letters; '' where absent)


def _render_cyrl(sylls: list[Syllable]) -> str:
    out = []
    for i, (o, v, c) in enumerate(sylls):
        if o == "y":
            out.append(_CYRL_YV[v])
        else:
            out.append(_CYRL_C.get(o, "") + ("э" if i == 0 and not o and v == "e" else _CYRL_V[v]))
        out.append(_CYRL_C.get(c, ""))
    return "".join(out)


def _render_grek(sylls: list[Syllable]) -> str:
    stress = max(0, len(sylls) - 2)  # Greek words are written with their (here penultimate) stress
    text = "".join(_GREK_C.get(o, "") + _GREK_V[v][i == stress] + _GREK_C.get(c, "")
                   for i, (o, v, c) in enumerate(sylls))
    return text[:-1] + "ς" if text.endswith("σ") else text


def _render_alphabet(cons: dict, vowels: dict, initial: dict):
    def render(sylls: list[Syllable]) -> str:
        return "".join(cons.get(o, "") + (initial.get(v, vowels[v]) if i == 0 and not o else vowels[v])
                       + cons.get(c, "") for i, (o, v, c) in enumerate(sylls))
    return render


def _render_arab(sylls: list[Syllable]) -> str:
    # An abjad: short vowels are unwritten; a long-vowel letter stands for i/u and for open 'a'.
    out = []
    for o, v, c in sylls:
        if not o:
            out.append(_ARAB_INITIAL[v])
        else:
            out.append(_ARAB_C[o] + ("" if v == "a" and c else _ARAB_V[v]))
        out.append(_ARAB_C.get(c, ""))
    return "".join(out)


def _render_hebr(sylls: list[Syllable]) -> str:
    out = []
    for i, (o, v, c) in enumerate(sylls):
        if not o:
            out.append(_HEBR_INITIAL[v])
        else:
            out.append(_HEBR_C[o] + {"i": "י", "o": "ו", "u": "ו"}.get(v, "ה" if i == len(sylls) - 1 and not c else ""))
        out.append(_HEBR_C.get(c, ""))
    text = "".join(out)
    return text[:-1] + _HEBR_FINAL.get(text[-1], text[-1])


def _render_abugida(table):
    cons, signs, independent, anusvara, virama = table

    def render(sylls: list[Syllable]) -> str:
        out, last = [], len(sylls) - 1
        for i, (o, v, c) in enumerate(sylls):
            out.append(cons[o] + signs[v] if o else independent[v])
            if c:  # a final consonant is written bare (inherent vowel silent), inside words with virama
                out.append(cons[c] if i == last else (anusvara if c in "nm" else cons[c] + virama))
        return "".join(out)
    return render


def _render_thai(sylls: list[Syllable]) -> str:
    out = []
    for o, v, c in sylls:
        cons, fin = _THAI_C.get(o, "อ"), _THAI_FINAL.get(c, "")
        out.append({"a": cons + ("ั" + fin if fin else "า"), "i": cons + ("ิ" + fin if fin else "ี"),
                    "u": cons + ("ุ" + fin if fin else "ู"), "e": "เ" + cons + fin, "o": "โ" + cons + fin}[v])
    return "".join(out)


def _render_ethi(sylls: list[Syllable]) -> str:
    return "".join(chr(_ETHI_BASE[o] + _ETHI_ORDER[v]) + (chr(_ETHI_BASE[c] + 5) if c else "") for o, v, c in sylls)


RENDERERS: dict[str, Callable[[list[Syllable]], str]] = {
    "cyrl": _render_cyrl, "grek": _render_grek, "arab": _render_arab, "hebr": _render_hebr,
    "geor": _render_alphabet(_GEOR_C, _GEOR_V, {}),
    "armn": _render_alphabet(_ARMN_C, _ARMN_V, {"e": "է", "o": "օ"}),
    "deva": _render_abugida(_DEVA), "beng": _render_abugida(_BENG), "thai": _render_thai, "ethi": _render_ethi,
}
"""The renderer of each script, by the script code of languages.json (``cyrl``, ``grek`` ...)."""
