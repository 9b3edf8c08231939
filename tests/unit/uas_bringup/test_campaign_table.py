"""runs.parquet: every field of every row is a column (none listed by hand), types kept, nested values as JSON."""

from __future__ import annotations

import json

import pyarrow.parquet as pq

from uas_bringup.campaign_table import columns, write_parquet


def test_every_field_becomes_a_column_with_its_type(tmp_path):
    rows = [{"index": 0, "mode": "full", "nmac": 0, "coverage_fraction": 0.25, "alerts": {"nmac": 3},
             "nmac_pairs": []},
            {"index": 1, "mode": "daa", "nmac": 2, "coverage_fraction": 1, "alerts": {},
             "nmac_pairs": [{"agent": 0, "aircraft": 1}], "eta": 0.7},          # a field added later
            {"index": 2, "mode": "daa", "error": "ValueError: x"}]
    table = pq.read_table(write_parquet(rows, tmp_path / "runs.parquet"))
    assert table.column_names == ["index", "mode", "nmac", "coverage_fraction", "alerts", "nmac_pairs", "eta",
                                  "error"]
    got = table.to_pylist()
    assert [r["eta"] for r in got] == [None, 0.7, None] and got[2]["error"] == "ValueError: x"
    assert [r["coverage_fraction"] for r in got] == [0.25, 1.0, None]        # int and float: a float column
    assert str(table.schema.field("nmac").type) == "int64"
    assert json.loads(got[1]["nmac_pairs"]) == [{"agent": 0, "aircraft": 1}] and got[0]["alerts"] == '{"nmac": 3}'


def test_mixed_scalar_kinds_are_kept_as_json_text():
    assert columns([{"x": "a"}, {"x": 1}]) == {"x": ['"a"', "1"]}
