"""FMI 3 Co-Simulation in Event Mode (cosim.events): the master handles an FMU's events at
the time they happen and a variable-step run lands on the FMU's announced next time event.

The Reference FMUs' Stair (FMI 3, hasEventMode) counts up by one at every whole second
(nextEventTime = 1, 2, ...) and asks to terminate when its counter reaches 10 (t = 9)."""
import pytest

from cosim import ConfigError
from cosim.algorithms import make
from cosim.checking import check_system
from cosim.cosimulation import CoSimulation
from cosim.errors import FmiCallError
from cosim.events import EventMode
from cosim.master import simulate
from cosim.ssp import load_system

from conftest import REFERENCE_FMUS as REF

ADAPTIVE = dict(base="gauss-seidel", order=0)


def stair():
    return load_system(str(REF / "fmi3" / "Stair.fmu"))


@pytest.mark.usefixtures("reference_fmus")
@pytest.mark.parametrize("isolate", [False, True], ids=["in-process", "isolated"])
def test_a_variable_step_run_lands_on_the_fmus_next_time_event(isolate):
    """With no continuous state the error estimate is zero and the steps grow to the next
    output time (here none before the stop): only the FMU's nextEventTime makes the run
    stop at 1, 2, 3, ... s, where the counter steps."""
    r = simulate(stair(), step=0.3, stop=6.0, algorithm="adaptive", algorithm_options=ADAPTIVE,
                 isolate=isolate)
    assert r.ok, r.message
    assert r.rows == [(0.0, 1), (0.3, 1), (1.0, 2), (2.0, 3), (3.0, 4), (4.0, 5), (5.0, 6), (6.0, 7)]


@pytest.mark.usefixtures("reference_fmus")
def test_without_event_mode_the_steps_pass_over_the_events():
    """The contrast: event_mode='off' gives no next event, the steps grow past the whole
    seconds and the FMU handles its events inside doStep (the counter is still right where
    rows are recorded)."""
    r = simulate(stair(), step=0.3, stop=6.0, algorithm="adaptive", algorithm_options=ADAPTIVE,
                 event_mode="off")
    assert r.ok, r.message
    times = [row[0] for row in r.rows]
    assert not {2.0, 3.0, 4.0, 5.0} & set(times)
    assert all(n == 1 + int(t + 1e-9) for t, n in r.rows)
    assert r.settings["event_mode"] == "off"


@pytest.mark.usefixtures("reference_fmus")
def test_the_termination_request_of_an_event_iteration_ends_the_run_at_its_time():
    r = simulate(stair(), step=0.3, stop=12.0, algorithm="adaptive", algorithm_options=ADAPTIVE)
    assert r.ok and r.ended_by == {"component": "Stair", "time": 9.0}, (r.status, r.message)
    assert r.rows[-1] == (9.0, 10)


@pytest.mark.usefixtures("reference_fmus")
def test_the_next_event_is_part_of_the_saved_state():
    """get_state keeps the announced next event with the FMU state; set_state brings both
    back, so a rolled-back step does not skip the event it had passed."""
    spec = stair()
    cs = check_system(spec, None, False, algorithm=make("adaptive", ADAPTIVE))
    with CoSimulation(cs, [c.name for c in spec.components], make("adaptive", ADAPTIVE), 0.0, 10.0, 0.5) as sim:
        sim.initialize()
        inst = sim.seq[0]
        assert inst.event_mode and inst.next_event_time(0.0) == 1.0 and sim.next_event(0.0) == 1.0
        inst.no_set_prior = 0
        saved = inst.get_state(0.0)
        inst.step(0.0, 1.0)
        inst.read_outputs(1.0)
        assert inst.values == [2] and inst.events_handled == 1 and inst.next_event_time(1.0) == 2.0
        inst.set_state(saved, 0.0)
        inst.read_outputs(0.0)
        assert inst.values == [1] and inst.next_event_time(0.0) == 1.0
        inst.free_state(saved)


@pytest.mark.usefixtures("reference_fmus")
def test_an_fmu_that_declares_event_mode_and_refuses_it_runs_without_with_a_note():
    """Roberts declares hasEventMode="true" but is built without event support: it is
    instantiated again without Event Mode, and the run says so."""
    r = simulate(load_system(str(REF / "fmi3" / "Roberts.fmu")), start=0.0, stop=0.1, step=0.01)
    assert r.ok, r.message
    assert any("declares hasEventMode but refused eventModeUsed" in w and "Roberts" in w for w in r.warnings)


class _Settling(EventMode):
    """An instance whose event iteration never settles (discreteStatesNeedUpdate stays true)."""
    name, fmi3 = "loop", True
    stop_requested = None

    def __init__(self, need_forever: bool, terminate_at: int = 0):
        self.need_forever, self.terminate_at, self.n = need_forever, terminate_at, 0

    def call(self, function, *refs, t=None):
        assert function == "fmi3UpdateDiscreteStates"
        self.n += 1
        need, term, _, _, defined, nxt = (r._obj for r in refs)
        need.value = self.need_forever or self.n < 3
        term.value = self.terminate_at == self.n
        defined.value, nxt.value = True, 2.5
        return 0


def test_an_event_iteration_that_does_not_settle_is_one_error_naming_fmu_and_time():
    inst = _Settling(need_forever=True)
    with pytest.raises(FmiCallError, match=r"'loop': its event iteration at t=1\.5 did not settle in 100 "):
        inst.update_discrete_states(1.5)
    assert inst.n == 100


def test_the_event_iteration_runs_until_settled_and_keeps_the_next_event():
    inst = _Settling(need_forever=False)
    inst.update_discrete_states(1.0)
    assert inst.n == 3 and inst.next_event == 2.5 and inst.stop_requested is None
    stopping = _Settling(need_forever=True, terminate_at=2)
    stopping.update_discrete_states(4.0)
    assert stopping.n == 2 and stopping.stop_requested == 4.0


def test_event_mode_takes_auto_or_off():
    with pytest.raises(ConfigError, match="`event_mode` must be one of auto, off, got 'on'"):
        simulate(None, event_mode="on")      # refused before the system is read
