"""Orders of a factor's levels per participant: declared, Latin square, balanced Latin square
(Williams) and seeded random — pure functions of (levels, participant, seed).

A Latin square of n levels has n rows (orders); each level appears once in every row and once in
every column (position), so over a multiple of n participants every level is run equally often
first, second, …. A *balanced* Latin square (Williams, 1949) also balances first-order carry-over:
every level immediately follows every other level exactly once. For an even n Williams' square of
n rows does it. For an odd n his construction cannot (the differences between neighbours in its
first row repeat, mod n), and for 3, 5 and 7 levels no balanced square exists at all, so Williams
uses two: the square and its mirror image, 2n rows, every ordered pair adjacent twice (`double: true`).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from itertools import pairwise
from typing import TypeVar

from exorun.types import keyed_rng

T = TypeVar("T")

ORDER_RULES = ("declared", "latin_square", "balanced_latin_square", "random")
# Before the protocol language, `study.order: counterbalanced` was a Latin square over a seeded
# shuffle of the frameworks; it stays, so studies run with it replan the same sessions.
LEGACY_RULES = ("counterbalanced",)


class OrderError(ValueError):
    """A counterbalancing that cannot be built (the protocol loader names the key)."""


def latin_square(n: int) -> list[list[int]]:
    """The cyclic Latin square: row r is (r, r + 1, …) mod n."""
    return [[(r + j) % n for j in range(n)] for r in range(n)]


def williams_square(n: int, double: bool = False) -> list[list[int]]:
    """The balanced Latin square: n rows for an even n; for an odd n, 2n rows (the square and its
    mirror) when `double`, else OrderError — one square cannot balance carry-over there."""
    if n < 1:
        raise OrderError("a Latin square needs at least one level")
    if n % 2 == 1 and n > 1 and not double:
        raise OrderError(
            f"a balanced Latin square (Williams) of an odd number of levels ({n}) needs two squares "
            f"({2 * n} orders): set `double: true`, or use an even number of levels"
        )
    # First row 0, 1, n−1, 2, n−2, …: its successive differences are all distinct mod n, so adding
    # r to every entry gives rows in which each ordered pair of neighbours occurs once.
    first, lo, hi = [0], 1, n - 1
    while len(first) < n:
        first.append(lo)
        lo += 1
        if len(first) < n:
            first.append(hi)
            hi -= 1
    rows = [[(v + r) % n for v in first] for r in range(n)]
    if n % 2 == 1 and n > 1:
        rows += [list(reversed(row)) for row in rows]
    return rows


def rows_of(rule: str, n: int, double: bool = False) -> int | None:
    """How many distinct orders the rule cycles through: participants in multiples of it are
    fully counterbalanced (None: declared has one, random balances only in expectation)."""
    if rule in ("latin_square", "counterbalanced"):
        return n
    if rule == "balanced_latin_square":
        return len(williams_square(n, double))
    return None


def participant_order(
    rule: str,
    levels: Sequence[T],
    participant_index: int,
    seed: int,
    key: str,
    double: bool = False,
    repetition: int = 0,
) -> list[T]:
    """The order participant `participant_index` (0-based) runs `levels` in, under `rule`.
    `key` (the factor's name) keeps the random draws of different factors independent; a
    `repetition` re-draws a random order and repeats the others."""
    n = len(levels)
    if rule == "declared":
        return list(levels)
    if rule == "latin_square":
        return [levels[i] for i in latin_square(n)[participant_index % n]]
    if rule == "balanced_latin_square":
        rows = williams_square(n, double)
        return [levels[i] for i in rows[participant_index % len(rows)]]
    if rule == "random":
        perm = keyed_rng(seed, "order", key, participant_index, repetition).permutation(n)
        return [levels[int(i)] for i in perm]
    if rule == "counterbalanced":
        base = list(levels)
        keyed_rng(seed, "order").shuffle(base)
        k = participant_index % n
        return base[k:] + base[:k]
    raise OrderError(f"unknown order rule {rule!r}; choose one of {', '.join(ORDER_RULES)}")


def is_latin(rows: Sequence[Sequence[int]]) -> bool:
    """Each row a permutation of the levels, each level once per column (over each square)."""
    n = len(rows[0]) if rows else 0
    if any(sorted(r) != list(range(n)) for r in rows):
        return False
    squares = [rows[i : i + n] for i in range(0, len(rows), n)]
    return all(len(s) == n and all(sorted(col) == list(range(n)) for col in zip(*s, strict=True)) for s in squares)


def carryover_counts(rows: Sequence[Sequence[int]]) -> Counter[tuple[int, int]]:
    """How often level b immediately follows level a, over all rows."""
    return Counter(pair for row in rows for pair in pairwise(row))
