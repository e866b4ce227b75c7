# Times `cvc check` (wall seconds, peak resident memory) on the generated files of
# benches/frontend.rs (declarations, lets, let chains, errors; 1k, 10k, 100k lines).
# Run from the crate root after `cargo build --release`: python3 benches/frontend_scaling.py
import os, resource, subprocess, sys, tempfile, time

def declarations(n):
    s = ["name d", "version 1.0", "float a0 = 0.5"]
    s += [f"float a{i} = a{i-1} + 0.5" for i in range(1, n)]
    return s + [f"Rgate(a{n-1}) | 0"]

def lets(n):
    s = ["name d", "version 1.0", "input x", "let l0 = x * 0.5"]
    s += [f"let l{i} = x * {i}.5" for i in range(1, n)]
    return s + [f"Rgate(l{n-1}) | 0"]

def let_chain(n):
    s = ["name d", "version 1.0", "input x", "let c0 = x"]
    s += [f"let c{i} = c{i-1} * c{i-1} * 0.5 + 0.25" for i in range(1, n)]
    return s + [f"Rgate(c{n-1}) | 0"]

def errors(n):
    return ["name d", "version 1.0"] + [f"Rgate(b{i}) | 0" for i in range(n)]

cvc = os.path.abspath("target/release/cvc")
print("| lines | " + " | ".join(k.__name__ for k in (declarations, lets, let_chain, errors)) + " |")
print("|---|---|---|---|---|")
with tempfile.TemporaryDirectory() as d:
    for n in (1_000, 10_000, 100_000):
        row = []
        for kind in (declarations, lets, let_chain, errors):
            path = os.path.join(d, f"{kind.__name__}_{n}.cv")
            open(path, "w").write("\n".join(kind(n)) + "\n")
            pid = os.fork()
            if pid == 0:
                os.execv(cvc, [cvc, "check", path])
            t = time.perf_counter()
            _, status, usage = os.wait4(pid, 0)
            wall = time.perf_counter() - t
            row.append(f"{wall:.2f} s, {usage.ru_maxrss / 1024:.0f} MB")
        print(f"| {n:,} | " + " | ".join(row) + " |")
        sys.stdout.flush()
