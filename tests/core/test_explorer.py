"""core.explorer: the data the interactive pages carry is valid JSON that cannot end its <script> early, and bad
tables are refused before a page is written."""

from __future__ import annotations

import json
import re

import pytest

from core.explorer import ASSET_FILES, Column, data_table, move_words, scrubber, write_assets


def payload(markup: str) -> dict:
    return json.loads(re.fullmatch(r'<div data-explorer="\w+"(?: id="\w+")?><script type="application/json">(.*)</script></div>', markup).group(1))


def test_a_table_carries_its_rows_as_json_with_missing_numbers_as_null_and_no_early_script_end():
    import numpy as np

    columns = [Column("name", "name"), Column("score", "score (%)", "number", "range", 1)]
    markup = data_table("t", columns, [["</script><b>", float("nan")], ["b", np.float32(2.5)]], links={"name": [None, "b.html"]}, sort="-score")
    assert markup.count("</script>") == 1  # the value's own </script> is written <\\/script>
    data = payload(markup)
    assert data["rows"] == [["</script><b>", None], ["b", 2.5]] and data["links"] == {"name": [None, "b.html"]}
    assert data["columns"][1] == {"key": "score", "label": "score (%)", "type": "number", "filter": "range", "digits": 1}
    assert data["sort"] == "-score"


def test_ragged_rows_short_links_and_uneven_steps_are_refused():
    columns = [Column("a", "a"), Column("b", "b")]
    with pytest.raises(ValueError, match="row 1 has 1 cells for 2 columns"):
        data_table("t", columns, [[1, 2], [3]])
    with pytest.raises(ValueError, match="1 links in column a for 2 rows"):
        data_table("t", columns, [[1, 2], [3, 4]], links={"a": ["x.html"]})
    policy = {"name": "stay", "frames": ["f0", "f1"], "faces": [None, None], "depths": [None, None], "score": [0.5, 0.6],
              "detected": [True], "moves": ["stay", ""], "pos": [[0, 0], [0, 0]]}
    with pytest.raises(ValueError, match=r"policy stay: \['detected'\] differ"):
        scrubber([policy], 2)


def test_the_assets_are_copied_whole_and_moves_read_as_words(tmp_path):
    folder = write_assets(tmp_path)
    assert sorted(p.name for p in folder.iterdir()) == sorted(ASSET_FILES)
    assert "data-explorer" in (folder / "explorer.js").read_text()
    assert [move_words(m) for m in ((0, 0), (1, 0), (-1, 1), (0, -1), None)] == ["stay", "right", "left+up", "down", "end"]
