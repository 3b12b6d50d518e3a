"""CSV channels: exact round trip of floats, booleans, strings and missing cells."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cryocooler_ros.errors import ConfigError, RangeError
from cryocooler_ros.recording import CsvChannels, read_csv_channels


def test_round_trip(tmp_path):
    cols = ["seq", "time_s", "cold_tip_k", "sensor_valid", "mode"]
    rng = np.random.default_rng(7)
    temps = 150.0 + rng.standard_normal(20)
    with CsvChannels(tmp_path / "out" / "channels.csv", cols) as csv:
        for k, t in enumerate(temps):
            csv.write_row({"seq": k, "time_s": 0.1 * k, "cold_tip_k": t, "sensor_valid": k % 2 == 0,
                           "mode": "closed_loop" if k > 3 else "cooldown"})
        csv.write_row({"seq": 20, "time_s": 2.0, "cold_tip_k": float("nan")})  # missing: empty cells
        assert csv.row_count == 21
    got = read_csv_channels(tmp_path / "out" / "channels.csv")
    assert list(got) == cols
    np.testing.assert_array_equal(got["cold_tip_k"][:20], temps)  # repr: bit-exact
    assert math.isnan(got["cold_tip_k"][20])
    np.testing.assert_array_equal(got["seq"], np.arange(21.0))
    np.testing.assert_array_equal(got["sensor_valid"][:20], (np.arange(20) % 2 == 0).astype(float))
    assert math.isnan(got["sensor_valid"][20])
    assert got["mode"].dtype.kind == "U" and list(got["mode"][3:5]) == ["cooldown", "closed_loop"]
    assert got["mode"][20] == ""


def test_refusals(tmp_path):
    with pytest.raises(RangeError, match="distinct"):
        CsvChannels(tmp_path / "a.csv", ["x", "x"])
    with CsvChannels(tmp_path / "b.csv", ["x"]) as csv:
        with pytest.raises(RangeError, match="unknown CSV column"):
            csv.write_row({"x": 1.0, "y": 2.0})
        assert csv.row_count == 0
    with pytest.raises(RangeError, match="closed"):
        csv.write_row({"x": 1.0})
    assert read_csv_channels(tmp_path / "b.csv")["x"].size == 0
    (tmp_path / "c.csv").write_text("x,y\n1,2\n3\n")
    with pytest.raises(ConfigError, match=r"c.csv:3"):
        read_csv_channels(tmp_path / "c.csv")


def test_write_texts_is_write_row_of_the_parsed_values(tmp_path, monkeypatch):
    """write_texts (a state's texts straight to cells, remembered) writes the file write_row writes after
    parse_items; also when its cell memory starts again, with keys that differ from the column names."""
    from cryocooler_ros import recording
    from cryocooler_ros.nodes.common import parse_items

    monkeypatch.setattr(recording, "_TEXT_CELLS_MAX", 5)
    cols = ["time_s", "count", "valid", "mode", "power", "note"]
    keys = ["time_s", "count", "valid", "mode", "power_w", "note"]
    texts = ["0.1", "151.25000000000003", "3", "1e400", "-0.0", "nan", "true", "false", "", "IMAGING", "a,b \"c\"",
             "µK", "1_0", " 2 ", "inf", "0.30000000000000004"]
    rows = [{k: texts[(i * 7 + j) % len(texts)] for j, k in enumerate(keys) if (i + j) % 5} for i in range(40)]
    with CsvChannels(tmp_path / "texts.csv", cols) as by_texts, CsvChannels(tmp_path / "values.csv", cols) as ref:
        for row in rows:
            by_texts.write_texts(row, keys)
            parsed = parse_items(list(row.items()))
            ref.write_row({c: parsed[k] for c, k in zip(cols, keys, strict=True) if k in parsed})
        assert by_texts.row_count == ref.row_count == 40
    assert (tmp_path / "texts.csv").read_bytes() == (tmp_path / "values.csv").read_bytes()
    with CsvChannels(tmp_path / "c.csv", ["x"]) as csv:  # default keys: the column names
        csv.write_texts({"x": "2", "y": "ignored"})
    assert (tmp_path / "c.csv").read_bytes() == b"x\r\n2.0\r\n"
    with pytest.raises(RangeError, match="closed"):
        csv.write_texts({"x": "1"})
