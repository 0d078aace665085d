#!/usr/bin/env python3
"""Usage: check_indexed_job.py JOB.yaml DTX

Checks that a Kubernetes Indexed Job running `dtx batch --shard auto` is valid
YAML with the fields Kubernetes needs, and that its container command works
with what dtx reads: runs the command as each pod would (JOB_COMPLETION_INDEX
set, $(VAR) references expanded the way Kubernetes expands them), with --list
and a manifest of its own, and checks that the pods together list every job
exactly once. Exit 1 with the reason otherwise."""
import json, os, re, subprocess, sys, tempfile

import yaml

path, dtx = sys.argv[1:3]


def fail(msg):
    sys.exit(f"{path}: {msg}")


docs = list(yaml.safe_load_all(open(path)))
if len(docs) != 1 or not isinstance(docs[0], dict):
    fail("expected one YAML document, a mapping")
job = docs[0]
if job.get("apiVersion") != "batch/v1" or job.get("kind") != "Job":
    fail("not a batch/v1 Job")
if not job.get("metadata", {}).get("name"):
    fail("metadata.name missing")
spec = job.get("spec", {})
if spec.get("completionMode") != "Indexed":
    fail("spec.completionMode is not Indexed (JOB_COMPLETION_INDEX is only set for Indexed Jobs)")
n = spec.get("completions")
if not isinstance(n, int) or n < 1:
    fail("spec.completions must be a positive integer")
if not isinstance(spec.get("parallelism", 1), int) or spec.get("parallelism", 1) > n:
    fail("spec.parallelism must be an integer, at most completions")
pod = spec.get("template", {}).get("spec", {})
if pod.get("restartPolicy") not in ("Never", "OnFailure"):
    fail("a Job's pods need restartPolicy Never or OnFailure")
containers = pod.get("containers", [])
if len(containers) != 1:
    fail("expected one container")
c = containers[0]
argv = list(c.get("command", [])) + list(c.get("args", []))
if not all(isinstance(a, str) for a in argv):
    fail(f"command and args must be strings (YAML turned one into another type): {argv}")
if argv[:1] != ["dtx"] or "batch" not in argv:
    fail(f"the command is not `dtx ... batch`: {argv}")


def value(flag):
    if flag not in argv or argv.index(flag) + 1 >= len(argv):
        fail(f"the command has no {flag} VALUE")
    return argv[argv.index(flag) + 1]


if value("--shard") != "auto":
    fail("--shard is not auto")
if value("--shard-count") != str(n):
    fail(f"--shard-count {value('--shard-count')} differs from spec.completions {n}")
# every $(VAR) in the command must be one Kubernetes sets: the Indexed Job's
# JOB_COMPLETION_INDEX, or one declared in the container's env
declared = {"JOB_COMPLETION_INDEX"} | {e["name"] for e in c.get("env", [])}
for ref in re.findall(r"\$\(([A-Za-z_][A-Za-z0-9_]*)\)", " ".join(argv)):
    if ref not in declared:
        fail(f"$({ref}) in the command is set neither by Kubernetes nor in env")
# the manifest and the reports live on a mounted volume
mounts = [m["mountPath"] for m in c.get("volumeMounts", [])]
volumes = {v["name"] for v in pod.get("volumes", [])}
if any(m["name"] not in volumes for m in c.get("volumeMounts", [])):
    fail("a volumeMount names no volume")
manifest = argv[argv.index("batch") + 1]
report = value("--report")
for p in (manifest, report):
    if not any(p.startswith(m.rstrip("/") + "/") for m in mounts):
        fail(f"{p} is on no mounted volume ({mounts})")

# Run the command as each pod would, on a manifest of 3n jobs, with --list.
tmp = tempfile.mkdtemp(prefix="dtx-k8s-")
mine = os.path.join(tmp, "jobs.json")
jobs = [{"name": f"j{i}", "source": "s.gltf", "target": "t.gltf", "output": f"out/{i}.glb"} for i in range(3 * n)]
json.dump({"jobs": jobs}, open(mine, "w"))
seen = []
for k in range(n):
    env = {key: v for key, v in os.environ.items() if not key.startswith("SLURM_")}
    env["JOB_COMPLETION_INDEX"] = str(k)
    expand = lambda a: re.sub(r"\$\((\w+)\)", lambda m: env[m.group(1)], a)
    cmd = [dtx] + [expand(a) for a in argv[1:]]
    cmd[cmd.index(manifest)] = mine
    cmd[cmd.index(expand(report))] = os.path.join(tmp, os.path.basename(expand(report)))
    out = subprocess.run(cmd + ["--list"], env=env, capture_output=True, text=True)
    if out.returncode != 0:
        fail(f"pod {k}: {' '.join(cmd)} --list exited {out.returncode}: {out.stderr.strip()}")
    idx = [int(line.split("\t")[0]) for line in out.stdout.splitlines()]
    if any(i % n != k for i in idx):
        fail(f"pod {k} lists jobs {idx}, not those with index mod {n} == {k}")
    seen += idx
if sorted(seen) != list(range(3 * n)):
    fail(f"the pods together list {sorted(seen)}, not every job once")
# and without the variable (not an Indexed Job) dtx refuses, naming it
env = {key: v for key, v in os.environ.items() if not key.startswith("SLURM_") and key != "JOB_COMPLETION_INDEX"}
out = subprocess.run([dtx, "batch", mine, "--shard", "auto", "--shard-count", str(n), "--list"], env=env,
                     capture_output=True, text=True)
if out.returncode != 2 or "JOB_COMPLETION_INDEX" not in out.stderr:
    fail(f"without JOB_COMPLETION_INDEX dtx should refuse (exit 2) naming it; got {out.returncode}: {out.stderr}")
print(f"{path}: ok ({n} pods, {3 * n} jobs each listed once)")
