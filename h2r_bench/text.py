"""One rule for every name and every foreign text that reaches a terminal, a file or a page.

* :func:`bad_text`: why a string may not be stored or shown (too long; a control, format -- bidi such as
  U+202E, zero-width --, private-use, surrogate or line/paragraph-separator character), else None. The
  leaderboard validator applies it to every string of a submission.
* :func:`check_name`: a person's or method's name (a rater, a study label): format characters (bidi such as
  U+202E, zero-width) are dropped; control characters (ESC), the other :func:`bad_text` categories and
  HTML's ``< > & " '`` and the backtick are refused; returns the cleaned name.
* :func:`name_key`: the identity of a name, the one key for raters and method names: NFKC, case-folded,
  format and invisible characters dropped (U+200B, U+2060, U+FEFF, Hangul fillers), Cyrillic, Greek and
  Armenian letters that look like Latin ones mapped to them, and every run of spaces (U+00A0 included),
  dashes (U+2010, U+2011, U+2212, en and em dashes, fullwidth) and underscores made one ``-``; so ``Ana``,
  ``ana`` + U+200B and Cyrillic ``аna`` are one rater, and ``copy human``, ``copy‐human`` (U+2010) and
  ``Copy-Human`` one method.
* :func:`printable`: foreign text (a server's ``error`` field) safe to print or store: every character
  :func:`bad_text` refuses is shown as an escape (``\\x1b``), and the text is cut to ``limit``.
* :func:`redact_urls`: every URL in a text without its userinfo (``user:token@``) and query (``?token=``),
  for what is written to run records, lock files and messages.
* :func:`near_names`: the known names a mistyped one may mean ("did you mean ...?"), a zero-padding slip
  (``sim-h2r-tiny-00000`` for ``sim-h2r-tiny-000000``) first.
"""

from __future__ import annotations

import difflib
import re
import unicodedata
from collections.abc import Iterable

from h2r_bench.errors import ArgumentError

BAD_CATEGORIES = frozenset({"Cc", "Cf", "Co", "Cs", "Zl", "Zp"})
HTML = frozenset('<>&"\'`')
MAX_NAME = 100
_URL = re.compile(r"(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*://)(?P<userinfo>[^/?#@\s]*@)?(?P<rest>[^?#\s]*)(?P<query>\?[^#\s]*)?")
# Lower-case Cyrillic and Greek letters drawn like Latin ones (after case folding), the common confusables.
_CONFUSABLE = str.maketrans({
    "а": "a", "в": "b", "е": "e", "ё": "e", "һ": "h", "н": "h", "і": "i", "ї": "i", "ј": "j", "к": "k", "ӏ": "l",
    "м": "m", "о": "o", "р": "p", "ԛ": "q", "ѕ": "s", "т": "t", "у": "y", "х": "x", "ԝ": "w", "ԁ": "d",
    "с": "c", "ь": "b", "α": "a", "β": "b", "ε": "e", "η": "n", "ι": "i", "κ": "k", "ν": "v", "ο": "o", "ρ": "p",
    "τ": "t", "υ": "u", "χ": "x", "γ": "y", "ω": "w", "ı": "i", "ɡ": "g", "օ": "o", "ս": "u", "հ": "h", "ո": "n",
})
# Characters drawn as nothing that are not format characters (a combining joiner, Hangul and Braille blanks).
_INVISIBLE = frozenset("\u034f\u115f\u1160\u17b4\u17b5\u2800\u3164\uffa0")
_SEPARATORS = re.compile(r"[\s_\-\u2010-\u2015\u2212\u2e3a\u2e3b\ufe58\ufe63\uff0d]+")


def bad_text(text: str, limit: int = 1_000) -> str | None:
    if len(text) > limit:
        return f"{len(text)} characters, more than {limit}"
    for ch in text:
        if unicodedata.category(ch) in BAD_CATEGORIES:
            return (f"holds the character U+{ord(ch):04X} ({unicodedata.name(ch, 'unnamed')}); control and format "
                    "characters are not allowed")
    return None


def check_name(name: object, what: str = "name") -> str:
    """``name`` stripped, or ``ArgumentError`` saying why it cannot name a person or a method."""
    if isinstance(name, str):
        name = "".join(ch for ch in name if unicodedata.category(ch) != "Cf").strip()
    if not isinstance(name, str) or not name:
        raise ArgumentError(f"{what}: must be a non-empty name, got {printable(repr(name), 60)}")
    why = bad_text(name, MAX_NAME)
    if why is None and HTML & set(name):
        why = f"holds {''.join(sorted(HTML & set(name)))!r}; names may not hold HTML characters"
    if why:
        raise ArgumentError(f"{what} {printable(name, 60)!r}: {why}")
    return name


def name_key(name: str) -> str:
    """The identity two spellings of one name share (see the module docstring)."""
    text = unicodedata.normalize("NFKC", name)
    text = "".join(ch for ch in text if unicodedata.category(ch) not in BAD_CATEGORIES and ch not in _INVISIBLE)
    text = unicodedata.normalize("NFKC", text.casefold()).translate(_CONFUSABLE)
    text = "".join(ch if unicodedata.category(ch) != "Pd" else "-" for ch in text)
    return _SEPARATORS.sub("-", text).strip("-")


def printable(text: object, limit: int = 300) -> str:
    out = []
    for ch in str(text):
        if unicodedata.category(ch) in BAD_CATEGORIES:
            code = ord(ch)
            out.append(f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}")
        else:
            out.append(ch)
    text = "".join(out)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def redact_urls(text: str) -> str:
    """``text`` with each URL's userinfo and query replaced (``http://[redacted]@host/p?[redacted]``)."""
    def one(m: re.Match) -> str:
        return (m["scheme"] + ("[redacted]@" if m["userinfo"] else "") + m["rest"]
                + ("?[redacted]" if m["query"] else ""))

    return _URL.sub(one, text)


def redact_values(options: dict) -> dict:
    """``options`` with :func:`redact_urls` applied to every string value (model options in run records)."""
    return {k: redact_urls(v) if isinstance(v, str) else v for k, v in options.items()}


_NUMBER = re.compile(r"\d+")


def _unpadded(name: str) -> str:
    """``name`` with each number written without leading zeros: ``clip-000010`` -> ``clip-10``."""
    return _NUMBER.sub(lambda m: str(int(m.group())), name.lower())


def _last_number(name: str) -> int | None:
    numbers = _NUMBER.findall(name)
    return int(numbers[-1]) if numbers else None


def near_names(typed: str, known: Iterable[str], n: int = 3, cutoff: float = 0.6) -> list[str]:
    """Up to ``n`` of ``known`` that ``typed`` may mean, best first.

    Names equal to it but for the zero-padding of a number come first (difflib alone scores
    ``sim-h2r-tiny-000000..3`` alike for ``sim-h2r-tiny-00000`` and then prefers the last in sort order), then
    difflib's close matches, ties going to the name whose last number is nearest.
    """
    names = list(dict.fromkeys(known))
    key = _unpadded(typed)
    same = [k for k in names if _unpadded(k) == key and k != typed]
    number = _last_number(typed)

    def gap(name: str) -> float:
        other = _last_number(name)
        return abs(other - number) if number is not None and other is not None else float("inf")

    scored = [(difflib.SequenceMatcher(None, typed, k).ratio(), k) for k in names if k not in same and k != typed]
    close = [k for r, k in sorted(scored, key=lambda rk: (-rk[0], gap(rk[1]), rk[1])) if r >= cutoff]
    return (same + close)[:n]
