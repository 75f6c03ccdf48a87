"""A clock the tests control, for the deadlines of ``experiments.runner`` and ``experiments.reproduce``
(``runner.clock`` is replaced by one), and a trainer whose work takes time on it."""


class FakeClock:
    """Seconds that pass only when a test (or a ``TimedTrainer``) advances ``now_s``."""

    def __init__(self, now_s: float = 1000.0):
        self.now_s = now_s

    def __call__(self) -> float:
        return self.now_s


class TimedTrainer:
    """``inner`` (a ``runner.Trainer``) whose iterations take ``iteration_s`` and evaluations
    ``evaluation_s`` of ``clock``; everything else is ``inner``'s."""

    def __init__(self, inner, clock: FakeClock, iteration_s: float, evaluation_s: float = 0.0):
        self.inner, self.clock, self.iteration_s, self.evaluation_s = inner, clock, iteration_s, evaluation_s

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def iteration(self, state):
        self.clock.now_s += self.iteration_s
        return self.inner.iteration(state)

    def evaluate(self, state, keys):
        self.clock.now_s += self.evaluation_s
        return self.inner.evaluate(state, keys)
