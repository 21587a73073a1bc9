"""The size checks of the runtime's entry points (``runtime/sim.py``): a run that keeps
its series is refused on memory with the way out (``summarize()``), which keeps only its
input signals and runs; a run is counted once against the periods of a command."""

import re

import pytest

from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import ScenarioError, load_case

HINT = "use a shorter duration or a longer Ts"


def test_a_kept_run_beyond_memory_is_refused_and_its_summary_runs():
    """10 s at 1 kHz: 1e4 periods x (600 B kept per period + 48 B of reference) = 6.48 MB
    (limits.KEPT_BYTES_PER_STEP; case 4 has no noise nor disturbance), over 2 MB, while
    the reference alone (0.48 MB) fits."""
    sc = load_case(4).with_changes(duration=10.0, max_memory_gb=0.002)
    want = (f"{sc.source}: 1 run of simulation.duration = 10 s at Ts = 0.001 s (1e+04 "
            "periods, 1 + 1 substeps) would take 6.48 MB of memory (limit 0.002 GB, "
            f"[limits] max_memory_gb); {HINT} or summarize()")
    with pytest.raises(ScenarioError, match=f"^{re.escape(want)}$"):
        sim.simulate(sc, "SMC")
    s = sim.summarize(sc, "SMC")
    assert s["steps_done"] == sc.n_steps and s["fell"] == 0.0


@pytest.mark.parametrize("entry", [sim.simulate, sim.summarize])
def test_one_run_counts_its_periods_once(entry):
    """At max_steps_per_command = n periods one run fits exactly; one period less, it is
    refused naming the periods and the hint (no memory hint: memory is not the limit)."""
    sc = load_case(4).with_changes(duration=0.05)
    n = sc.n_steps
    assert n == 50
    entry(sc.with_changes(max_steps_per_command=n), "SMC")
    want = (f"{sc.source}: 1 run of simulation.duration = 0.05 s at Ts = 0.001 s (50 "
            "periods, 1 + 1 substeps) would take 50 periods in all (about ")
    with pytest.raises(ScenarioError) as err:
        entry(sc.with_changes(max_steps_per_command=n - 1), "SMC")
    msg = str(err.value)
    assert msg.startswith(want), msg
    assert msg.endswith(f"of compute on one core) (limit 49, [limits] max_steps_per_command);"
                        f" {HINT}"), msg
