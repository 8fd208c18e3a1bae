"""Stage timings: wall-clock seconds per named stage, device work synchronised."""

import time
from contextlib import contextmanager


def timed(render):
    """Calls render(), evaluates its result and waits for the device: (seconds, result)."""
    import drjit as dr
    start = time.perf_counter()
    result = render()
    dr.eval(result)
    dr.sync_thread()
    return time.perf_counter() - start, result


class Stopwatch:
    """Accumulates seconds per stage; ``with watch.stage('octree'): ...``."""

    def __init__(self):
        self.timings = {}

    @contextmanager
    def stage(self, name, sync_device=False):
        start = time.perf_counter()
        yield
        if sync_device:
            import drjit as dr
            dr.sync_thread()
        self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - start

    def report(self):
        """One line per stage and the total, for logs."""
        width = max([len(k) for k in self.timings] + [5])
        lines = [f'  {k:<{width}}  {v * 1000:9.1f} ms' for k, v in self.timings.items()]
        lines.append(f"  {'total':<{width}}  {sum(self.timings.values()) * 1000:9.1f} ms")
        return '\n'.join(lines)
