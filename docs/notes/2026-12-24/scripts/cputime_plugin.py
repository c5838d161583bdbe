import json, os, resource, time
import pytest

def _cpu():
    s = resource.getrusage(resource.RUSAGE_SELF); c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime, c.ru_utime + c.ru_stime

@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    t0 = time.perf_counter(); s0, c0 = _cpu()
    yield
    s1, c1 = _cpu()
    rec = dict(id=item.nodeid, file=item.path.name, wall=time.perf_counter() - t0, self=s1 - s0,
               children=c1 - c0, worker=os.environ.get("PYTEST_XDIST_WORKER", "-"), t=time.time())
    with open(os.environ["CPU_LOG"], "a") as f:
        f.write(json.dumps(rec) + "\n")
