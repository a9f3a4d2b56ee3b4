"""The bounded memo: values kept by key, the oldest dropped, made again when asked."""

from __future__ import annotations

from armdyn.memo import Memo


def test_a_value_is_made_once_and_the_oldest_is_dropped():
    memo, made = Memo(2), []

    def maker(key):
        return lambda: made.append(key) or f"value of {key}"

    assert memo.get("a", maker("a")) == "value of a", "a made"
    assert memo.get("a", maker("a")) == "value of a" and made == ["a"], "a kept, not made again"
    memo.get("b", maker("b"))
    memo.get("a", maker("a"))  # a is now the newest
    memo.get("c", maker("c"))  # b, the oldest, goes
    assert "b" not in memo and "a" in memo and "c" in memo, (
        "size 2: the least recently used dropped"
    )
    assert memo.get("a", maker("a"), reuse=False) == "value of a", "reuse=False: made"
    assert made == ["a", "b", "c", "a"], f"made: {made}"
    memo.clear()
    assert "a" not in memo and "c" not in memo, "cleared"
