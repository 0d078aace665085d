#!/usr/bin/env bash
# Runs dtx batch as a Slurm job array on a one-node cluster started here, with
# a task cancelled mid-run and requeued, and checks the result against a plain
# local `dtx batch` of the same manifest (docs/scale-out.md).
#
#   scripts/slurm-test.sh [DTX]            # the CI test (DTX: default build/dtx)
#   scripts/slurm-test.sh --throughput [DTX]   # jobs per minute on 1, 2 and 4 tasks
#
# Installs Debian's slurm-wlm and munge when missing (apt-get, as root). The
# cluster (munged, slurmctld, slurmd as local processes; proctrack/linuxproc,
# task/none) lives in a temporary folder and is stopped on exit, failure
# included. Environment: DTX_SLURM_KEEP=1 keeps the folder; DTX_SLURM_TEST_BREAK=1
# makes array task 1 overwrite one of its outputs with another job's (a valid
# glTF, the wrong one): the test must then fail.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
mode=test
if [ "${1:-}" = --throughput ]; then mode=throughput; shift; fi
dtx="$(realpath -m "${1:-$here/build/dtx}")"
slurm_script="$here/docs/examples/dtx-array.slurm"
data="$here/tests/data/scale-out"
samples="$here/samples"

say() { echo "slurm-test: $*" >&2; }
fail() { say "FAIL: $*"; exit 1; }
[ -x "$dtx" ] || fail "$dtx is not built (scripts/build.sh)"

# --- Slurm and munge from Debian ---------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v sbatch >/dev/null ||
   ! command -v munged >/dev/null || ! python3 -c 'import jsonschema' 2>/dev/null; then
  [ "$(id -u)" = 0 ] || fail "slurm-wlm and munge are missing and this is not root (apt-get install slurm-wlm munge)"
  say "installing slurm-wlm munge python3-jsonschema"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends slurm-wlm munge python3-jsonschema >/dev/null
fi

