"""Compares two pantosweep result files with pyarrow: same columns, same rows, same values.

    python3 tests/it/slurm/compare.py MERGED.parquet REFERENCE.parquet

Rows are matched by (instance_id, model); floats must be equal bit for bit (the same binary
and engine computed both; NaN matches NaN). Prints one line `rows=… columns=… instances=…
plan=…` on success; on a difference, names the column and the row and exits 1.
"""
import math
import struct
import sys

import pyarrow.parquet as pq


def load(path):
    table = pq.read_table(path)
    rows = sorted(table.to_pylist(), key=lambda r: (r["instance_id"], r["model"]))
    # pantosweep's key-value metadata is the file's (not the Arrow schema's).
    return table.column_names, rows, pq.ParquetFile(path).metadata.metadata or {}


def same(u, v):
    if isinstance(u, float) and isinstance(v, float):
        return struct.pack("<d", u) == struct.pack("<d", v) or (math.isnan(u) and math.isnan(v))
    if isinstance(u, list) and isinstance(v, list):
        return len(u) == len(v) and all(same(x, y) for x, y in zip(u, v))
    return type(u) is type(v) and u == v


def main(a_path, b_path):
    a_cols, a, a_meta = load(a_path)
    b_cols, b, b_meta = load(b_path)
    if a_cols != b_cols:
        sys.exit(f"columns differ:\n  {a_path}: {a_cols}\n  {b_path}: {b_cols}")
    if len(a) != len(b):
        sys.exit(f"rows differ: {a_path} has {len(a)}, {b_path} has {len(b)}")
    for x, y in zip(a, b):
        for name in a_cols:
            if not same(x[name], y[name]):
                sys.exit(
                    f"instance {x['instance_id']} ({x['model']}) vs instance {y['instance_id']}"
                    f" ({y['model']}): column {name} is {x[name]!r} vs {y[name]!r}"
                )
    plan = b"pantosweep.plan_hash"
    if a_meta.get(plan) != b_meta.get(plan):
        sys.exit(f"plan hashes differ: {a_meta.get(plan)!r} vs {b_meta.get(plan)!r}")
    instances = len({r["instance_id"] for r in a})
    print(
        f"rows={len(a)} columns={len(a_cols)} instances={instances} "
        f"plan={a_meta.get(plan, b'?').decode()[:8]}"
    )


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
