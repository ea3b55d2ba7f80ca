"""tools/compare_reference_outputs.py A B [COMMITTED_RUNS]: the spiral outputs, the reproduction report and the benchmark rows
of two tools/fly_reference_outputs.sh folders (A before a change, B after), row for row (==, timing columns skipped)."""
import math, re, sys
from pathlib import Path
import pyarrow.parquet as pq

a, b = Path(sys.argv[1]), Path(sys.argv[2])
def nums(text):
    return [l for l in text.splitlines() if "RMSE" in l or re.search(r"\b0\.\d{4}\b", l)]
for c in ("fuzzy", "pd"):
    la, lb = (nums(p.joinpath(f"spiral-{c}.txt").read_text()) for p in (a, b))
    print(f"spiral {c}: {'identical' if la == lb else 'DIFFER'} ({len(la)} lines)")
    for x, y in zip(la, lb):
        if x != y: print("  A:", x, "\n  B:", y)
for f in sorted((a / "repro").rglob("*")):
    if f.is_file() and f.suffix in (".md", ".json", ".csv"):
        g = b / "repro" / f.relative_to(a / "repro")
        if not g.exists(): print("repro: missing in B:", f.name); continue
        la, lb = f.read_text().splitlines(), g.read_text().splitlines()
        diff = [(x, y) for x, y in zip(la, lb) if x != y]
        print(f"repro {f.name}: {len(diff)} differing lines of {len(la)} (len B {len(lb)})")
        for x, y in diff[:15]: print("  A:", x[:220], "\n  B:", y[:220])
KEYS = ("run_id",)
SKIP = re.compile(r"worker|wall|elapsed|host|pid|started|finished|code|version|_us|per_step|cpu")
def rows(p, seeds=None):
    t = pq.read_table(p).to_pylist()
    keys = [k for k in KEYS if k in t[0]]
    if seeds is not None: t = [r for r in t if r.get("seed_index", r.get("seed")) in seeds]
    return {tuple(r[k] for k in keys): r for r in t}, keys
def eq(x, y):
    if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y): return True
    return x == y
def cmp(A, B, label):
    if A.keys() != B.keys(): print(label, "keys differ", len(A), len(B), len(A.keys() & B.keys()))
    cols = [c for c in next(iter(A.values())) if not SKIP.search(c) and c in next(iter(B.values()))]
    bad = {}
    n = 0
    for k in A.keys() & B.keys():
        d = [c for c in cols if not eq(A[k][c], B[k][c])]
        for c in d: bad[c] = bad.get(c, 0) + 1
        n += not d
    print(f"{label}: {n}/{len(A)} rows == on {len(cols)} columns; differing columns {bad}")
    print("   compared:", cols)
A, keys = rows(a / "bench" / "runs.parquet"); B, _ = rows(b / "bench" / "runs.parquet")
print("keys", keys)
cmp(A, B, "benchmark A vs B")
if len(sys.argv) > 3:
    sk = "seed_index" if "seed_index" in keys else "seed"
    seeds = {r[sk] for r in B.values()}
    C, _ = rows(sys.argv[3], seeds)
    cmp(C, B, "committed vs B")