# --- a one-node cluster in a temporary folder --------------------------------
tmp="$(mktemp -d /tmp/dtx-slurm.XXXXXX)"
chmod 755 "$tmp"  # munged wants its socket's folder searchable
pids=()
cleanup() {
  local rc=$?
  for f in "$tmp"/*.pid; do [ -f "$f" ] && kill -9 "$(cat "$f")" 2>/dev/null; done
  # array tasks still running (a failure mid-test): cancel them while slurmd is up
  if [ -s "$tmp/jobids" ] && [ ${#pids[@]} -eq 3 ]; then
    xargs scancel <"$tmp/jobids" 2>/dev/null || true
    for _ in $(seq 100); do [ -z "$(squeue -h 2>/dev/null)" ] && break; sleep 0.1; done
  fi
  # slurmd, slurmctld, then munged: SIGTERM, SIGKILL after 5 s
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
    p=${pids[i]}
    kill "$p" 2>/dev/null || true
    for _ in $(seq 50); do
      case "$(ps -o stat= -p "$p" 2>/dev/null)" in "" | Z*) break ;; esac
      sleep 0.1
    done
    case "$(ps -o stat= -p "$p" 2>/dev/null)" in "" | Z*) ;; *) kill -9 "$p" 2>/dev/null || true ;; esac
    wait "$p" 2>/dev/null || true
  done
  if [ $rc -ne 0 ]; then
    say "logs of the failed run:"
    for f in "$tmp"/log/*.log "$tmp"/work*/logs/*.log; do
      [ -f "$f" ] && { echo "--- $f"; tail -n 20 "$f"; } >&2
    done
  fi
  if [ "${DTX_SLURM_KEEP:-0}" = 1 ]; then say "kept $tmp"; else rm -rf "$tmp"; fi
  exit $rc
}
trap cleanup EXIT
trap 'exit 130' INT TERM

mkdir -p "$tmp/state" "$tmp/spool" "$tmp/log"
node="$(hostname -s)"
port=$((20000 + $$ % 20000))
dd if=/dev/urandom of="$tmp/munge.key" bs=1024 count=1 status=none
chmod 600 "$tmp/munge.key"
munged --force --foreground --key-file="$tmp/munge.key" --socket="$tmp/munge.sock" \
  --pid-file="$tmp/munged.pid" --log-file="$tmp/log/munged.log" --seed-file="$tmp/munged.seed" \
  </dev/null >>"$tmp/log/munged.log" 2>&1 &
pids+=($!)
export SLURM_CONF="$tmp/slurm.conf"
cat >"$SLURM_CONF" <<EOF
ClusterName=dtxtest
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$tmp/munge.sock
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
MailProg=/bin/true
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
ReturnToService=2
KillWait=10
# 4 CPUs whatever the machine has, so that 4 one-CPU array tasks run at once
SlurmdParameters=config_overrides
NodeName=$node NodeAddr=127.0.0.1 CPUs=4 RealMemory=4000 State=UNKNOWN
PartitionName=dtx Nodes=$node Default=YES MaxTime=60 State=UP
EOF
for _ in $(seq 50); do [ -S "$tmp/munge.sock" ] && break; sleep 0.1; done
[ -S "$tmp/munge.sock" ] || fail "munged did not start"
slurmctld -D -i -f "$SLURM_CONF" </dev/null >>"$tmp/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -N "$node" -f "$SLURM_CONF" </dev/null >>"$tmp/log/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 120); do
  [ "$(sinfo -h -n "$node" -o %t 2>/dev/null)" = idle ] && break
  sleep 0.5
done
[ "$(sinfo -h -n "$node" -o %t 2>/dev/null)" = idle ] || fail "the node did not come up: $(sinfo 2>&1 | tail -n 1)"
say "cluster up: $node, slurmctld port $port ($(sinfo -V))"

# --- the manifest: 3 clips + a stepped variant onto 3 targets = 12 jobs ------
# Jobs 0-3 share target A's correspondence, 4-7 B's, 8-11 C's; with 4 shards
# (index mod 4) every task needs all three, so the tasks contend for each.
write_manifest() {  # DIR
  mkdir -p "$1"
  python3 - "$1/jobs.json" "$data" "$samples" <<'EOF'
import json, sys
out, data, samples = sys.argv[1:]
targets = [("caterpillar", samples + "/target.gltf", samples + "/markers.json"),
           ("snake", data + "/snake.gltf", data + "/markers-snake.json"),
           ("blob", data + "/blob.gltf", data + "/markers-blob.json")]
clips = [("wave", {"animation": "wave"}), ("wave-fast", {"animation": "wave-fast"}),
         ("curl", {"animation": "curl"}), ("wave-step", {"animation": "wave", "interpolation": "step", "fps": 10})]
jobs = [{"name": f"{t}-{c}", "source": data + "/clips.gltf", "target": tgt, "markers": mk,
         "output": f"out/{t}-{c}.glb", "options": opts}
        for t, tgt, mk in targets for c, opts in clips]
json.dump({"defaults": {"cache-dir": "cache"}, "jobs": jobs}, open(out, "w"), indent=1)
EOF
}

# Runs the shipped sbatch script as an array of N tasks over DIR/jobs.json; prints the job id.
submit() {  # DIR N
  mkdir -p "$1/logs"
  (cd "$1" && DTX="$2" DTX_MANIFEST="$1/jobs.json" DTX_REPORTS="$1/reports" \
    sbatch --parsable --array="0-$(($3 - 1))" --cpus-per-task=1 --mem=500M --time=10 "$slurm_script") |
    tee -a "$tmp/jobids"
}
submit_dtx() { submit "$1" "$dtx" "$2"; }
running() { [ -n "$(squeue -h -j "$1" -o %i 2>/dev/null)" ]; }
wait_done() {  # JOBID SECONDS
  local t0=$SECONDS
  while running "$1"; do
    [ $((SECONDS - t0)) -lt "$2" ] || fail "job $1 still running after $2 s: $(squeue -j "$1" 2>&1 | tail -n +2)"
    sleep 0.2
  done
}
task_state() { scontrol show job "$1_$2" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' | head -n 1; }

if [ "$mode" = throughput ]; then
  write_manifest "$tmp/local"
  t0=$(date +%s.%N)
  "$dtx" -q batch "$tmp/local/jobs.json" --jobs 1 >/dev/null
  t1=$(date +%s.%N)
  echo "local dtx batch --jobs 1: 12 jobs in $(printf %.1f "$(echo "$t1 - $t0" | bc)") s" \
    "= $(printf %.1f "$(echo "12 * 60 / ($t1 - $t0)" | bc -l)") jobs/min"
  for n in 1 2 4; do
    w="$tmp/tp$n"
    write_manifest "$w"
    t0=$(date +%s.%N)
    id=$(submit_dtx "$w" "$n")
    wait_done "$id" 600
    t1=$(date +%s.%N)
    for i in $(seq 0 $((n - 1))); do [ "$(task_state "$id" "$i")" = COMPLETED ] || fail "task $i: $(task_state "$id" "$i")"; done
    echo "slurm array of $n task(s): 12 jobs in $(printf %.1f "$(echo "$t1 - $t0" | bc)") s" \
      "= $(printf %.1f "$(echo "12 * 60 / ($t1 - $t0)" | bc -l)") jobs/min (submit to last task done)"
  done
  exit 0
fi

# --- the reference: one plain local dtx batch --------------------------------
t_start=$SECONDS
write_manifest "$tmp/local"
"$dtx" -q batch "$tmp/local/jobs.json" --jobs 2 --report "$tmp/local/report.json" >/dev/null ||
  fail "the local reference batch failed"

# --- the array, one task cancelled mid-run, requeued --------------------------
work="$tmp/work"
write_manifest "$work"
run_dtx="$dtx"
if [ "${DTX_SLURM_TEST_BREAK:-0}" = 1 ]; then
  say "DTX_SLURM_TEST_BREAK=1: task 1 will write a wrong output; this run must FAIL"
  run_dtx="$tmp/dtx-broken"
  cat >"$run_dtx" <<EOF
#!/bin/bash
"$dtx" "\$@"; rc=\$?
if [ "\$SLURM_ARRAY_TASK_ID" = 1 ]; then cp "$work/out/snake-wave-fast.glb" "$work/out/caterpillar-wave-fast.glb"; fi
exit \$rc
EOF
  chmod +x "$run_dtx"
fi
# The test holds the cache locks of targets A and B (jobs 0-3 and 4-7) as a
# task computing them would. When all 4 tasks wait for A, kill -9 A's holder:
# one task must take over and compute A, the others read it. Then every task
# runs its job on A and waits for B; task 2 (jobs 2, 6, 10) is cancelled there,
# mid-run, with one output written and two to go; then B's holder is killed.
hold() {  # NAME TARGET MARKERS: prints the cache entry; holder pid in $tmp/NAME.pid
  "$dtx" -q retarget "$data/clips.gltf" "$2" --markers "$3" --cache-dir "$tmp/key-$1" -o "$tmp/key-$1.glb"
  local key
  key=$(ls "$tmp/key-$1")
  python3 -c '
import fcntl, os, sys, time
f = open(sys.argv[1], "a+")
fcntl.flock(f, fcntl.LOCK_EX)
f.truncate(0); f.write("test-holder %d\n" % os.getpid()); f.flush()
open(sys.argv[2], "w").close()
time.sleep(600)' "$work/cache/$key.lock" "$tmp/$1.held" </dev/null >/dev/null 2>&1 &
  echo $! >"$tmp/$1.pid"
  for _ in $(seq 100); do [ -f "$tmp/$1.held" ] && break; sleep 0.1; done
  [ -f "$tmp/$1.held" ] || fail "could not take the lock of $key"
  echo "$key"
}
release() {  # NAME
  kill -9 "$(cat "$tmp/$1.pid")"
  rm "$tmp/$1.pid"
}
waiting_for() {  # KEY: how many task logs say they wait for the test's holder of KEY
  grep -l "waiting for test-holder [0-9]* computing .*/$1 " "$work"/logs/*.log 2>/dev/null | wc -l
}
mkdir -p "$work/cache"
key_a=$(hold a "$samples/target.gltf" "$samples/markers.json")
key_b=$(hold b "$data/snake.gltf" "$data/markers-snake.json")
job=$(submit "$work" "$run_dtx" 4)
say "submitted $slurm_script as array job $job (4 tasks); holding the cache locks of targets A and B"
t0=$SECONDS
until [ "$(waiting_for "$key_a")" = 4 ]; do
  [ $((SECONDS - t0)) -lt 120 ] || fail "$(waiting_for "$key_a") of 4 tasks wait for the lock of A after 120 s"
  sleep 0.1
