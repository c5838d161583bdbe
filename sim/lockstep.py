"""Independent computations that take turns, their plant solves solved together.

A diagnosis of few poses repeats its search once per pose, leaving that pose out (the jackknife
of flexarm.diagnose.diagnosis). Each search is a long series of plant solves of a few poses, where
numpy's per-call cost is the time. `run` runs such computations in threads, one each; whenever
every one of them waits for an equilibrium, the waiting equilibria are solved in one pass
(flexarm.runtime.statics.equilibria, bitwise the same as one by one) and each goes on with its
own. The threads only take turns (under the GIL): nothing runs in parallel, and every
computation gets the numbers it would get alone.
"""
from __future__ import annotations

import threading

import numpy as np

from flexarm.runtime.statics import equilibria, equilibrium, together, yields

_local = threading.local()


def solve(model, q, payload):
    """`equilibrium(model, q, payload)`; inside `run`, solved with the others' waiting solves."""
    turns = getattr(_local, "turns", None)
    if turns is None or not _joins(model, q, payload):
        return equilibrium(model, q, payload)
    return turns.wait(model, q, payload)


def _joins(model, q, payload) -> bool:
    q = np.asarray(q)
    return (together(model) and q.ndim == 2 and q.shape[0] > 0 and q.shape[1] == model.n
            and (np.ndim(payload) == 0 or np.shape(payload) == (q.shape[0],)))


def run(tasks):
    """The results of the callables `tasks`, in order, each computed in a thread of its own with
    its equilibria solved together with the others'. When tasks fail, the first one's exception
    (in the order of `tasks`) is raised, as running them one after the other would."""
    if len(tasks) < 2 or getattr(_local, "turns", None) is not None:
        return [f() for f in tasks]       # inside a task: its turns are already shared with the others
    turns = _Turns(len(tasks))
    results, errors = [None] * len(tasks), {}

    def body(k, f):
        _local.turns = turns
        try:
            results[k] = f()
        except BaseException as e:        # re-raised in the caller's thread
            errors[k] = e
        finally:
            turns.leave()

    threads = [threading.Thread(target=body, args=(k, f), daemon=True) for k, f in enumerate(tasks)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise errors[min(errors)]
    return results


class _Turns:
    """The running tasks and the equilibria they wait for."""

    def __init__(self, running: int):
        self.cond = threading.Condition()
        self.running = running
        self.waiting = {}                 # token -> (model, q, payload)
        self.solved = {}                  # token -> Equilibrium or the exception of its solve

    def wait(self, model, q, payload):
        token = object()
        with self.cond:
            self.waiting[token] = (model, q, payload)
            self._solve_when_all_wait()
            while token not in self.solved:
                self.cond.wait()
            out = self.solved.pop(token)
        if isinstance(out, BaseException):
            raise out
        return out

    def leave(self):
        with self.cond:
            self.running -= 1
            self._solve_when_all_wait()

    def _solve_when_all_wait(self):
        if not self.waiting or len(self.waiting) < self.running:
            return
        batch, self.waiting = self.waiting, {}
        kinds = {}
        for token, (m, _, _) in batch.items():
            kinds.setdefault((m.n, np.asarray(m.gravity, dtype=float).tobytes(), yields(m)), []).append(token)
        for tokens in kinds.values():
            try:
                models, qs, payloads = zip(*(batch[t] for t in tokens))
                out = equilibria(models, qs, payloads)
            except Exception:             # each alone, each with its own exception
                out = [_alone(*batch[t]) for t in tokens]
            self.solved.update(zip(tokens, out))
        self.cond.notify_all()


def _alone(model, q, payload):
    try:
        return equilibrium(model, q, payload)
    except Exception as e:
        return e
