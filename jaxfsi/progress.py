"""A run's progress on stderr, chunk by chunk: on a terminal a bar (tqdm) with the rate and
the time left; otherwise (a log, a batch job) a line every tenth of the run or every 30 s."""

import sys
import time


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class Progress:
    """Progress of ``total`` steps of a run with ``n_particles`` fluid particles (the rate
    in particle-steps/s; 0: in steps/s); ``show``: False nothing, None a bar on a terminal
    only, True a bar on a terminal and log lines otherwise."""

    def __init__(self, total: int, n_particles: int, show: bool | None, stream=None):
        self.stream = sys.stderr if stream is None else stream
        tty = self.stream.isatty()
        self.total, self.n_particles = total, n_particles
        self.bar, self.log = None, bool(show) and not tty
        if tty and show is not False:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="step", file=self.stream, dynamic_ncols=True, leave=True)
        self.t0 = self.last_line = time.perf_counter()
        self.next_line = max(total // 10, 1)

    def update(self, done: int, t: float) -> None:
        """``done`` steps made, the run at time ``t`` [s]."""
        now = time.perf_counter()
        rate = done / max(now - self.t0, 1e-9)
        if self.bar is not None:
            self.bar.update(done - self.bar.n)
            postfix = {"t": f"{t:.4g} s"}
            if self.n_particles:
                postfix["particle-steps/s"] = f"{rate * self.n_particles:.3g}"
            self.bar.set_postfix(postfix, refresh=False)
            if done >= self.total:
                self.bar.close()
        elif self.log and (done >= self.next_line or now - self.last_line >= 30 or done >= self.total):
            speed = (f"{rate * self.n_particles:.3g} particle-steps/s" if self.n_particles
                     else f"{rate:.3g} steps/s")
            left = (self.total - done) / max(rate, 1e-9)
            print(f"step {done}/{self.total} ({100 * done / self.total:.0f} %), t = {t:.4g} s, {speed}, "
                  f"elapsed {_clock(now - self.t0)}, left {_clock(left)}", file=self.stream, flush=True)
            self.last_line, self.next_line = now, done + max(self.total // 10, 1)

    def close(self) -> None:
        """End the bar (a run stopped early)."""
        if self.bar is not None:
            self.bar.close()
