"""Bad input fails before rendering, with one clear message and nothing written."""

import pytest

from pipelines.cli import main
from tests.conftest import SMOKE


@pytest.mark.parametrize(
    "extra,needle",
    [
        (["--set", "grid.cols=-2"], "'grid.cols'"),
        (["--set", "grid.spacing=0"], "'grid.spacing'"),
        (["--set", "splits.holdout=2"], "unknown config key 'splits.holdout'"),
        (["--set", "grid.aim=up"], "'grid.aim'"),
        (["--set", "camera.window_scale=1.5"], "'camera.window_scale'"),  # cannot hold the crop
        (["--set", "camera.window_scale=4"], "fits the 640x480 frame"),
        (["--set", "camera.window=half"], "'camera.window'"),
        (["--humans", "/nonexistent/humans"], "human pack not found"),
        (["--set", 'assets.objects="/nonexistent/objects"'], "make assets"),
    ],
)
def test_bad_input_exits_nonzero_with_one_message_and_writes_nothing(tmp_path, capsys, extra, needle):
    out = tmp_path / "out"
    assert main(["--config", str(SMOKE), "--out", str(out), "--no-progress", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and needle in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_missing_config_file(tmp_path, capsys):
    assert main(["--config", str(tmp_path / "none.toml"), "--out", str(tmp_path)]) == 2
    assert "not found" in capsys.readouterr().err
