"""Issue 38: a damaged Parquet file among the training grasps is one error naming it (pyarrow's
own error names no file)."""

from __future__ import annotations

import pandas as pd
import pytest

from ggn_bench.data.training_set import read_grasps
from ggn_bench.errors import GGNError


def test_a_corrupt_parquet_file_in_training_data_is_one_error_naming_it(tmp_path):
    folder = tmp_path / "grasps" / "allegro"
    folder.mkdir(parents=True)
    good = pd.DataFrame({"hand": ["allegro"], "object": ["proc40/cube"], "palm_pose": [[0.0] * 7],
                         "q": [[0.0] * 16], "sim_success": [True]})
    good.to_parquet(folder / "good.parquet")
    assert len(read_grasps([tmp_path])) == 1
    bad = folder / "torn.parquet"
    bad.write_bytes((folder / "good.parquet").read_bytes()[:120])
    with pytest.raises(GGNError, match=rf"^{bad}: unreadable training grasps"):
        read_grasps([tmp_path])
    bad.write_bytes(b"PAR1 not parquet at all PAR1")
    with pytest.raises(GGNError, match=rf"^{bad}: unreadable training grasps"):
        read_grasps([tmp_path])


def test_a_parquet_file_without_the_grasp_columns_is_one_error_naming_it(tmp_path):
    folder = tmp_path / "grasps" / "allegro"
    folder.mkdir(parents=True)
    pd.DataFrame({"something": [1]}).to_parquet(folder / "foreign.parquet")
    with pytest.raises(GGNError, match=rf"^{folder / 'foreign.parquet'}: unreadable training grasps"):
        read_grasps([tmp_path])
