"""Issue 20: second-order + effects, Tables X/XI worst final pose error (eq. 5.1) per payload."""
import math, sys, numpy as np
sys.path.insert(0, ".")
from tests.test_second_order_controller import TABLE, FENG3, EFFECTS
from flexarm.cli import main
from flexarm.derive.armfile import load_arm
from flexarm.sim.plant import Plant
from flexarm.runtime.controller import Controller, pose_error
import pathlib, tempfile
tmp = pathlib.Path(tempfile.mkdtemp())
f = tmp / "feng3sofx.yaml"
f.write_text(FENG3.read_text().replace("name: feng3", "name: feng3sofx") + "\nstatics: second-order\n" + EFFECTS)
main(["derive", str(f), "--out", str(tmp / "gen")])
arm = load_arm(f); plant = Plant(arm)
own = Controller.from_generated(str(tmp / "gen" / "feng3sofx"))
nom = Controller.from_generated("feng3", statics="second-order")
worst = {}
for P, k, t in TABLE:
    t = np.array(t); sense = lambda q: (q, plant.solve(q, P).strains)
    r = own.run(t, sense, own.rigid_command(t, payload=P), payload=P)
    o = nom.run(t, sense, nom.rigid_command(t))
    e1 = pose_error(plant.solve(r.q, P).pose, t, True, sum(arm.lengths)); e0 = pose_error(plant.solve(o.q, P).pose, t, True, sum(arm.lengths))
    w = worst.setdefault(P, [0, 0]); w[0] = max(w[0], e1); w[1] = max(w[1], e0)
for P, (a, b) in worst.items():
    print(f"payload {P:g} lbf: own second-order controller with effects worst {a:.2e} in; nominal second-order controller {b:.2e} in")
