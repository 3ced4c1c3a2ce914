"""Two policies on the same scenarios, paired: the overturns each keeps upright that the other
loses, and the exact McNemar test on them.

Not a speed benchmark. ``evaluate.py`` gives each policy's rate with its Wilson interval; two
policies run on the same seeds are paired samples, so the scenarios where exactly one of them
overturns (the discordant pairs) carry the comparison: under "no difference" either is as likely
to lose such a scenario, and the exact two-sided binomial test on the split is McNemar's test. It
is more powerful than asking for non-overlapping intervals, which is what issue 14's goal asks.

Run from the repository root, on ``episodes.csv`` files that ``evaluate.py --out`` wrote::

    python benchmarks/compare_episodes.py A/CraneLift-v1/episodes.csv:POLICY_A B/CraneLift-v1/episodes.csv:POLICY_B

``:POLICY`` picks a policy's rows (the ``policy`` column) where a file holds several; without it
the file must hold one policy. Several files joined by ``,`` pool their seeds (two test sets).
Only the seeds both sides hold are compared. ``--where ground_failed`` counts only the episodes
where that column is true as well (the overturns after a ground failure). It also prints each
side's rate with its 95 % Wilson interval (``evaluate.py``'s) and the goal's arithmetic: the
most a side may have, on as many scenarios, for its interval to lie wholly below the other's.
Prints one figure a line as ``name: value``.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from anywhere without the package installed
    sys.path.insert(0, str(ROOT))

from agents.evaluation import wilson  # noqa: E402


def load(specs: str) -> tuple[str, dict[int, dict]]:
    """(policy, rows by seed) of ``FILE[:POLICY]``, or of several joined by ',' (test sets of
    different seeds pooled; the policy named after the first)."""
    parts = [load_one(s) for s in specs.split(",") if s]
    if not parts:
        raise ValueError("no episodes file given")
    rows: dict[int, dict] = {}
    for _name, r in parts:
        if set(r) & set(rows):
            raise ValueError(f"{specs}: the files share seeds")
        rows.update(r)
    return parts[0][0], rows


def load_one(spec: str) -> tuple[str, dict[int, dict]]:
    """(policy, rows by seed) of one ``FILE[:POLICY]``."""
    path, policy = spec, ""
    if ".csv:" in spec:  # a policy's name may hold ':' (a run folder's label: "seed0:gate")
        path, policy = spec.split(".csv:", 1)
        path += ".csv"
    return read_rows(path, policy)


def read_rows(path: str, policy: str = "") -> tuple[str, dict[int, dict]]:
    """(policy, rows by seed) of ``policy`` (empty: the file's only one) in the episodes.csv at
    ``path``; ValueError naming what is wrong with it."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or "policy" not in rows[0] or "seed" not in rows[0]:
        raise ValueError(f"{path} is not an episodes.csv of evaluate.py (no policy and seed columns)")
    names = sorted({r["policy"] for r in rows})
    if not policy:
        if len(names) != 1:
            raise ValueError(f"{path} holds the policies {names}: name one as {path}:POLICY")
        policy = names[0]
    if policy not in names:
        raise ValueError(f"{path} has no policy {policy!r} (it has {names})")
    return policy, {int(r["seed"]): r for r in rows if r["policy"] == policy}


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value of the discordant counts ``b`` and ``c``: the binomial
    probability, at p = 1/2, of a split at least as uneven (1.0 without discordant pairs)."""
    if b < 0 or c < 0:
        raise ValueError(f"counts must be >= 0, got {b}, {c}")
    n, k = b + c, min(b, c)
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


#: the spellings of a boolean outcome in an episodes.csv
_BOOLS = ("True", "False", "true", "false", "1", "0")


def overturned_seeds(path: str, policy: str, ground_failed: bool = False) -> list[int]:
    """The seeds ``policy`` overturned in the episodes.csv at ``path`` (with ``ground_failed``
    those after a ground failure only): the scenarios the check scripts re-run. ValueError for
    a file that is not an episodes.csv or has no such policy, OSError for one that cannot be read."""
    _, rows = read_rows(path, policy)
    for column in ("overturned",) + (("ground_failed",) if ground_failed else ()):
        if rows and column not in next(iter(rows.values())):
            raise ValueError(f"{path} is not an episodes.csv of evaluate.py (no {column} column)")
    return [s for s, r in rows.items() if _flag(r, "overturned") and (not ground_failed or _flag(r, "ground_failed"))]


def _flag(row: dict, column: str) -> bool:
    return str(row[column]).strip().lower() in ("true", "1")


def most_below(k: int, n: int) -> int:
    """The most events of n whose 95 % Wilson interval lies wholly below that of k of n (its
    upper bound under the other's lower bound); -1 when even 0 of n does not."""
    if not 0 <= k <= n:
        raise ValueError(f"k must be within 0..n, got {k} of {n}")
    low = wilson(k, n)[0]
    best = -1
    for j in range(k + 1):
        if wilson(j, n)[1] < low:
            best = j
    return best


def compare(
    a: dict[int, dict], b: dict[int, dict], column: str = "overturned", where: str | None = None
) -> dict[str, float]:
    """The paired counts of ``column`` (a boolean outcome) over the seeds both hold; with
    ``where`` (another boolean column) an episode counts only where both are true."""
    seeds = sorted(set(a) & set(b))
    if not seeds:
        raise ValueError("the two files share no seed")
    for rows in (a, b):
        have = next(iter(rows.values()))
        for col in (column, where):
            if col is not None and col not in have:
                raise ValueError(f"no column {col!r} (the file has {', '.join(have)})")
            if col is not None and any(str(r[col]).strip() not in _BOOLS for r in rows.values()):
                raise ValueError(f"column {col!r} is not a boolean outcome (true / false)")

    def flag(row: dict) -> bool:
        return _flag(row, column) and (where is None or _flag(row, where))

    fa = [flag(a[s]) for s in seeds]
    fb = [flag(b[s]) for s in seeds]
    only_a = sum(x and not y for x, y in zip(fa, fb, strict=True))
    only_b = sum(y and not x for x, y in zip(fa, fb, strict=True))
    return {
        "scenarios": len(seeds),
        "a": sum(fa),
        "b": sum(fb),
        "both": sum(x and y for x, y in zip(fa, fb, strict=True)),
        "only a": only_a,
        "only b": only_b,
        "p": mcnemar_exact(only_a, only_b),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("a", help="FILE[:POLICY], an episodes.csv of evaluate.py")
    p.add_argument("b", help="FILE[:POLICY]")
    p.add_argument("--column", default="overturned", help="the boolean outcome compared (overturned, success, ...)")
    p.add_argument("--where", default=None, help="count an episode only where this boolean column is true too")
    args = p.parse_args(argv)
    try:
        (na, a), (nb, b) = load(args.a), load(args.b)
        r = compare(a, b, args.column, args.where)
    except (OSError, KeyError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    c = args.column if args.where is None else f"{args.column} with {args.where}"
    n = r["scenarios"]
    print(f"scenarios: {n}")
    for name, k in ((na, r["a"]), (nb, r["b"])):
        lo, hi = wilson(k, n)
        print(f"{c} ({name}): {k}")
        print(f"{c} ({name}), % and 95 % Wilson interval: {100 * k / n:.3g} [{100 * lo:.3g}, {100 * hi:.3g}]")
    for x, y, k in ((na, nb, r["b"]), (nb, na, r["a"])):
        j = most_below(k, n)
        print(f"most {c} of {n} for {x}'s interval to lie below {y}'s: {j if j >= 0 else 'none (even 0 overlaps)'}")
    print(f"{c} in both: {r['both']}")
    print(f"{c} in {na} only: {r['only a']}")
    print(f"{c} in {nb} only: {r['only b']}")
    print(f"exact McNemar p (two-sided): {r['p']:.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
