"""How many numba threads the step loop uses: a fixed count, or "auto" (the default).

Why "auto": the step loop opens several parallel regions per step, and each ends at a barrier
where every thread waits for the slowest. When another process keeps one of two cores busy, the
thread that shares its core gets only part of it and the other spins at every barrier waiting
for it: two threads then ran at a tenth of one thread's speed on the benchmark packing. No
setting chosen before the run knows what the machine will be doing during it, so "auto"
measures: it starts at one thread, runs the loop at each candidate count for a short window (a
tenth of a second; a probe that runs at less than half the chosen count's rate ends after its
first piece of two steps), keeps the fastest, and measures again from time to time (after 3 s of
running, then at doubling intervals up to a minute while the choice holds; back to 3 s when it
changes). A later measurement is skipped while the chosen count is the most and its threads
have their cores to themselves (CPU time per thread at least FULL_USE of the wall time), so an
idle machine pays for the first one only. Results do not depend on the thread count (each pair
row belongs to one thread, and every sum is taken in a fixed order), so switching counts mid-run
changes no result.

    from granulab.engine.threads import use_threads, thread_report
    use_threads(1)          # a fixed count, as `--threads 1`
    use_threads("auto")     # measure and pick (the default)
    thread_report()         # {"threading_layer": "omp", "thread_policy": "auto", ...}

The OpenMP runtime's idle threads spin for a while at the end of each parallel region before
they sleep (GNU OpenMP: OMP_WAIT_POLICY, GOMP_SPINCOUNT). Spinning is what makes two threads fast
on an idle machine; the measurement above is what protects a busy one. A user's own settings of
those variables are left as they are.
"""

from __future__ import annotations

import os
import time

import numba

AUTO = "auto"
WINDOW_SECONDS = 0.1       # s: each measurement window at one thread count
PROBE_PIECE = 2            # steps of a piece at a count not measured yet (two threads beside a busy
                           # process can run at a tenth of one thread's speed)
PROBE_GIVE_UP = 0.5        # a probe that runs below this fraction of the chosen count's rate ends at once
FIRST_PROBE_SECONDS = 3.0  # s of running before the choice is measured again
MAX_PROBE_SECONDS = 60.0   # s: the longest interval between two measurements
SETTLED_PIECE_SECONDS = 0.5  # s: the longest piece of the loop between two rounds of probes
SWITCH_GAIN = 1.05         # another count must be this much faster to take over
FULL_USE = 0.9             # CPU use per thread above which the threads had their cores to themselves


def available_cores() -> int:
    """The cores this process may run on (os.sched_getaffinity, where the system has it)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


def available_threads() -> int:
    """The numba threads this process may use: numba's pool size, at most available_cores()."""
    return max(1, min(int(numba.config.NUMBA_NUM_THREADS), available_cores()))


