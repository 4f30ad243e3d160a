"""Progress output: a tqdm bar on a terminal, a few plain lines in a log file."""

import io

import pytest

from cabletow_env.progress import LineProgress, progress_bar


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_log_file_gets_one_line_per_interval_and_one_at_the_end():
    out, clock = io.StringIO(), Clock()
    bar = LineProgress(1000, desc="train x", unit="step", stream=out, interval_s=60.0, clock=clock)
    for _ in range(300):  # 300 updates, 1 s apart: lines at t = 60, 120, 180, 240, 300
        clock.t += 1.0
        bar.update(1)
    bar.set_postfix({"open_field": "0.50"})
    bar.close()
    bar.close()  # closing twice writes nothing more
    text = out.getvalue()
    lines = text.splitlines()
    assert "\r" not in text and len(lines) == 6
    assert lines[0] == "train x: 60/1000 step (6%), 1.0 step/s"
    assert lines[-1] == "train x: 300/1000 step (30%), 1.0 step/s, open_field=0.50"


def test_progress_bar_picks_by_terminal():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    assert isinstance(progress_bar(10, stream=io.StringIO()), LineProgress)
    bar = progress_bar(10, stream=Tty())
    assert type(bar).__module__.startswith("tqdm")
    bar.close()
    with pytest.raises(ValueError, match="interval_s must be positive"):
        LineProgress(10, interval_s=0)
