"""cvc sweep's Ray driver: runs the trials of a sweep as Ray tasks on a running cluster.

Shipped inside the cvc binary and written into the sweep directory by
`cvc sweep run --engine ray`, which starts it as `python ray_driver.py ray_job.json` and reads
the events it prints on stdout (one JSON object a line: started, done, retry, failed).

Each trial is one task with one CPU. The task gets the trial's files (config.toml, circuit.cv
and whatever its run directory already holds, checkpoints included), runs the cvc binary on
its node in a scratch directory (`cvc train --config config.toml --out run`, or
`cvc train --resume run` when the run exists), and returns the files of the run, which the
driver writes back into the sweep directory. A trial whose cvc process fails or is killed, or
whose worker or node dies, is submitted again with the latest files the driver holds, so it
resumes from its last checkpoint; after `retries` further attempts it is reported as failed,
with the reason. Needs `pip install ray==2.52.1`.
"""

import json
import os
import sys

RAY_VERSION = "2.52.1"
# Files of the trial directory that describe the sweep's bookkeeping, not the training run.
NOT_SHIPPED = {"running.json", "failed.json", "train.log", ".lock"}


def emit(**event):
    sys.stdout.write(json.dumps(event) + "\n")
    sys.stdout.flush()


def read_tree(root):
    """Every file under root (but bookkeeping and half-written ones) as {relative path: bytes}."""
    files = {}
    for base, dirs, names in os.walk(root):
        dirs.sort()
        for name in sorted(names):
            if name in NOT_SHIPPED or name.endswith(".tmp"):
                continue
            path = os.path.join(base, name)
            with open(path, "rb") as f:
                files[os.path.relpath(path, root)] = f.read()
    return files


def write_tree(root, files):
    """Writes {relative path: bytes} under root, each file through a rename."""
    for rel, data in files.items():
        path = os.path.join(root, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        tmp = path + ".tmp"
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)


def exit_words(rc):
    if rc < 0:
        return "cvc train was killed by signal %d" % -rc
    return "cvc train exited with status %d" % rc


def failure_line(data):
    """Why an attempt failed, from its log: its `Error: ` line (with the next one when it ends
    in `:`), else its last line (the rule of cvc's src/sweep/state.rs)."""
    lines = [l.strip() for l in data.decode("utf-8", "replace").splitlines()[1:] if l.strip()]
    for i, line in enumerate(lines):
        if line.startswith("Error: "):
            if line.endswith(":") and i + 1 < len(lines):
                return line + " " + lines[i + 1]
            return line
    return lines[-1] if lines else ""


def trial_task(cvc, files, attempt):
    """One attempt of one trial, on whichever node Ray chose."""
    import shutil
    import socket
    import subprocess
    import tempfile

    work = tempfile.mkdtemp(prefix="cvc-ray-trial-")
    try:
        write_tree(work, files)
        if os.path.exists(os.path.join(work, "run", "config.toml")):
            args = ["train", "--resume", "run"]
        else:
            args = ["train", "--config", "config.toml", "--out", "run"]
        args += ["--no-progress", "--jobs", "1"]
        node = socket.gethostname()
        log_path = os.path.join(work, "attempt.log")
        with open(log_path, "wb") as log:
            log.write(("== attempt %d on %s: cvc %s\n" % (attempt, node, " ".join(args))).encode())
            log.flush()
            rc = subprocess.call(
                [cvc] + args, cwd=work, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT
            )
        with open(log_path, "rb") as f:
            log_bytes = f.read()
        os.remove(log_path)
        return {"rc": rc, "files": read_tree(work), "log": log_bytes, "node": node}
    finally:
        shutil.rmtree(work, ignore_errors=True)


def main():
    with open(sys.argv[1]) as f:
        job = json.load(f)
    try:
        import ray
    except ImportError as e:
        sys.stderr.write(
            "cvc sweep: the Ray engine needs the `ray` package, which %s cannot import (%s); "
            "install it with `%s -m pip install ray==%s`, or name another interpreter with "
            "--ray-python\n" % (sys.executable, e, sys.executable, RAY_VERSION)
        )
        return 3
    if getattr(ray, "__version__", "") != RAY_VERSION:
        sys.stderr.write(
            "cvc sweep: warning: ray %s is installed; cvc is tested with ray==%s\n"
            % (getattr(ray, "__version__", "?"), RAY_VERSION)
        )
    # A cluster started on the loopback address (`ray start --node-ip-address=127.0.0.1`):
    # the driver names its own node by the same address, so that Ray does not resolve the
    # machine's primary interface and every connection stays on 127.0.0.1.
    host = str(job["address"]).rsplit(":", 1)[0]
    init_kwargs = {}
    if host in ("127.0.0.1", "localhost"):
        init_kwargs["_node_ip_address"] = "127.0.0.1"
    try:
        ray.init(address=job["address"], log_to_driver=False, **init_kwargs)
    except Exception as e:  # any failure to reach the cluster ends the run with its reason
        sys.stderr.write(
            "cvc sweep: cannot connect to the Ray cluster at %s: %s\n" % (job["address"], e)
        )
        return 4
    task = ray.remote(num_cpus=1, max_retries=0)(trial_task)
    pending = {}
    attempts = {}

    def submit(trial):
        tid = trial["id"]
        attempts[tid] = attempts.get(tid, 0) + 1
        files = read_tree(trial["dir"])
        resumed = os.path.join("run", "config.toml") in files
        pending[task.remote(job["cvc"], files, attempts[tid])] = trial
        emit(event="started", id=tid, attempt=attempts[tid], resumed=resumed)

    for trial in job["trials"]:
        submit(trial)
    failed = 0
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        ref = ready[0]
        trial = pending.pop(ref)
        tid = trial["id"]
        try:
            res = ray.get(ref)
        except Exception as e:  # the worker or its node died: the driver's files are the latest
            text = str(e).strip().splitlines()
            res = None
            reason = "the Ray task failed (%s%s)" % (type(e).__name__, ": " + text[0] if text else "")
        if res is not None:
            write_tree(trial["dir"], res["files"])
            with open(os.path.join(trial["dir"], "train.log"), "ab") as f:
                f.write(res["log"])
            if res["rc"] == 0:
                emit(event="done", id=tid, node=res["node"])
                continue
            reason = exit_words(res["rc"])
            last = failure_line(res["log"])
            if last:
                reason += ": " + last
            reason += " (on %s)" % res["node"]
        if attempts[tid] <= job["retries"]:
            emit(event="retry", id=tid, reason=reason)
            submit(trial)
        else:
            emit(event="failed", id=tid, reason=reason)
            failed += 1
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
