"""A global search over a slew's local optima: many starts screened cheaply, the best few refined.

The slew is not convex and IPOPT stops at the optimum nearest its start, so which starts are tried
decides the answer. A plain multi-start solves every start on the full grid (about 1 s each on the
reference problem, 55 to 80 s for a start that never converges) and so can afford only a few.
:func:`global_search` instead:

1. **screens** many starts on a coarse grid (the same slew on ``intervals / SearchSettings.coarse``
   intervals with the same RK4 steps per interval: the same compiled interval library, a quarter of
   the variables; each solve capped at ``screen_iter`` iterations, ``relaxed_iter`` on the relaxed
   NLP, below). The starts (:func:`search_starts`) are the steered guesses of every profile with null
   motions of both senses (:data:`NULL_GAINS`), then the documented guess and the eigen-axis profiles
   (which never gave the best optimum and seldom solve on the coarse path-bounded grid); with a free
   duration each is also started at several durations. The long way round is left out: it never
   converged on the problems tried (300 deg in 20 s) and took 55 to 80 s a start;
2. **stops** screening when the ``watch`` best distinct screened optima (the best one, by default) have
   not changed over the last ``patience`` screened starts (or when ``screen_max`` starts are screened);
3. **refines** the ``refine`` best distinct screened optima on the full grid, each from its coarse
   solution interpolated onto the full grid (states linear between the coarse nodes, torques held);
   with a free duration screened at fixed durations, the best screen of each duration is among them,
   and the best refined slew is stretched to each other screened duration and solved at it: each
   refinement at its fixed duration, and on the NLP bounded at the nodes only (``MultipleShooting(
   substep_bounds=False)``) the best refined slew solved once more in the free NLP from there, the
   better of the two kept (with ``relaxed=False`` on the path-bounded NLP, the former rule: refined in
   the free NLP, each stretch solved at its duration and then free, the better kept);
4. on the path-bounded NLP (``MultipleShooting(substep_bounds=True)``, the default), **polishes**: steps
   1 to 3 run on its relaxation, the same NLP with the path bounds held at the nodes only
   (:meth:`vscmg.ocp.method.MultipleShooting.node_bounded`: the same compiled library), and the
   ``polish`` best distinct refined optima of the relaxation are solved on the full path-bounded grid,
   each from its relaxed optimum (the next ``polish`` when none of them solves; the screens refined,
   interpolated, when no refinement solved). A free duration screened at fixed durations is refined at
   fixed durations too (each screen at its own, each stretch at its), each of the ``polish`` best
   relaxed optima polished at its duration, and the best polished slew solved once more in the free
   NLP from there, the better of the two kept (a slew at a duration within the bounds is a slew of the
   free problem);
5. returns the best refined (or polished) optimum, with a :class:`SearchReport`: the distinct optima
   found (full grid, relaxed full grid and screen), how many starts reached each, and why the screening
   stopped;
6. on the path-bounded NLP with a fixed duration (``SearchSettings.path_screen``, the default), then
   **searches again** by the former rule, screened and refined on the path-bounded NLP itself (steps 1
   to 3, ``path_refine`` refined), and keeps the better of the two searches (the first on a tie); the
   report is the first's, with the second's as ``path_search`` and both searches' full-grid optima.

The coarse grid's optima are not the full grid's, but neighbours of them: ranked on the coarse grid
and refined, the best few hold the full grid's best (docs/slew.md measures this). That held for the
relaxed NLP, not for the path-bounded one, whose coarse screen misranks (measured on the reference
slew, 60 deg about b1 in 20 s, and on 45 deg about b3 in 12 s, the reference spacecraft and limits):

* screened on the coarse path-bounded NLP and refined on it (the former rule), the reference slew's
  search stopped at 6.86570 (13 starts screened, 4 refined, 22 s of CPU) and the b3 slew at 41.875,
  2.1 % and 3.9 % above the best known (6.72696: the steered cubic and sine starts with null gain -3
  solved directly on the full grid; 40.310: the steered quintic with null gain +6, the same). Every
  one of the 48 starts screened on the coarse path-bounded grid: the reference's best screen (the
  steered sine with null gain -3, 7.919) refines from its coarse solution to 7.311, although the
  start itself solved on the full grid reaches 6.72696;
* the relaxed screen is cheaper (the reference's 48 starts at 150 iterations: 0.3 to 1.6 s of CPU a
  start, median 0.7, against 0.5 to 3.6 s, median 1.4) and its refined optima polish onto the best
  known ones: the reference's best relaxed optimum, 6.54558 (the
  steered sine with null gain -2), polishes to 6.72696, the b3 slew's, 39.998 (steered quintic, +4), to
  40.310; on 75 deg about (0.3, -0.5, 0.8) in 20 s both rules give 9.30233. Polishing from the relaxed
  *full-grid* optimum, not from the relaxed coarse screen, is what ranks: from the coarse screens
  directly the reference's best two relaxed screens polish to 7.362 and 7.313 (one middling screen,
  the steered quintic with null gain +1, to 6.57436, the lowest known; nothing ranks it first);
* relaxed screens get 300 iterations (``relaxed_iter``), not 150: at 150 the b3 slew's steered
  quintic starts with null gains +4 and +6 stopped unsolved, at 300 they solve (in about 195
  iterations) to 42.134, its best screen by far (the next, 49.46).

Neither screen ranks well on every problem, which is why the search runs both (step 6). On the seed's
three devices (examples/problems/seed3_slew30.toml, 30 deg in 30 s) the relaxed search stops at
0.68918 and its screen never reaches the basin of the best known optimum: every one of its 48 starts
screened with the bounds at the nodes, refined and polished, the best is 0.41900; the path-bounded
screen of the steered quintic with null gain +4 (the 14th start) is 0.41000 and refines to 0.39720,
the best of an exhaustive run (every start by nine routes: both screens, both NLPs solved directly
on the full grid, the refinements and polishes of each). On the reference slew the second search
(13 screened, 2 refined) finds 6.86570 and the relaxed one's 6.72696 is kept. The second search
costs about as much as the first (the reference: 26 s of CPU, then 23 s more).

A free duration is refined and polished at fixed durations because the free NLP's solves slide to
interior stationary durations. On the reference slew with no time weight over [4, 40] s (whose
torque cost cannot rise with the duration in continuous time: a slew that ends early can rest),
refined in the free relaxed NLP the three best screens (all at 18.57 s) slid to 22.1, 21.2 and 23.1 s;
the best of them
(6.22699) stretched to 40 s slid again, in its free solve, to 31.35 s (5.53096), and polished there it
ended at 5.91525. Refined at its screened duration instead, the best screen (6.76158, the steered
quintic with null gain -2) stretched to 40 s solves there to 3.15018 with the bounds at the nodes and
polishes at 40 s to 3.79750; the free solve from that slides to 36.66 s and 3.91855, so the fixed one is
kept. The former rule (screened and refined on the path-bounded NLP, refined in the free NLP) reached
40 s with 5.41447 in 147 s of CPU; this one 3.79750 in 50 to 76 s. With ``time_weight = 0.1`` the
free polish moves the 40 s slew to 35.12 s (7.50723, against 7.79750 at 40 s); the former rule stopped
at 20.44 s with 8.77494 (176 s of CPU; this rule 72 s).

A fixed duration no screened start can meet is diagnosed, not left to IPOPT's iteration limit: the
minimum time under the limits is solved (:func:`minimum_time`) and, when it exceeds the duration, the
solution carries ``diagnosis`` "infeasible: these limits need at least X s" (``vscmg slew`` prints it
and exits 1); when it does not, the slew is solved on the full grid from the minimum-time slew
stretched to the duration.
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
import time
from dataclasses import dataclass

import numpy as np

from .continuation import stretched
from .guess import StartSpec, Trajectory, eigen_axis_guess, steered_guess
from .nlp import SIGMA_BOUND, SolveRequest
from .problem import SlewProblem
from .solution import SlewSolution, StartReport

PROFILE_ORDER = ("cubic", "quintic", "sine")
NULL_GAINS = (0.0, -2.0, 2.0, -4.0, 4.0, -1.0, 1.0, -3.0, 3.0, -6.0, 6.0, -0.5, 0.5, -1.5, 1.5)
"""Null-motion gains of the steered starts, in the order they are screened (:func:`vscmg.ocp.guess.steered_guess`):
both senses in turn (< 0 towards singular arrays, > 0 away from them), coarse to fine over the range
(2, 4, then 1, 3, 6, then 0.5, 1.5), so that a search stopped early has tried weak and strong null
motions of both senses. The former order (0, -2, +2, -1.5, +1, -3, -1, +0.5, +3, -0.5, +1.5, -4, +4,
-6, +6: the gains of the best optima first) put the strong gains last: the 45 deg about b3 slew's best
screen (null gain +4) was the 38th start, and the search stopped after 15."""
DISTINCT_RTOL = 1e-6  # two optima whose objectives agree to this (relative) are counted as one
SCREEN_RTOL = 1e-4
"""Two screened optima whose objectives agree to this (relative) are counted as one: the screen stops
short of full convergence on a coarse grid, and on the 45 deg about b3 slew the same optimum screened
from different starts came out 1.5e-6 apart, which kept the stopping rule going and refined one optimum
twice."""


@dataclass(frozen=True)
class SearchSettings:
    """How :func:`global_search` screens and refines (the defaults are ``vscmg slew``'s)."""

    coarse: int = 4  # the screen's grid has intervals / coarse intervals (at least COARSE_MIN)
    screen_iter: int = 150  # IPOPT iterations per screened start
    relaxed_iter: int = 300  # the same on the NLP bounded at the nodes (the relaxed one; cheaper iterations)
    screen_min: int = 10  # starts screened before the stopping rule may stop
    screen_max: int = 48  # starts screened at most
    patience: int = 10  # stop when the watch best screened optima are unchanged over this many starts
    watch: int = 1  # distinct screened optima (the best first) the stopping rule watches
    refine: int = 4  # distinct screened optima refined on the full grid
    refine_iter: int = 500  # IPOPT iterations per refinement
    durations: int = 3  # free duration: each start at this many durations (geometric in the bounds)
    free_screen: bool = False  # free duration: screen in the free NLP from each duration, not at fixed ones
    relaxed: bool = True  # path-bounded NLP: screen and refine on the relaxed NLP, then polish (a free duration
    # too, when screened at fixed durations: refined and polished at fixed durations, then polished free)
    polish: int = 2  # relaxed: distinct refined optima solved on the path-bounded NLP (more when none solves)
    path_screen: bool = True  # relaxed, fixed duration: then a second search screened and refined on the
    # path-bounded NLP itself (the former rule, path_refine refined), the better of the two kept
    path_refine: int = 2  # the second search's refinements

    def __post_init__(self):
        for name in ("coarse", "screen_iter", "relaxed_iter", "screen_min", "screen_max", "patience", "watch", "refine",
                     "refine_iter", "durations", "polish", "path_refine"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"SearchSettings.{name} must be a whole number >= 1, got {v!r}")


COARSE_MIN = 12  # intervals of the coarsest screen grid (a problem on fewer is screened on its own grid)


@dataclass(frozen=True)
class SearchStart:
    """One start of the search: how its guess is made and the duration it starts at."""

    spec: StartSpec
    duration: float

    @property
    def name(self) -> str:
        return self.spec.name if self.duration is None else f"{self.spec.name}, T0 = {self.duration:.4g} s"


@dataclass(frozen=True)
class Optimum:
    """A distinct optimum the search reached: its objective (and duration), and how many starts got there."""

    objective: float
    duration: float  # [s]
    torque_cost: float  # [N^2 m^2 s] the objective less its time term
    count: int
    starts: tuple[str, ...]  # the starts that reached it (their names)

    def as_dict(self) -> dict:
        return {"objective": self.objective, "duration": self.duration, "torque_cost": self.torque_cost,
                "count": self.count, "starts": list(self.starts)}


@dataclass(frozen=True)
class SearchReport:
    """What :func:`global_search` did: the starts screened and refined, the optima, why it stopped."""

    screened: int
    screen_intervals: int
    refined: int
    intervals: int
    stop: str  # why the screening stopped
    optima: tuple[Optimum, ...]  # distinct full-grid optima, best first
    screen_optima: tuple[Optimum, ...]  # distinct coarse-grid optima, best first
    screen_failed: int  # screened starts IPOPT did not solve
    cpu_s: float  # process CPU seconds of the search (every thread)
    wall_s: float
    minimum_time: float | None = None  # [s] the minimum time found, when it was solved (diagnosis)
    relaxed: bool = False  # screened and refined on the relaxed NLP (path bounds at the nodes only), then polished
    polished: int = 0  # relaxed: the refined optima solved on the path-bounded NLP
    relaxed_optima: tuple[Optimum, ...] = ()  # relaxed: the distinct refined optima of the relaxed NLP, best first
    path_search: SearchReport | None = None  # the second search's report (screened and refined on the
    # path-bounded NLP: SearchSettings.path_screen); then ``optima`` are both searches', the CPU and wall both

    def as_dict(self) -> dict:
        return {"screened": self.screened, "screen_intervals": self.screen_intervals, "refined": self.refined,
                "intervals": self.intervals, "stop": self.stop, "optima": [o.as_dict() for o in self.optima],
                "screen_optima": [o.as_dict() for o in self.screen_optima], "screen_failed": self.screen_failed,
                "cpu_s": self.cpu_s, "wall_s": self.wall_s, "minimum_time": self.minimum_time,
                "relaxed": self.relaxed, "polished": self.polished,
                "relaxed_optima": [o.as_dict() for o in self.relaxed_optima],
                "path_search": self.path_search.as_dict() if self.path_search is not None else None}


def search_starts(problem: SlewProblem, settings: SearchSettings) -> list[SearchStart]:
    """The search's starts in the order they are screened (the same every run): the steered profiles
    with the null gains of :data:`NULL_GAINS` in turn, then the documented guess and the eigen-axis
    cubic and sine profiles; with a free duration, each at ``settings.durations`` durations from
    ``duration_max`` down, geometric in the bounds (D = duration_max (duration_min / duration_max)^(j/k),
    j = 0 .. k - 1: the longest allowed, where an objective without time weight has its optimum, and
    never the shortest, which the limits rarely allow)."""
    specs = []
    for gain in NULL_GAINS:
        for shape in PROFILE_ORDER:
            name = f"steered {shape}" + (f", null motion gain {gain:+g}" if gain else "")
            specs.append(StartSpec(name, "steered", shape, gain))
    specs += [StartSpec("eigen-axis quintic (documented)", "eigen-axis", "quintic"),
              StartSpec("eigen-axis cubic", "eigen-axis", "cubic"),
              StartSpec("eigen-axis sine", "eigen-axis", "sine")]
    if not problem.free_duration:
        return [SearchStart(s, None) for s in specs][:settings.screen_max]
    lo, hi = problem.duration_min, problem.duration_max
    k = settings.durations
    if settings.free_screen:  # starts of the free NLP: the geometric midpoints of k equal parts
        ds = [lo * (hi / lo) ** ((j + 0.5) / k) for j in range(k)]
    else:
        ds = [hi * (lo / hi) ** (j / k) for j in range(k)]  # hi first, never lo
    return [SearchStart(s, d) for s in specs for d in ds][:settings.screen_max]


def resample(traj: Trajectory, intervals: int) -> Trajectory:
    """A trajectory on ``intervals`` equal intervals from one on another grid of the same duration:
    the states linear between the old nodes, each new interval's torques those of the old interval
    holding its midpoint."""
    n_old = traj.u.shape[0]
    t_old = np.linspace(0.0, 1.0, n_old + 1)
    t_new = np.linspace(0.0, 1.0, intervals + 1)
    x = np.column_stack([np.interp(t_new, t_old, traj.x[:, j]) for j in range(traj.x.shape[1])])
    k = np.minimum(((np.arange(intervals) + 0.5) / intervals * n_old).astype(int), n_old - 1)
    return Trajectory(x, traj.u[k].copy())


def coarse_intervals(problem: SlewProblem, settings: SearchSettings, duration: float | None = None) -> int:
    """The screen's intervals: ``intervals / coarse``, at least :data:`COARSE_MIN`, never more than the
    problem's own. A free duration's screen at ``duration`` keeps the interval length of the screen at
    the guess's duration (the geometric mean of the bounds): the intervals grow with the duration, so a
    long screen is not on steps too long for RK4 (the reference spacecraft's gimbal nutation, about 4
    rad/s, leaves RK4's stability region on 0.8 s steps)."""
    n = problem.intervals / settings.coarse
    if duration is not None and problem.free_duration:
        n *= duration / problem.duration
    return min(problem.intervals, max(COARSE_MIN, math.ceil(n)))


def _distinct(items: list[tuple[str, SlewSolution]], rtol: float = DISTINCT_RTOL) -> tuple[Optimum, ...]:
    """Group (start name, solution) by objective to ``rtol`` (relative), best first."""
    groups: list[list] = []
    for name, s in sorted(items, key=lambda r: r[1].objective):
        f = s.objective
        if groups and abs(f - groups[-1][0]) <= rtol * max(1.0, abs(groups[-1][0])):
            groups[-1][3].append(name)
        else:
            groups.append([f, s.duration, s.torque_cost(), [name]])
    return tuple(Optimum(f, d, q, len(names), tuple(names)) for f, d, q, names in groups)


class _Pool:
    """Runs solves of one method in threads, each thread on its own IPOPT instance (slot), results in
    submission order."""

    def __init__(self, workers: int, stop: threading.Event):
        from concurrent.futures import ThreadPoolExecutor

        self.workers = workers
        self.stop = stop
        self._slots = list(range(workers))
        self._lock = threading.Lock()
        self._ex = ThreadPoolExecutor(workers)

    def map(self, fn, items: list) -> list:
        def one(item):
            with self._lock:
                slot = self._slots.pop()
            try:
                return fn(item, slot)
            finally:
                with self._lock:
                    self._slots.append(slot)

        futures = [self._ex.submit(one, it) for it in items]
        try:
            return [f.result() for f in futures]
        except BaseException:  # SIGINT, SIGTERM: queued solves dropped, running ones stop at their next iteration
            self.stop.set()
            self._ex.shutdown(wait=True, cancel_futures=True)
            raise

    def close(self) -> None:
        self._ex.shutdown(wait=True, cancel_futures=True)


class _Solver:
    """The pieces every solve of the search shares: the method, the start state, the path."""

    def __init__(self, method, problem: SlewProblem, stop: threading.Event | None = None):
        self.method = method
        self.bound = SIGMA_BOUND
        x0 = method.start_state(problem)
        self.path = method.path(problem)
        x0[problem.layout.sigma_BN] = self.path.sigma_start
        self.x0 = x0
        self._arr = None
        self.stop = stop or threading.Event()  # set by the pool on an exception: every running solve stops

    def guess(self, problem: SlewProblem, start: SearchStart) -> Trajectory:
        spec, p = start.spec, problem
        T = p.duration if start.duration is None else start.duration
        if spec.kind == "steered":
            if self._arr is None:
                self._arr = self.method.array_data(p)
            return steered_guess(p.layout, self.x0, self.path, p.intervals, T, self._arr, spec.shape,
                                 spec.null_gain, p.gammaDot_max)
        return eigen_axis_guess(p.layout, self.x0, self.path, p.intervals, T, spec.shape)

    def run(self, problem: SlewProblem, guess: Trajectory, name: str, max_iter: int, slot: int) -> SlewSolution:
        tr, _ = self.method.transcribe(problem)
        request = SolveRequest(problem, self.x0, self.path, guess, name, self.bound,
                               ipopt={"max_iter": max_iter, **self.method.ipopt}, slot=slot)
        return self.method.run_request(tr, request, time.perf_counter(), stop=self.stop)


def _at(problem: SlewProblem, duration: float | None) -> SlewProblem:
    """``problem`` whose guesses start at ``duration`` (free duration; clipped into its bounds)."""
    if duration is None or not problem.free_duration:
        return problem
    return problem.replace(duration=min(max(float(duration), problem.duration_min), problem.duration_max))


def global_search(method, problem: SlewProblem, settings: SearchSettings | None = None, workers: int | None = None,
                  progress: bool | None = None) -> SlewSolution:
    """The best optimum of ``problem`` the search finds (module docstring), with ``solution.search`` (a
    :class:`SearchReport`) and ``solution.starts`` (one report per refined start). ``method`` is a
    :class:`vscmg.ocp.MultipleShooting`; ``workers`` threads (default one per core)."""
    settings = settings or SearchSettings()
    first = _search(method, problem, settings, workers, progress)
    second_too = (settings.path_screen and settings.relaxed and method.substep_bounds and not problem.free_duration
                  and first.diagnosis is None and first.search.screen_optima)
    if not second_too:
        return first
    second = _search(method, problem, dataclasses.replace(settings, relaxed=False, refine=settings.path_refine),
                     workers, progress)
    return _merged(first, second)


def _merged(first: SlewSolution, second: SlewSolution) -> SlewSolution:
    """The better of the relaxed search ``first`` and the path-bounded one ``second`` (the first on a tie),
    with ``first``'s report gaining ``second``'s as ``path_search``, both searches' optima and starts, and
    their CPU and wall seconds together."""
    take_second = second.success and (not first.success or second.objective < first.objective)
    best = second if take_second else first
    a, b = first.search, second.search
    groups: list[list] = []  # both searches' full-grid optima, merged to DISTINCT_RTOL
    for o in sorted(a.optima + b.optima, key=lambda o: o.objective):
        f0 = groups[-1][0].objective if groups else None
        if groups and abs(o.objective - f0) <= DISTINCT_RTOL * max(1.0, abs(f0)):
            groups[-1].append(o)
        else:
            groups.append([o])
    optima = tuple(Optimum(g[0].objective, g[0].duration, g[0].torque_cost, sum(o.count for o in g),
                           tuple(n for o in g for n in o.starts)) for g in groups)
    f = best.objective
    starts = tuple(dataclasses.replace(r, best=r.best and (mine is best),
                                       reached_best=bool(r.success and best.success and
                                                         abs(r.objective - f) <= DISTINCT_RTOL * max(1.0, abs(f))))
                   for mine in (first, second) for r in mine.starts)
    report = dataclasses.replace(a, optima=optima, cpu_s=a.cpu_s + b.cpu_s, wall_s=a.wall_s + b.wall_s, path_search=b)
    return dataclasses.replace(best, starts=starts, search=report,
                               construction_s=first.construction_s + second.construction_s,
                               compile_s=first.compile_s + second.compile_s,
                               solve_s=first.solve_s + second.solve_s)


def _search(method, problem: SlewProblem, settings: SearchSettings, workers: int | None,
            progress: bool | None) -> SlewSolution:
    """One search (module docstring, steps 1 to 5) of ``problem`` by ``settings``."""
    from .progress import StartsLine

    cpu0, wall0 = time.process_time(), time.perf_counter()
    t0 = time.perf_counter()
    fixed_screens = problem.free_duration and not settings.free_screen
    # relaxed: screened and refined on the relaxed NLP, polished on the path-bounded one; a free duration
    # screened at fixed durations is refined (and polished) at fixed durations, then solved free from the best
    relaxed = settings.relaxed and method.substep_bounds and (not problem.free_duration or fixed_screens)
    fixed_refine = fixed_screens and (relaxed or not method.substep_bounds)  # not the former rule (relaxed=False)
    final = _Solver(method, problem)  # the problem's own NLP: the result is its optimum
    method.transcribe(problem)  # first: a compile is counted on the method itself
    if relaxed and fixed_screens:  # the polish's fixed-duration solves
        method.transcribe(problem.fixed(problem.duration))
    if relaxed:
        method = method.node_bounded()
    solver = _Solver(method, problem, final.stop) if relaxed else final
    coarse = problem.replace(intervals=coarse_intervals(problem, settings))
    plan = search_starts(problem, settings)
    method.transcribe(coarse)
    if not fixed_refine:  # a free duration refined at fixed durations: the free NLP is the final one's only
        method.transcribe(problem)
    for d in sorted({st.duration for st in plan if st.duration is not None and fixed_screens}):  # not in the threads
        method.transcribe(problem.fixed(d).replace(intervals=coarse_intervals(problem, settings, d)))
    if fixed_screens:  # the stretches' fixed-duration solves (_stretches)
        method.transcribe(problem.fixed(problem.duration))
    construction = time.perf_counter() - t0
    n_workers = max(1, min(len(plan), workers or (os.cpu_count() or 1)))
    pool = _Pool(n_workers, solver.stop)
    line = StartsLine(min(len(plan), settings.screen_max), progress)
    screened: list[tuple[SearchStart, SlewSolution]] = []
    stop = f"every one of the {len(plan)} starts screened"
    try:
        w = problem.effective_time_weight

        iterations = settings.screen_iter if method.substep_bounds else settings.relaxed_iter  # the screens' NLP

        def screen(start: SearchStart, slot: int) -> SlewSolution:
            if start.duration is None or not fixed_screens:
                p = _at(coarse, start.duration)
                return solver.run(p, solver.guess(p, start), start.name, iterations, slot)
            # a free duration is screened at fixed durations (the coarse fixed-time NLP, which IPOPT
            # solves far more often than the free one from these guesses), valued by the free problem's
            # objective, torque cost + time weight x duration
            p = problem.fixed(start.duration)
            p = p.replace(intervals=coarse_intervals(problem, settings, start.duration))
            sol = solver.run(p, solver.guess(p, start), start.name, iterations, slot)
            return dataclasses.replace(sol, objective=sol.objective + w * start.duration)

        last_change = 0
        top: tuple = ()
        pos = 0
        done = False
        while pos < len(plan) and not done:
            batch = plan[pos:pos + n_workers]
            for start, sol in zip(batch, pool.map(screen, batch)):
                screened.append((start, sol))
                line.done(sol)
                now = tuple(o.objective for o in _distinct(
                    [(st.name, s) for st, s in screened if s.success], SCREEN_RTOL)[:settings.watch])
                if now != top:
                    top, last_change = now, len(screened)
                k = len(screened)
                if not top and k >= settings.patience:
                    stop = f"none of the first {k} screened starts solved"
                    done = True
                    break
                if k >= settings.screen_min and k - last_change >= settings.patience:
                    what = "the best screened optimum" if len(top) == 1 else f"the {len(top)} best screened optima"
                    stop = f"{what} unchanged over the last {k - last_change} screened starts"
                    done = True
                    break
            pos += len(batch)
        if not done and len(screened) >= settings.screen_max:
            stop = f"the most starts screened ({settings.screen_max})"
        solved = [(st, s) for st, s in screened if s.success]
        screen_optima = _distinct([(st.name, s) for st, s in solved], SCREEN_RTOL)
        if not solved:
            return _diagnose(final.method, final, problem, coarse, screened, stop, settings, pool, cpu0, wall0,
                             construction)
        picks = _picks(solved, screen_optima, settings.refine, fixed_screens)

        def at_fixed(sv: _Solver, duration: float, guess: Trajectory, name: str, slot: int) -> SlewSolution:
            """Solved at a fixed ``duration``, as a solution of the free problem (valued by its objective)."""
            sol = sv.run(problem.fixed(duration), guess, name, settings.refine_iter, slot)
            return dataclasses.replace(sol, requested=problem, objective=sol.objective + w * duration)

        def refine(item, slot: int) -> SlewSolution:
            st, s = item
            if fixed_refine:  # at the screen's (or the stretch's) duration: the free NLP's
                # refinements slide to interior stationary durations (module docstring)
                guess = stretched(s, st.duration) if st.spec.kind == "given" else resample(s.trajectory,
                                                                                          problem.intervals)
                return at_fixed(solver, st.duration, guess, st.name, slot)
            if st.spec.kind == "given":  # a refined slew stretched to the start's duration (_stretches):
                # solved at that duration, then in the free NLP from there; the better of the two (a slew
                # at a duration within the bounds is a slew of the free problem: on the reference slew the
                # free solve from the 40 s optimum slid to an interior stationary duration, at a higher cost)
                at = solver.run(problem.fixed(st.duration), stretched(s, st.duration), st.name,
                                settings.refine_iter, slot)
                free = solver.run(_at(problem, st.duration), at.trajectory if at.success else
                                  stretched(s, st.duration), st.name, settings.refine_iter, slot)
                f_at = at.objective + w * st.duration
                if at.success and (not free.success or f_at < free.objective):
                    return dataclasses.replace(at, requested=problem, objective=f_at)
                return free
            p = _at(problem, s.duration)
            return solver.run(p, resample(s.trajectory, problem.intervals), st.name, settings.refine_iter, slot)

        def free_polish(picks_: list, sols: list) -> None:
            """The best of ``sols`` (solved at fixed durations) solved in the free NLP from there, appended
            (a local move in the duration; the better of the two is kept, in _result)."""
            ok = [k for k, r in enumerate(sols) if r.success]
            if not ok:
                return
            k_best = min(ok, key=lambda k: sols[k].objective)
            best = sols[k_best]
            what = "polished" if relaxed else "refined"
            spec = StartSpec(f"the best {what} slew ({best.duration:.4g} s), duration free", "given", "free")
            picks_.append((SearchStart(spec, best.duration), picks_[k_best][1]))
            sols += pool.map(lambda item, slot: final.run(_at(problem, best.duration), best.trajectory, spec.name,
                                                          settings.refine_iter, slot), [None])

        refined = pool.map(refine, picks)
        if fixed_screens:  # the best refined slew stretched to the other screened durations, refined again
            more = _stretches(refined, plan)
            if more:
                picks += more
                refined += pool.map(refine, more)
        if relaxed:
            relaxed_optima = _distinct([(picks[k][0].name, r) for k, r in enumerate(refined) if r.success])
            todo = [next((picks[k][0], r) for k, r in enumerate(refined) if r.success and r.objective == o.objective)
                    for o in relaxed_optima]
            if not todo:  # no refinement solved: from the screens refined
                todo = [(st, sc) for st, sc in picks if st.spec.kind != "given"]

            def polish(item, slot: int) -> SlewSolution:  # from the relaxed NLP's optimum
                st, s = item
                traj = s.trajectory if s.trajectory.u.shape[0] == problem.intervals else resample(s.trajectory,
                                                                                                  problem.intervals)
                if fixed_screens:  # at the relaxed optimum's duration (then free from the best: below)
                    return at_fixed(final, s.duration, traj, st.name, slot)
                return final.run(problem, traj, st.name, settings.refine_iter, slot)

            done_picks, polished = [], []
            while todo and not any(r.success for r in polished):  # the best few; more while none solves
                batch, todo = todo[:settings.polish], todo[settings.polish:]
                done_picks += batch
                polished += pool.map(polish, batch)
            if fixed_screens:
                free_polish(done_picks, polished)
            if polished:
                return _result(problem, done_picks, polished, screened, screen_optima, stop, coarse.intervals,
                               construction, cpu0, wall0, refined_count=len(refined),
                               relaxed_optima=relaxed_optima, label="bounds at the nodes")
        if fixed_refine and not relaxed:  # the NLP bounded at the nodes: the best refined slew solved free
            free_polish(picks, refined)
    finally:
        pool.close()
        line.close()
    return _result(problem, picks, refined, screened, screen_optima, stop, coarse.intervals, construction,
                   cpu0, wall0)


def _picks(solved: list, screen_optima: tuple[Optimum, ...], count: int, by_duration: bool) -> list:
    """The screened (start, solution) pairs refined: the first start of each of the ``count`` best distinct
    screened optima. ``by_duration`` (a free duration screened at fixed durations): the best at each
    screened duration first, longest first, then the others by objective. The screens at different
    durations are on different grids and rank badly across them: with no time weight the longest
    slew is the cheapest, yet its screen ranked below a shorter one's on the reference slew."""
    first = [next((st, s) for st, s in solved if st.name == o.starts[0]) for o in screen_optima]
    if by_duration:
        lead = []
        for d in sorted({st.duration for st, _ in first}, reverse=True):
            lead.append(next(k for k, (st, _) in enumerate(first) if st.duration == d))
        first = [first[k] for k in lead] + [it for k, it in enumerate(first) if k not in lead]
    return first[:count]


def _stretches(refined: list, plan: list) -> list:
    """(start, solution) pairs that refine the best refined slew stretched
    (:func:`vscmg.ocp.continuation.stretched`) to each screened duration more than 5 % from its own
    (solved at that duration; by the former rule, then in the free NLP from there too: ``refine`` in
    :func:`global_search`).
    The fixed-duration screens do not rank well across durations, and a slew refined from a long
    screen can land well above the longer slews a good shorter one stretches to: on the reference
    slew with no time weight over [4, 40] s (the former rule, on the path-bounded NLP) the refinements
    from the 40 s screens reached 7.05 and 7.11, the best refined slew (6.07) stretched to 40 s and
    solved there 5.41 (docs/slew.md)."""
    ok = [k for k, r in enumerate(refined) if r.success]
    if not ok:
        return []
    best = refined[min(ok, key=lambda k: refined[k].objective)]
    out = []
    for d in sorted({st.duration for st in plan if st.duration is not None}, reverse=True):
        if abs(d - best.duration) > 0.05 * d:
            spec = StartSpec(f"the best refined slew stretched to {d:.4g} s", "given", "stretched")
            out.append((SearchStart(spec, d), best))
    return out


def _result(problem, picks, refined, screened, screen_optima, stop, screen_intervals, construction, cpu0, wall0,
            minimum_time=None, diagnosis=None, refined_count=None, relaxed_optima=None,
            label="screened") -> SlewSolution:
    """The best of ``refined`` (solved from ``picks``, (start, solution) pairs) with the search's report;
    ``relaxed_optima`` (with ``refined_count`` refinements): ``refined`` are the polished optima of the
    relaxed NLP's; ``label`` names what each start's figure in brackets is."""
    ok = [k for k, r in enumerate(refined) if r.success]
    pool = ok or list(range(len(refined)))
    best_k = min(pool, key=lambda k: (refined[k].objective if ok else refined[k].max_violation()[1], k))
    best = refined[best_k]
    f_best = best.objective
    names = [f"{st.name} ({label} {s.objective:.8g})" for st, s in picks]
    reports = tuple(StartReport(name=names[k], status=r.status, success=r.success, objective=r.objective,
                                iterations=r.iterations, solve_s=r.solve_s,
                                reached_best=bool(r.success and best.success and
                                                  abs(r.objective - f_best) <= DISTINCT_RTOL * max(1.0, abs(f_best))),
                                best=k == best_k) for k, r in enumerate(refined))
    relaxed = relaxed_optima is not None
    report = SearchReport(
        screened=len(screened), screen_intervals=screen_intervals,
        refined=len(refined) if refined_count is None else refined_count, intervals=problem.intervals,
        stop=stop, optima=_distinct([(picks[k][0].name, r) for k, r in enumerate(refined) if r.success]),
        screen_optima=screen_optima, screen_failed=sum(not s.success for _, s in screened),
        cpu_s=time.process_time() - cpu0, wall_s=time.perf_counter() - wall0, minimum_time=minimum_time,
        relaxed=relaxed, polished=len(refined) if relaxed else 0, relaxed_optima=relaxed_optima or ())
    return dataclasses.replace(best, starts=reports, search=report, construction_s=construction,
                               solve_s=time.perf_counter() - wall0 - construction, diagnosis=diagnosis,
                               guess=picks[best_k][0].name if picks else best.guess)


MIN_TIME_SPAN = 40.0  # a fixed duration's minimum-time search spans durations up to this many times it
MIN_TIME_SETTINGS = SearchSettings(screen_min=6, patience=6, watch=2, screen_max=24, refine=2, durations=1,
                                   free_screen=True)
"""The minimum-time search of a fixed-duration problem (:func:`minimum_time`): few starts (the
fastest slew is far less sensitive to the start than the torque optimum), screened in the free NLP
from the geometric mean of the bounds, the duration asked (screened at fixed durations, or from the
asked duration as the shortest, the reference slew at 5 s found no minimum-time slew)."""


def minimum_time(method, problem: SlewProblem, shortest: float | None = None, settings: SearchSettings | None = None,
                 workers: int | None = None) -> SlewSolution:
    """The minimum-time slew under ``problem``'s limits: :func:`global_search` on the objective "time"
    with the duration free in [``shortest``, 40 duration] (``shortest`` default: duration / 40)."""
    T = problem.duration
    lo = T / MIN_TIME_SPAN if shortest is None else float(shortest)
    p = problem.replace(duration="free", duration_min=lo, duration_max=T * MIN_TIME_SPAN, objective="time",
                        time_weight=0.0)
    return global_search(method, p, settings or MIN_TIME_SETTINGS, workers, False)


def _diagnose(method, solver, problem, coarse, screened, stop, settings, pool, cpu0, wall0, construction):
    """No screened start solved: solve the minimum time; below it, say so; above it, solve from it."""
    pool.close()
    fastest = None if problem.free_duration else minimum_time(method, problem)
    picks = [(st, s) for st, s in screened[:1]]
    if fastest is None or not fastest.success:
        why = None if fastest is None else "the minimum-time solve found no slew either"
        return _result(problem, picks, [s for _, s in screened[:1]], screened, (), stop, coarse.intervals,
                       construction, cpu0, wall0, None, why)
    T = fastest.duration
    if problem.duration < T * (1 - 1e-6):
        return _result(problem, picks, [s for _, s in screened[:1]], screened, (), stop, coarse.intervals,
                       construction, cpu0, wall0, T, f"infeasible: these limits need at least {T:.6g} s (the "
                                                     f"minimum-time slew found; {problem.duration:g} s asked)")
    start = SearchStart(StartSpec("the minimum-time slew, stretched", "given", "minimum time"), None)
    sol = solver.run(problem, stretched(fastest, problem.duration), start.name, settings.refine_iter, 0)
    return _result(problem, [(start, fastest)], [sol], screened, (), stop, coarse.intervals, construction, cpu0,
                   wall0, T)
