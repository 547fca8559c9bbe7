"""Editing TOML text in tests: set or delete one key of one table (for bad-input cases)."""

from __future__ import annotations

import re


def edit(text: str, table: str, key: str, value: str | None, nth: int = 0) -> str:
    """Set (or delete, value None) ``key`` in the nth occurrence of ``[table]`` / ``[[table]]``."""
    heads = [m for m in re.finditer(r"^\[\[?([a-z]+)\]\]?\s*$", text, flags=re.M) if m.group(1) == table]
    start = heads[nth].end()
    nxt = re.search(r"^\[", text[start:], flags=re.M)
    end = start + nxt.start() if nxt else len(text)
    body = text[start:end]
    pat = re.compile(rf"^{re.escape(key)}\s*=.*$", flags=re.M)
    if value is None:
        body = pat.sub("", body, count=1)
    elif pat.search(body):
        body = pat.sub(f"{key} = {value}", body, count=1)
    else:
        body = f"\n{key} = {value}" + body
    return text[:start] + body + text[end:]


_KEY = re.compile(r"^([a-z]+)(?:\[(\d+)\])?\.(\w+)$")


def bad(text: str, key: str, value: str | None, words: str, named: str | None = None) -> tuple[str, str, str]:
    """A bad-input case: ``text`` with ``key`` set to ``value`` (None: deleted), and what the one line of
    the refusal must hold: the key it names (``named``, default ``key``) and ``words``. ``key`` is
    ``table.key`` or ``table[n].key`` (in the nth ``[[table]]``)."""
    table, nth, name = _KEY.match(key).groups()
    return edit(text, table, name, value, int(nth or 0)), named or key, words
