"""Column-dict tables to CSV and back: exact text, round trips, and bad files."""

import numpy as np
import pytest

from photolattice import InputError
from photolattice.io import encode_csv, read_table, write_table


def _mixed():
    return {"frame": np.array([0, 0, 1], dtype=np.int64),
            "x_px": np.array([1.5, np.nan, 0.1 + 0.2]),
            "r32": np.array([0.1, 2.0, -3.25], dtype=np.float32),
            "other": np.array(["3", "top", "wall, 1"], dtype=object),
            "note": np.array([None, float("nan"), 'say "hi"'], dtype=object),
            "mixed": np.array([np.float64(2.5), np.int64(7), "x"], dtype=object),
            "flag": np.array([True, False, True]),
            "name": np.array(["a", "b", "c"])}


def test_the_text_is_exact():
    text = encode_csv(_mixed())
    assert text.splitlines() == [
        "frame,x_px,r32,other,note,mixed,flag,name",
        "0,1.5,0.10000000149011612,3,,2.5,True,a",
        '0,,2.0,top,,7,False,b',
        '1,0.30000000000000004,-3.25,"wall, 1","say ""hi""",x,True,c',
    ]
    assert encode_csv(_mixed(), ["name", "frame"]).splitlines() == ["name,frame", "a,0", "b,0", "c,1"]


def test_a_table_comes_back_as_it_went(tmp_path):
    rng = np.random.default_rng(1)
    table = {"step": np.arange(500) // 7, "value": rng.standard_normal(500) * 10.0 ** rng.integers(-20, 20, 500),
             "state": rng.choice(["bonded", "sliding", "debonded"], 500).astype(object),
             "other": rng.choice(["top", "12", "bottom", "5"], 500).astype(object)}
    table["value"][::13] = np.nan
    write_table(tmp_path / "t.csv", table)
    back = read_table(tmp_path / "t.csv")
    assert list(back) == list(table)
    assert back["step"].dtype == np.int64 and np.array_equal(back["step"], table["step"])
    assert back["value"].dtype == np.float64
    np.testing.assert_array_equal(back["value"], table["value"])     # bit for bit, NaN where NaN
    assert list(back["state"]) == list(table["state"]) and list(back["other"]) == list(table["other"])


def test_columns_are_typed_as_their_values_allow(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("a,b,c,d\n1,1.5,x,\n2,,y,3\n")
    t = read_table(path)
    assert t["a"].dtype == np.int64 and list(t["a"]) == [1, 2]
    assert t["b"].dtype == np.float64 and t["b"][0] == 1.5 and np.isnan(t["b"][1])
    assert t["c"].dtype == object and list(t["c"]) == ["x", "y"]
    assert t["d"].dtype == np.float64 and np.isnan(t["d"][0]) and t["d"][1] == 3.0


def test_empty_and_ragged_files_are_refused(tmp_path):
    empty, ragged = tmp_path / "e.csv", tmp_path / "r.csv"
    empty.write_text("")
    ragged.write_text("a,b\n1,2\n3\n")
    with pytest.raises(InputError, match="empty"):
        read_table(empty)
    with pytest.raises(InputError, match="numbers of fields"):
        read_table(ragged)
    with pytest.raises(InputError, match="cannot read"):
        read_table(tmp_path / "missing.csv")


def test_a_table_longer_than_a_block_is_written_whole(monkeypatch):
    from photolattice.io import tables

    table = {"i": np.arange(10), "x": np.arange(10) / 4, "s": np.array(list("abcdefghij"), dtype=object)}
    whole = encode_csv(table)
    monkeypatch.setattr(tables, "ROWS_PER_BLOCK", 3)
    assert encode_csv(table) == whole
    assert whole.splitlines()[-1] == "9,2.25,j" and len(whole.splitlines()) == 11


@pytest.mark.parametrize("block", [1, 2, 3, 50_000])
def test_a_file_read_in_blocks_types_each_column_as_a_whole(tmp_path, monkeypatch, block):
    from photolattice.io import tables

    path = tmp_path / "t.csv"
    path.write_text("i,f,mixed,late_text,empty\n1,1,1,1,\n2,,2,2.5,\n3,2.5,top,3,\n4,4,3,x,\n")
    monkeypatch.setattr(tables, "ROWS_PER_BLOCK", block)
    t = read_table(path)
    assert t["i"].dtype == np.int64 and list(t["i"]) == [1, 2, 3, 4]
    assert t["f"].dtype == np.float64 and np.isnan(t["f"][1]) and list(t["f"][[0, 2, 3]]) == [1.0, 2.5, 4.0]
    # Text anywhere makes the whole column text, each field as the file wrote it.
    assert t["mixed"].dtype == object and list(t["mixed"]) == ["1", "2", "top", "3"]
    assert t["late_text"].dtype == object and list(t["late_text"]) == ["1", "2.5", "3", "x"]
    assert t["empty"].dtype == np.float64 and np.all(np.isnan(t["empty"]))
    ragged = tmp_path / "r.csv"
    ragged.write_text("a,b\n1,2\n3,4\n5,6\n7\n")
    with pytest.raises(InputError, match="numbers of fields"):
        read_table(ragged)
    header_only = tmp_path / "h.csv"
    header_only.write_text("a,b\n")
    assert {k: v.dtype for k, v in read_table(header_only).items()} == {"a": np.int64, "b": np.int64}
