"""The browser benches' results say whether other jobs shared the machine, from the load at their start."""

from server.bench import common
from server.bench.stream import machine


def test_the_header_says_quiet_only_under_the_quiet_load():
    assert "Quiet machine" in common.machine_state({"load_average_1min": common.QUIET_LOAD - 0.3})
    assert "Loaded machine" in common.machine_state({"load_average_1min": common.QUIET_LOAD + 0.3})
    assert "Loaded machine" in common.machine_state({})  # unknown: never claimed quiet


def test_the_benches_machine_record_carries_the_load_at_the_start():
    assert isinstance(machine()["load_average_1min"], float)
