"""Compares two pantosweep result files with pyarrow: same columns, same rows, same values.

    python3 tests/slurm/compare.py MERGED.parquet REFERENCE.parquet

Both are sorted by (instance_id, model) before comparing; floats must be equal bit for bit (the
same binary and engine computed both). Prints one line `rows=… columns=… plan=…` on success; on
a difference, names the column and the first row that differs and exits 1.
"""
import sys

import pyarrow.parquet as pq


def load(path):
    table = pq.read_table(path)
    return table.sort_by([("instance_id", "ascending"), ("model", "ascending")]), table.schema.metadata or {}


def main(a_path, b_path):
    a, a_meta = load(a_path)
    b, b_meta = load(b_path)
    if a.column_names != b.column_names:
        sys.exit(f"columns differ:\n  {a_path}: {a.column_names}\n  {b_path}: {b.column_names}")
    if a.num_rows != b.num_rows:
        sys.exit(f"rows differ: {a_path} has {a.num_rows}, {b_path} has {b.num_rows}")
    for name in a.column_names:
        x, y = a.column(name).to_pylist(), b.column(name).to_pylist()
        for i, (u, v) in enumerate(zip(x, y)):
            if u != v:
                sys.exit(f"column {name} differs at sorted row {i}: {u!r} vs {v!r}")
    plan = b"pantosweep.plan_hash"
    if a_meta.get(plan) != b_meta.get(plan):
        sys.exit(f"plan hashes differ: {a_meta.get(plan)!r} vs {b_meta.get(plan)!r}")
    ids = a.column("instance_id").to_pylist()
    print(
        f"rows={a.num_rows} columns={a.num_columns} instances={len(set(ids))} "
        f"plan={a_meta.get(plan, b'?').decode()[:8]}"
    )


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
