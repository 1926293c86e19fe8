"""JSON out: standard JSON, numpy values converted, NaN and infinities as null."""

import json
from pathlib import Path

import numpy as np
import pytest

from photolattice import InputError
from photolattice.io import encode_json, read_json, write_json


def test_numpy_values_and_non_finite_numbers_become_standard_json(tmp_path):
    data = {"a": np.float64(1.5), "b": np.int64(3), "c": float("nan"), "d": [np.inf, -np.inf, 2.0],
            "e": np.array([1.0, np.nan]), "f": {"g": (np.float32(np.nan), "text")}, "h": Path("x/y"), "i": None}
    text = encode_json(data).decode()
    assert "NaN" not in text and "Infinity" not in text
    # A strict parser (no NaN allowed) reads it.
    parsed = json.loads(text, parse_constant=lambda name: pytest.fail(f"non-standard {name}"))
    assert parsed == {"a": 1.5, "b": 3, "c": None, "d": [None, None, 2.0], "e": [1.0, None],
                      "f": {"g": [None, "text"]}, "h": "x/y", "i": None}
    write_json(tmp_path / "out.json", data)
    assert read_json(tmp_path / "out.json") == parsed


def test_a_malformed_file_names_where_it_breaks(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"a": 1,,}')
    with pytest.raises(InputError, match="line 1"):
        read_json(path)
