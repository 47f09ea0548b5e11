"""A long run tells the user how far it is (on a terminal) and that it is compiling (anywhere)."""

import io

import pytest

from conftest import FIG09
from mlflc import aot, progress, simulation
from mlflc.config import load_config

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes


class Terminal(io.StringIO):
    def isatty(self):
        return True


def run_with(reporter, duration=1.0):
    inputs = simulation.kernel_inputs(load_config(FIG09, [f"simulation.duration={duration}"]))
    simulation.run_kernel(inputs, progress=reporter)


def test_a_bar_shows_on_a_terminal_once_the_run_takes_long(monkeypatch):
    monkeypatch.setattr(progress, "RUN_BAR_AFTER", 0.0)
    stream = Terminal()
    reporter = progress.RunProgress("fig09", 3.0, stream)
    run_with(reporter, 3.0)
    reporter.close()
    assert "3 / 3 s simulated" in stream.getvalue()


def test_no_bar_in_a_pipe_or_for_a_short_run(monkeypatch):
    pipe = io.StringIO()
    reporter = progress.RunProgress("fig09", 1.0, pipe)
    monkeypatch.setattr(progress, "RUN_BAR_AFTER", 0.0)
    run_with(reporter)
    assert pipe.getvalue() == ""
    monkeypatch.setattr(progress, "RUN_BAR_AFTER", 3600.0)
    terminal = Terminal()
    run_with(progress.RunProgress("fig09", 1.0, terminal))
    assert terminal.getvalue() == ""


def test_the_compile_notice_comes_only_when_the_first_call_takes_long(monkeypatch):
    calls = []

    class Reporter:
        def __call__(self, simulated):
            pass

        def compiling(self):
            calls.append("compiling")

    run_with(lambda simulated: None, 0.01)  # load the machine code in this process
    run_with(Reporter(), 0.01)  # loaded already: well under the threshold
    assert calls == []
    # A first call that takes longer than the threshold (here: any) gets the notice.
    monkeypatch.setattr(simulation, "COMPILE_NOTICE_AFTER", 0.0)
    runner = aot.segment_runner

    def slower(arguments, progress=None, kinds=None):
        import time

        time.sleep(0.2)
        return runner(arguments, progress, kinds)

    monkeypatch.setattr(aot, "segment_runner", slower)
    run_with(Reporter(), 0.01)
    assert calls == ["compiling"]
