"""The "auto" thread setting: it settles on the fastest count, follows a change of load, costs
little where the most threads are fastest, and changes no result."""

import numba
import numpy as np
import pytest

from granulab.engine import threads as th
from granulab.errors import SpecError


class FakeMachine:
    """Clocks whose seconds per step depend on the thread count in use, and a CPU clock that
    counts ``use`` of each thread's time (1: the threads have their cores to themselves)."""

    def __init__(self, seconds_per_step, use=0.6):
        self.now = self.cpu = 0.0
        self.seconds_per_step = dict(seconds_per_step)
        self.use = use

    def clock(self):
        return self.now

    def cpu_clock(self):
        return self.cpu

    def tuner(self, counts):
        return th.ThreadTuner(counts, clock=self.clock, cpu_clock=self.cpu_clock)

    def run(self, tuner, pieces, steps=10):
        for _ in range(pieces):
            count = tuner.start()
            seconds = steps * self.seconds_per_step[count]
            self.now += seconds
            self.cpu += seconds * count * (1.0 if count == 1 else self.use)
            tuner.stop(steps)


@pytest.fixture
def fake_counts(monkeypatch):
    """Let the tuner set counts without touching numba's pool (a machine with one core has no 2)."""
    monkeypatch.setattr(th.numba, "set_num_threads", lambda n: None)


@pytest.mark.parametrize("fast, slow", [(2, 1), (1, 2)])
def test_settles_on_the_fastest_count(fake_counts, fast, slow):
    machine = FakeMachine({fast: 1e-3, slow: 2e-3})
    tuner = machine.tuner([1, 2])
    machine.run(tuner, 6000)  # about a minute of fake running
    assert tuner.best == fast
    share = tuner.steps_at[fast] / sum(tuner.steps_at.values())
    assert share > 0.95  # the probes of the slower count cost a few per cent at most


def test_follows_a_change_of_load(fake_counts):
    machine = FakeMachine({1: 1.3e-3, 2: 0.8e-3})  # idle: two threads faster
    tuner = machine.tuner([1, 2])
    machine.run(tuner, 3000)
    assert tuner.best == 2
    machine.seconds_per_step = {1: 1.4e-3, 2: 2.8e-3}  # another process takes a core
    machine.run(tuner, 20000)
    assert tuner.best == 1
    machine.seconds_per_step = {1: 1.3e-3, 2: 0.8e-3}  # and leaves
    machine.run(tuner, 40000)
    assert tuner.best == 2


def test_a_busy_machine_loses_almost_nothing_to_the_probes(fake_counts):
    """Beside a busy process two threads run at a tenth of one thread's speed: a probe of them ends
    after its first piece, so an 8-second run (two rounds of probes) at the pieces the tuner asks
    for keeps 98.5 % of one thread's speed (10-step probes of a whole window kept 96.7 %): the
    default must not lose to one thread."""
    one, two = 1 / 750, 1 / 66  # seconds per step: the benchmark packing with one core busy
    machine = FakeMachine({1: one, 2: two})
    tuner = machine.tuner([1, 2])
    steps = 0
    while machine.now < 8.0:
        piece = min(tuner.piece_steps(), 500)
        machine.run(tuner, 1, steps=piece)
        steps += piece
    assert tuner.best == 1 and tuner.rounds >= 2
    assert steps / machine.now > 0.985 / one


def test_a_fixed_count_is_never_changed(fake_counts):
    machine = FakeMachine({1: 1e-3, 2: 5e-3})
    tuner = machine.tuner([2])
    machine.run(tuner, 2000)
    assert tuner.best == 2 and tuner.steps_at == {2: 20000} and tuner.switches == 0


def test_an_idle_machine_pays_for_the_first_measurement_only(fake_counts):
    """Where the most threads are fastest and have their cores to themselves, one round of
    probes is made and no other."""
    machine = FakeMachine({1: 2e-3, 2: 1.1e-3}, use=1.0)
    tuner = machine.tuner([1, 2])
    machine.run(tuner, 60000)  # about 11 minutes of fake running
    assert tuner.best == 2 and tuner.rounds == 1
    assert tuner.steps_at[2] / sum(tuner.steps_at.values()) > 0.999
    machine.use = 0.6  # then another process takes a core: the next interval probes again
    machine.seconds_per_step = {1: 2.1e-3, 2: 4e-3}
    machine.run(tuner, 60000)
    assert tuner.best == 1 and tuner.rounds > 1


