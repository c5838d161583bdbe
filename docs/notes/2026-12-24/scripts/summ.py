import json, sys, collections
recs = [json.loads(l) for l in open(sys.argv[1])]
per = collections.defaultdict(lambda: [0, 0, 0, 0, "", 1e20, 0])
for r in recs:
    p = per[r["file"]]; p[0] += r["wall"]; p[1] += r["self"]; p[2] += r["children"]; p[3] += 1; p[4] = r["worker"]
    p[5] = min(p[5], r["t"] - r["wall"]); p[6] = max(p[6], r["t"])
t0 = min(p[5] for p in per.values())
tot = sum(p[1] + p[2] for p in per.values())
print(f"total CPU {tot:.1f}  wall-sum {sum(p[0] for p in per.values()):.1f}")
for w in sorted({p[4] for p in per.values()}):
    print(w, round(sum(p[0] for p in per.values() if p[4] == w), 1), "wall;", round(sum(p[1]+p[2] for p in per.values() if p[4] == w), 1), "cpu")
for f, p in sorted(per.items(), key=lambda kv: -(kv[1][1] + kv[1][2]))[:int(sys.argv[2]) if len(sys.argv) > 2 else 40]:
    print(f"{f:40s} n={p[3]:3d} wall={p[0]:7.1f} self={p[1]:7.1f} child={p[2]:7.1f} {p[4]} start={p[5]-t0:6.1f} end={p[6]-t0:6.1f}")
