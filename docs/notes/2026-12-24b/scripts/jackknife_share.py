import time, sys, threading
from flexarm.sim import lockstep as L
stats = {"notify": 0.0, "rounds": 0, "waiters": 0, "eq": 0.0}
orig = L._Turns._solve_when_all_wait
import flexarm.runtime.statics as S
oeq = L.equilibria
def eq(*a, **k):
    t = time.perf_counter(); r = oeq(*a, **k); stats["eq"] += time.perf_counter() - t; return r
L.equilibria = eq
class C(threading.Condition):
    def notify_all(self):
        t = time.perf_counter(); stats["rounds"] += 1; stats["waiters"] += len(self._waiters)
        super().notify_all(); stats["notify"] += time.perf_counter() - t
def init(self, running):
    self.cond = C(); self.running = running; self.waiting = {}; self.solved = {}
L._Turns.__init__ = init
from flexarm.diagnose import diagnosis as D
ostab = D._stability
def stab(*a):
    t = time.perf_counter(); r = ostab(*a); stats["stab"] = stats.get("stab", 0) + time.perf_counter() - t; return r
D._stability = stab
from flexarm.diagnose.proofs import prove as P
t0 = time.perf_counter(); c0 = time.process_time()
cases = P.plan(0, 0, 0, 0, 0, 8)
res = P.run_all(1993, cases, jobs=1, progress=False)
print("wall", time.perf_counter() - t0, "cpu", time.process_time() - c0, stats)
