"""Compare two study outputs row by row: are their results the same, bit for bit?

    python tools/compare_studies.py OUT_A OUT_B

Opens ``OUT_A/results.sqlite`` and ``OUT_B/results.sqlite`` read-only and compares every row of
every table on every column but those that record when, where and how long (``*wall*``,
``*utc*``, ``worker``) and the study file's text (a comment may differ). Rows are matched as
sorted tuples, so the order in which workers finished does not matter. Prints one line per
table and ``IDENTICAL`` or ``DIFFERENT``; exits 0 when identical, 1 otherwise.
"""

from __future__ import annotations

import pathlib
import sqlite3
import sys

_VOLATILE = ("wall", "utc", "worker")


def _tables(out: pathlib.Path) -> dict[str, tuple[list[str], list[tuple]]]:
    if not (out / "results.sqlite").is_file():
        raise SystemExit(f"compare_studies: {out}: no results.sqlite")
    con = sqlite3.connect(f"file:{out / 'results.sqlite'}?mode=ro", uri=True)
    try:
        tables = {}
        for (name,) in con.execute("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name"):
            columns = [row[1] for row in con.execute(f"PRAGMA table_info({name})")]
            kept = [c for c in columns
                    if not any(word in c for word in _VOLATILE) and not (name == "studies" and c == "text")]
            rows = con.execute(f"SELECT {', '.join(kept)} FROM {name}").fetchall()
            tables[name] = (kept, sorted(rows, key=repr))
        return tables
    finally:
        con.close()


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    a, b = (_tables(pathlib.Path(p)) for p in argv)
    same = set(a) == set(b)
    for name in sorted(set(a) | set(b)):
        if name not in a or name not in b:
            print(f"{name}: only in {argv[0] if name in a else argv[1]}")
            continue
        (cols_a, rows_a), (cols_b, rows_b) = a[name], b[name]
        if cols_a != cols_b:
            print(f"{name}: columns differ: {sorted(set(cols_a) ^ set(cols_b))}")
            same = False
            continue
        differing = sum(x != y for x, y in zip(rows_a, rows_b)) + abs(len(rows_a) - len(rows_b))
        print(f"{name}: {len(rows_a)} vs {len(rows_b)} rows, {len(cols_a)} columns, {differing} differing")
        same = same and differing == 0
    print("IDENTICAL" if same else "DIFFERENT")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