class ThreadTuner:
    """Chooses the thread count of the step loop from measured steps/s (see the module doc).

    ``counts``: the candidate thread counts. Call :meth:`start` before a piece of the loop (it
    sets numba's count) and :meth:`stop` with the steps that piece ran after it.
    """

    def __init__(self, counts: list[int], clock=time.perf_counter, cpu_clock=time.process_time):
        self.counts = sorted(set(counts))
        self.clock, self.cpu_clock = clock, cpu_clock
        self.current = self.counts[0]  # the fewest first: never the slowest start on a busy machine
        self.best = self.current
        self.rate: dict[int, float] = {}  # steps/s of the last window at each count
        self.use: dict[int, float] = {}   # CPU seconds / (seconds × threads) of that window
        self.steps_at: dict[int, int] = {c: 0 for c in self.counts}
        self.switches = 0
        self.rounds = 0  # rounds of probes begun
        self._to_probe: list[int] = []
        self._window = [0, 0.0, 0.0]  # steps, seconds, CPU seconds
        self._skip_next = True  # the first piece may include compilation and the threads' start
        self._running_since = None
        self._interval = FIRST_PROBE_SECONDS
        self._t0 = self._cpu0 = 0.0

    def piece_steps(self) -> int:
        """The most steps one piece of the loop should run, so that a window holds a few pieces
        (unbounded with a single candidate)."""
        if len(self.counts) == 1:
            return 2 ** 62
        rate = self.rate.get(self.current)
        if rate is None:
            return PROBE_PIECE
        # settled: pieces of up to SETTLED_PIECE_SECONDS (each call of the loop costs a little)
        seconds = SETTLED_PIECE_SECONDS if self._running_since is not None else WINDOW_SECONDS / 4
        return max(PROBE_PIECE, int(rate * seconds))

    def reset_counts(self) -> None:
        """Start counting the steps per thread count anew (a new run); what was measured stays."""
        self.steps_at = {c: 0 for c in self.counts}
        self.switches = 0

    def start(self) -> int:
        numba.set_num_threads(self.current)
        self._t0, self._cpu0 = self.clock(), self.cpu_clock()
        return self.current

    def stop(self, steps: int) -> None:
        seconds, cpu = self.clock() - self._t0, self.cpu_clock() - self._cpu0
        self.steps_at[self.current] += int(steps)
        if len(self.counts) == 1:
            return
        if self._skip_next or steps <= 0:
            self._skip_next = False
            return
        w = self._window
        w[0] += int(steps)
        w[1] += seconds
        w[2] += cpu
        if w[1] < WINDOW_SECONDS and not self._hopeless_probe():
            return
        self.rate[self.current] = w[0] / w[1]
        self.use[self.current] = w[2] / (w[1] * self.current)
        self._window = [0, 0.0, 0.0]
        self._next()

    def _hopeless_probe(self) -> bool:
        """Whether the window under way probes another count than the chosen one and already runs
        at less than PROBE_GIVE_UP of the chosen count's rate: it cannot win, and on a busy machine
        each of its steps costs up to ten of the chosen count's, so it ends after its first piece."""
        best_rate = self.rate.get(self.best)
        steps, seconds = self._window[0], self._window[1]
        return (self.current != self.best and best_rate is not None and seconds > 0
                and steps / seconds < PROBE_GIVE_UP * best_rate)

    def _next(self) -> None:
        """A window ended: begin the first round of probes, probe the next candidate, settle on
        the fastest, or, after running the chosen count for the interval, begin a new round."""
        if self.rounds == 0:
            self._begin_round(always=True)
        elif self._to_probe:
            self._switch(self._to_probe.pop(0))
        elif self._running_since is None:  # a round of probes ended: choose
            fastest = max(self.rate, key=self.rate.get)
            choice = fastest if self.rate[fastest] > SWITCH_GAIN * self.rate.get(self.best, 0.0) else self.best
            if choice != self.best:
                self.best = choice
                self._interval = FIRST_PROBE_SECONDS
            else:
                self._interval = min(2 * self._interval, MAX_PROBE_SECONDS)
            self._switch(self.best)
            self._running_since = self.clock()
        elif self.clock() - self._running_since >= self._interval:
            self._begin_round()

    def _begin_round(self, always: bool = False) -> None:
        """Probe the other counts (the window just ended measured the chosen one as it runs now).
        Not when the chosen count is the most and its threads had their cores to themselves
        (CPU use of FULL_USE or more): nothing can then be faster, and a probe costs time."""
        if not always and self.best == self.counts[-1] and self.use.get(self.best, 0.0) >= FULL_USE:
            self._running_since = self.clock()
            self._interval = min(2 * self._interval, MAX_PROBE_SECONDS)
            return
        self.rounds += 1
        self._to_probe = [c for c in self.counts if c != self.best]
        self._running_since = None
        self._switch(self._to_probe.pop(0))

    def _switch(self, count: int) -> None:
        # (the first piece after a switch is measured: waking the threads costs microseconds)
        if count != self.current:
            self.switches += 1
        self.current = count


class ThreadPolicy:
    """The process's setting: a fixed count, or a ThreadTuner for "auto"."""

    def __init__(self):
        self.setting: int | str = AUTO
        self.tuner: ThreadTuner | None = None

    def set(self, threads: int | str | None) -> None:
        self.setting = AUTO if threads is None else threads
        self.tuner = None

    def tuner_for_run(self) -> ThreadTuner:
        """The tuner of the step loop (a fixed count is a tuner with one candidate)."""
        if self.tuner is None:
            if self.setting == AUTO:
                n = available_threads()
                counts = sorted({1, n} | ({n // 2} if n >= 4 else set()))
            else:
                counts = [int(self.setting)]
            self.tuner = ThreadTuner(counts)
        return self.tuner


POLICY = ThreadPolicy()


def use_threads(threads: int | str | None = AUTO) -> int | str:
    """Set the step loop's threads: a whole number in 1 .. available_threads(), or "auto" / None
    (measure and pick). Returns the setting. A bad value is a SpecError naming ``threads``."""
    from ..errors import SpecError

    available = available_threads()
    if threads is None or threads == AUTO:
        POLICY.set(AUTO)
        return AUTO
    if isinstance(threads, str) and threads.strip().isdigit():
        threads = int(threads)
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= available:
        raise SpecError("threads", threads, f"'auto' or a thread count in 1 .. {available} (the cores this process "
                                            f"may use; NUMBA_NUM_THREADS caps it)")
    POLICY.set(threads)
    numba.set_num_threads(threads)
    return threads


def threading_layer() -> str:
    """numba's threading layer ("omp", "tbb" or "workqueue"; "not started" before the first
    parallel loop ran)."""
    try:
        return numba.threading_layer()
    except ValueError:
        return "not started"


def thread_report() -> dict:
    """What ran: the threading layer, the policy, the candidate counts, how many steps ran at each
    and how often the count changed (for summary.json and ``granulab bench --json``)."""
    tuner = POLICY.tuner
    report = dict(threading_layer=threading_layer(), thread_policy=str(POLICY.setting),
                  threads_available=available_threads())
    if tuner is not None:
        report.update(threads=tuner.best, thread_counts=tuner.counts,
                      steps_per_thread_count={str(c): n for c, n in tuner.steps_at.items()},
                      thread_switches=tuner.switches)
    else:
        report.update(threads=int(POLICY.setting) if POLICY.setting != AUTO else available_threads())
    return report
