#!/usr/bin/env python3
"""Checks a run's Parquet log with a reader of its own (pyarrow) against the run's CSV: the
same columns in the same order, the same row count, every value equal (bit for bit: the CSV's
cells are shortest round-trip text), nulls where the CSV has empty cells, and the units and the
run's identity in the metadata. With --rolled, the segments of the index concatenated.

usage: check_parquet.py RUN_DIR [--csv CSV]   (CSV default: RUN_DIR/timeseries.csv)
"""
import argparse
import json
import math
import pathlib
import sys

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("run", type=pathlib.Path)
    ap.add_argument("--csv", type=pathlib.Path)
    a = ap.parse_args()
    index = json.loads((a.run / "timeseries.index.json").read_text())
    if index.get("open"):
        print(f"{a.run}: the index still lists an open segment", file=sys.stderr)
        return 1
    files = [a.run / s["file"] for s in index["segments"]]
    tables = [pq.read_table(f) for f in files]
    for f, t, s in zip(files, tables, index["segments"]):
        if t.num_rows != s["rows"]:
            print(f"{f}: {t.num_rows} rows, the index says {s['rows']}", file=sys.stderr)
            return 1
        meta = pq.read_metadata(f).metadata
        units = json.loads(meta[b"dp.units"])
        run = json.loads(meta[b"dp.run"])
        if set(units) != set(t.column_names) or not all(units.values()):
            print(f"{f}: units missing for some columns", file=sys.stderr)
            return 1
        for key in ("scenario", "seed", "gains_file", "dp_version"):
            if key not in run:
                print(f"{f}: dp.run has no {key}", file=sys.stderr)
                return 1
    parquet = pa.concat_tables(tables)
    csv_path = a.csv or a.run / "timeseries.csv"
    names = parquet.column_names
    csv = pacsv.read_csv(
        csv_path,
        convert_options=pacsv.ConvertOptions(column_types={n: pa.float64() for n in names}),
    )
    if csv.column_names != names:
        print(f"columns differ: {csv.column_names} vs {names}", file=sys.stderr)
        return 1
    if csv.num_rows != parquet.num_rows:
        print(f"rows: CSV {csv.num_rows}, Parquet {parquet.num_rows}", file=sys.stderr)
        return 1
    for n in names:
        p, c = parquet.column(n).to_pylist(), csv.column(n).to_pylist()
        for k, (x, y) in enumerate(zip(p, c)):
            same = (x is None and y is None) or (x is not None and y is not None and (x == y or (math.isnan(x) and math.isnan(y))))
            if not same:
                print(f"column {n}, row {k}: Parquet {x!r}, CSV {y!r}", file=sys.stderr)
                return 1
        if parquet.schema.field(n).type != pa.float64():
            print(f"column {n}: type {parquet.schema.field(n).type}", file=sys.stderr)
            return 1
    print(f"{a.run}: {len(files)} Parquet file(s), {parquet.num_rows} rows x {len(names)} columns equal to {csv_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