def test_the_first_piece_is_not_measured(fake_counts):
    """The first piece may include compilation: a slow first piece does not decide the choice."""
    machine = FakeMachine({1: 2e-3, 2: 1e-3})
    tuner = machine.tuner([1, 2])
    tuner.start()
    machine.now += 30.0  # compiling
    tuner.stop(10)
    machine.run(tuner, 500)
    assert tuner.best == 2


@pytest.mark.parametrize("bad", [0, -1, 10 ** 6, 1.5, True, "many"])
def test_bad_thread_settings_are_refused(bad, restore_threads):
    with pytest.raises(SpecError, match="threads"):
        th.use_threads(bad)


def test_report_says_what_ran(restore_threads):
    th.use_threads(1)
    report = th.thread_report()
    assert report["thread_policy"] == "1" and report["threads"] == 1
    th.use_threads("auto")
    assert th.thread_report()["thread_policy"] == "auto"


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_switching_counts_mid_run_changes_no_result(monkeypatch, restore_threads):
    """A run whose thread count changes every few pieces ends bit for bit where a one-thread run
    ends."""
    from tests.helpers import lattice_packing, make_sim

    def run(setting, window):
        monkeypatch.setattr(th, "WINDOW_SECONDS", window)
        monkeypatch.setattr(th, "FIRST_PROBE_SECONDS", window)
        monkeypatch.setattr(th, "FULL_USE", 2.0)  # (never skip a round)
        th.use_threads(setting)
        pos, radii, lo, hi = lattice_packing(6, 5, 5, radius=0.01, spread=0.05, overlap=0.004, seed=5)
        sim = make_sim(pos, radii, box=(lo, hi), damping=0.1, gravity=(0.0, 0.0, -9.81), skin=2e-4,
                       vel=np.random.default_rng(5).normal(0.0, 0.1, pos.shape))
        sim.walls.vel[sim.walls.index("z+")] = -0.5
        sim.run(600)
        return sim, th.POLICY.tuner

    one, _ = run(1, 0.25)
    switching, tuner = run("auto", 0.0)  # a new window and a new choice after every piece
    assert tuner.switches > 10 and min(tuner.steps_at.values()) > 50
    for name in ("pos", "vel", "angvel", "ori", "force", "torque"):
        assert np.array_equal(one.spheres.by_id(name), switching.spheres.by_id(name)), name
    assert np.array_equal(one.walls.force, switching.walls.force)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
@pytest.mark.parametrize("boundary", ["membrane", "sleeve"])
def test_a_membrane_run_cut_into_pieces_at_switching_counts_changes_no_result(sample, boundary, monkeypatch,
                                                                              restore_threads):
    """The membrane's node travel is recomputed at the start of each piece of the loop: more and
    shorter pieces, run at changing thread counts, give the same state bit for bit."""
    from tests.helpers import load_sim
    from granulab.config import TestSpec
    from granulab.lab.compression import setup_test

    def run(setting, window):
        monkeypatch.setattr(th, "WINDOW_SECONDS", window)
        monkeypatch.setattr(th, "FIRST_PROBE_SECONDS", window)
        monkeypatch.setattr(th, "FULL_USE", 2.0)  # (never skip a round)
        th.use_threads(setting)
        sim = load_sim(sample)
        setup_test(sim, TestSpec(boundary=boundary, membrane={"seating_steps": 200}))
        sim.run(400)
        return sim, th.POLICY.tuner

    one, _ = run(1, 0.25)
    switching, tuner = run("auto", 0.0)
    assert tuner.switches > 10
    for name in ("pos", "vel", "angvel", "force"):
        assert np.array_equal(one.spheres.by_id(name), switching.spheres.by_id(name)), name
    assert np.array_equal(one.membrane.node_pos, switching.membrane.node_pos)
    assert np.array_equal(one.walls.force, switching.walls.force)