done
release a
say "all 4 tasks were waiting for the lock of A ($key_a); killed its holder"
t0=$SECONDS
until [ "$(waiting_for "$key_b")" = 4 ]; do
  [ $((SECONDS - t0)) -lt 120 ] || fail "$(waiting_for "$key_b") of 4 tasks wait for the lock of B after 120 s"
  sleep 0.1
done
[ -f "$work/out/caterpillar-curl.glb" ] || fail "task 2 waits for B without having written its job on A"
scancel "${job}_2"
for _ in $(seq 200); do [ "$(task_state "$job" 2)" = CANCELLED ] && break; sleep 0.1; done
[ "$(task_state "$job" 2)" = CANCELLED ] || fail "task 2 is $(task_state "$job" 2), not CANCELLED"
say "cancelled task ${job}_2 (1 of its 3 jobs done)"
release b
wait_done "$job" 300
for i in 0 1 3; do [ "$(task_state "$job" $i)" = COMPLETED ] || fail "task $i ended $(task_state "$job" $i)"; done
[ -f "$work/out/snake-curl.glb" ] && fail "the cancelled task 2 wrote its job 6"
for f in "$work"/out/* "$work"/cache/*; do
  case "$f" in *.tmp-*) fail "the cancelled task left a temporary file: $f" ;; esac
done
scontrol requeue "${job}_2"
scontrol update jobid="${job}_2" StartTime=now  # a requeued job waits 2 minutes otherwise
say "requeued ${job}_2"
for _ in $(seq 100); do [ "$(task_state "$job" 2)" != CANCELLED ] && break; sleep 0.1; done
wait_done "$job" 300
[ "$(task_state "$job" 2)" = COMPLETED ] || fail "the requeued task 2 ended $(task_state "$job" 2)"

# --- checks -------------------------------------------------------------------
"$dtx" -q batch "$work/jobs.json" --merge-reports "$work/reports" --report "$work/merged.json" >"$tmp/merge.out" ||
  fail "dtx batch --merge-reports: $(tail -n 1 "$tmp/merge.out")"
python3 "$here/tests/schema_check.py" "$here/schemas/batch-merged.schema.json" "$work/merged.json" ||
  fail "the merged report does not match schemas/batch-merged.schema.json"
python3 - "$work" "$tmp/local/jobs.json" "$key_a" "$key_b" <<'EOF' || fail "report checks"
import json, sys
work, manifest, key_a, key_b = sys.argv[1:]
jobs = json.load(open(manifest))["jobs"]
merged = json.load(open(work + "/merged.json"))
ok = True
def check(cond, msg):
    global ok
    if not cond:
        print("slurm-test: FAIL:", msg, file=sys.stderr); ok = False
names = [j["name"] for j in merged["jobs"]]
check(names == [j["name"] for j in jobs], f"merged report lists {names}, not each manifest job once in order")
check(merged["status"] == "ok" and merged["counts"]["missing"] == 0 and merged["counts"]["failed"] == 0,
      f"merged status {merged['status']}, counts {merged['counts']}")
check(all(j["reports"] == 1 for j in merged["jobs"]), "a job is in several shard reports")
check(len(merged["reports"]) == 4, f"{len(merged['reports'])} shard reports merged, not 4")
# the requeued task (shard 2: jobs 2, 6, 10) redid only what the cancel left undone
rerun = json.load(open(work + "/reports/shard-2.json"))
st = {j["name"]: j["status"] for j in rerun["jobs"]}
check(st.get("caterpillar-curl") == "skipped", f"the requeued task redid its finished job: {st}")
check(st.get("snake-curl") == "ok" and st.get("blob-curl") == "ok", f"the requeued task did not complete its missing jobs: {st}")
check(sorted(j["index"] for j in rerun["jobs"]) == [2, 6, 10], "shard 2 ran other jobs than 2, 6, 10")
# each correspondence computed by one task only; the others waited or read it
computed = {}
for r in merged["jobs"]:
    if r.get("correspondence") == "computed":
        t = r["name"].split("-")[0]; computed[t] = computed.get(t, 0) + 1
check(all(n == 1 for n in computed.values()), f"a correspondence was computed more than once: {computed}")
# targets A and B: every task waited for the killed test holder; one took over,
# the surviving first-run shards (0, 1, 3) read the entry from the cache or computed it
for key, first in ((key_a, 0), (key_b, 4)):
    for s in (0, 1, 3):
        rep = json.load(open(f"{work}/reports/shard-{s}.json"))
        check(any("waiting for test-holder" in w and key in w for w in rep["warnings"]),
              f"shard {s} did not wait for the held lock of {key}")
    c = [merged["jobs"][first + i].get("correspondence") for i in (0, 1, 3)]
    check(c.count("computed") <= 1 and c.count("cache") >= 2, f"{key} in shards 0, 1, 3: {c}")
    took_over = [w for w in merged["warnings"] if "test-holder" in w and "without writing" in w and key in w]
    check(len(took_over) <= 1, f"several tasks took over from the dead holder: {took_over}")
    for w in took_over:
        print("slurm-test:  ", w, file=sys.stderr)
sys.exit(0 if ok else 1)
EOF
# byte-identical outputs (and correspondence files) to the local run; no leftovers
(cd "$tmp/local/out" && ls) >"$tmp/local.list"
(cd "$work/out" && ls) >"$tmp/work.list"
diff -u "$tmp/local.list" "$tmp/work.list" >&2 || fail "the array's output files differ from the local run's"
[ "$(grep -c '\.glb$' "$tmp/work.list")" = 12 ] || fail "not 12 outputs"
for f in "$tmp"/local/out/*.glb "$tmp"/local/cache/*; do
  g="$work/${f#"$tmp/local/"}"
  cmp -s "$f" "$g" || fail "${g#"$work/"} differs from the local run's"
done
leftovers=$(find "$work/out" "$work/cache" -name '*.tmp-*' -o -name '*.lock' | head -n 5)
[ -z "$leftovers" ] || fail "temporary or lock files remain: $leftovers"
[ "$(ls "$work/cache" | wc -l)" = 3 ] || fail "the cache holds $(ls "$work/cache" | wc -l) files, not 3"
say "OK: 12 jobs on 4 array tasks, task 2 cancelled and requeued, outputs identical to a local batch ($((SECONDS - t_start)) s)"
