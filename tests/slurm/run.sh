#!/usr/bin/env bash
# The Slurm job array of docs/scaling.md, run for real on a one-node Slurm cluster on 127.0.0.1.
#
#   tests/slurm/run.sh [CTRLGRAPH_BINARY]       # default target/debug/ctrlgraph; needs slurmctld slurmd munge
#   tests/slurm/run.sh --doc-only               # only: docs/scaling.md quotes docs/slurm/sweep.sbatch verbatim
#
# It starts munged, slurmctld and slurmd as its own processes (one node "node0" of 2 CPUs, every file in a fresh
# temporary folder, free loopback ports), submits docs/slurm/sweep.sbatch unchanged for
# graphs/experiments/rlqr_sweep.ron with 4 shards, merges the shards and compares the result with the unsharded
# `ctrlgraph sweep` byte for byte. Then the failures a cluster user meets: one array task fails (a wrapper stands in
# for the binary in that task), `merge` names its shard, `sbatch --array=K` re-runs it alone, and the merge is whole;
# re-running that task once more changes nothing. Every daemon and job it started is stopped on exit, failure
# included. Every wait has a deadline. Exit status 0 only when every check passed.
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$(pwd)
ms() { echo $(($(date +%s%N) / 1000000)); }
secs() { local d=$(($(ms) - $1)); printf '%d.%d' $((d / 1000)) $((d % 1000 / 100)); }   # seconds since $1 (ms)
t0=$(ms)
say() { printf '== [%6s s] %s\n' "$(secs "$t0")" "$*"; }
fail() { echo "FAIL: $*" >&2; exit 1; }

sbatch_file=docs/slurm/sweep.sbatch
# The doc's block that follows the line naming the file must be the file, verbatim.
doc_block() {
    awk -v marker="<!-- $sbatch_file" '
        index($0, marker) == 1 { armed = 1; next }
        armed && /^```/ && !inside { inside = 1; next }
        inside && /^```/ { exit }
        inside { print }' docs/scaling.md
}
if ! diff -u <(doc_block) "$sbatch_file" >&2; then
    fail "docs/scaling.md's Slurm script (the block after '<!-- $sbatch_file') differs from $sbatch_file: copy the file into the doc"
fi
[ -n "$(doc_block)" ] || fail "docs/scaling.md has no block after '<!-- $sbatch_file'"
say "docs/scaling.md quotes $sbatch_file verbatim"
[ "${1:-}" = "--doc-only" ] && exit 0

bin=$(realpath "${1:-target/debug/ctrlgraph}")
[ "$(id -u)" = 0 ] || fail "run it as root: slurmd starts the jobs (and munged, slurmctld run as this user)"
[ -x "$bin" ] || fail "$bin: no ctrlgraph binary (cargo build first, or give its path)"
for c in munged slurmctld slurmd sbatch squeue scontrol sinfo scancel python3; do
    command -v "$c" >/dev/null || fail "$c not found: apt-get install slurmctld slurmd slurm-client munge (Debian 12)"
done

tmp=$(mktemp -d "${TMPDIR:-/tmp}/ctrlgraph-slurm.XXXXXX")
chmod 755 "$tmp"
pids=()      # daemons started here, in start order
marker="CTRLGRAPH_SLURM_TEST=$tmp"   # in the environment of the daemons and the jobs only, to find stragglers
export SLURM_CONF="$tmp/slurm.conf"

stop_pid() {   # TERM, up to 10 s, then KILL
    local p=$1 i
    kill -TERM "$p" 2>/dev/null || return 0
    for i in $(seq 100); do kill -0 "$p" 2>/dev/null || return 0; sleep 0.1; done
    kill -KILL "$p" 2>/dev/null || true
}
cleanup() {
    local rc=$? p i
    set +e
    trap - EXIT INT TERM
    if [ -f "$SLURM_CONF" ] && [ ${#pids[@]} -gt 0 ]; then
        timeout 10 scancel --quiet --user="$(id -un)" 2>/dev/null
        for i in $(seq 20); do
            [ -z "$(timeout 5 squeue -h -o %i 2>/dev/null)" ] && break
            sleep 1
        done
    fi
    for ((i = ${#pids[@]} - 1; i >= 0; i--)); do stop_pid "${pids[i]}"; done
    # Job steps and tasks outlive a killed slurmd: whatever still carries this run's marker goes too.
    for p in /proc/[0-9]*; do
        p=${p#/proc/}
        [ "$p" = $$ ] && continue
        if tr '\0' '\n' 2>/dev/null <"/proc/$p/environ" | grep -qxF "$marker"; then
            echo "stopping leftover process $p: $(tr '\0' ' ' <"/proc/$p/cmdline" 2>/dev/null | head -c 120)" >&2
            kill -KILL "$p" 2>/dev/null
        fi
    done
    if [ "$rc" != 0 ]; then
        echo "---- the cluster's logs ($tmp) ----" >&2
        for f in "$tmp"/munged.log "$tmp"/slurmctld.log "$tmp"/slurmd.log "$tmp"/logs/*; do
            [ -f "$f" ] && { echo "-- $f (last 30 lines)" >&2; tail -n 30 "$f" >&2; }
        done
    fi
    if [ -n "${KEEP_SLURM_TMP:-}" ]; then echo "kept $tmp" >&2; else rm -rf "$tmp"; fi
    exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

wait_for() {   # wait_for SECONDS WHAT COMMAND...: runs COMMAND every 0.5 s until it succeeds
    local secs=$1 what=$2 end
    shift 2
    end=$(($(date +%s) + secs))
    until "$@" >/dev/null 2>&1; do
        [ "$(date +%s)" -lt "$end" ] || fail "timed out after ${secs} s waiting for $what"
        sleep 0.5
    done
}

read -r ctld_port slurmd_port < <(python3 -c '
import socket
s = [socket.socket() for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*(x.getsockname()[1] for x in s))')
host=$(uname -n)
host=${host%%.*}
mkdir -p "$tmp"/{munge,ctld,spool,logs,out}
chmod 755 "$tmp/munge"

say "munged (key and socket in $tmp/munge)"
head -c 1024 /dev/urandom >"$tmp/munge/munge.key"
chmod 400 "$tmp/munge/munge.key"
env "$marker" munged --foreground --force --socket="$tmp/munge/munge.socket" --key-file="$tmp/munge/munge.key" \
    --pid-file="$tmp/munge/munged.pid" --seed-file="$tmp/munge/munged.seed" --log-file="$tmp/munged.log" \
    >>"$tmp/munged.log" 2>&1 &
pids+=($!)
wait_for 20 "munged's socket" test -S "$tmp/munge/munge.socket"

cat >"$SLURM_CONF" <<EOF
# One-node test cluster of tests/slurm/run.sh: everything in $tmp.
ClusterName=ctrlgraph-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=$(id -un)
SlurmdUser=root
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$tmp/munge/munge.socket
StateSaveLocation=$tmp/ctld
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/slurmctld.log
SlurmdLogFile=$tmp/slurmd.log
# No cgroups in a VM or container: plain process tracking, no task binding, no accounting.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
# The node is what this file says, whatever the machine has.
SlurmdParameters=config_overrides
ReturnToService=2
MinJobAge=3600
NodeName=node0 NodeAddr=127.0.0.1 NodeHostname=$host CPUs=2 State=UNKNOWN
PartitionName=test Nodes=node0 Default=YES MaxTime=INFINITE State=UP
EOF

say "slurmctld (port $ctld_port) and slurmd (node0, 2 CPUs, port $slurmd_port)"
env "$marker" slurmctld -D -c >>"$tmp/slurmctld.out" 2>&1 &
pids+=($!)
wait_for 30 "slurmctld to answer" scontrol ping
env "$marker" slurmd -D -N node0 >>"$tmp/slurmd.out" 2>&1 &
pids+=($!)
node_idle() { [ "$(sinfo -h -n node0 -o %T)" = idle ]; }
wait_for 60 "node0 to be idle (sinfo)" node_idle
say "cluster up: $(sinfo -h -o '%P %D node(s) %c CPUs %T')"

# Submits the sbatch script unchanged with extra sbatch options and environment; prints the job id.
submit() {   # submit "ENV=... ENV=..." SBATCH_OPTION...
    local envs=$1
    shift
    # shellcheck disable=SC2086
    env "$marker" $envs sbatch --parsable "$@" "$sbatch_file" | cut -d';' -f1
}
# Waits until job $1 has left the queue, then checks every array task's state is $2 (COMPLETED) except task $3,
# which must be $4.
wait_job() {
    local id=$1 secs=$2 end
    end=$(($(date +%s) + secs))
    while [ -n "$(squeue -h -j "$id" -o %i 2>/dev/null)" ]; do
        [ "$(date +%s)" -lt "$end" ] || fail "job $id not done after ${secs} s: $(squeue -h -j "$id")"
        sleep 0.5
    done
}
task_states() {   # "TASK STATE EXITCODE" per array task of job $1
    scontrol -o show job "$1" | sed -E 's/.*ArrayTaskId=([0-9]+) .*JobState=([A-Z_]+) .* ExitCode=([0-9:]+).*/\1 \2 \3/' | sort -n
}

shards=4
common="SHARDS=$shards CTRLGRAPH=$bin SWEEP=graphs/experiments/rlqr_sweep.ron"
opts=(--array=0-$((shards - 1)) --cpus-per-task=1 --time=00:10:00 --output="$tmp/logs/%x-%A-%a.out")

# 0. The script's own #SBATCH lines as Slurm reads them (a held job, cancelled unrun: the 4 CPUs it asks for are
#    more than node0 has, so only that is overridden).
id=$(env "$marker" sbatch --parsable --hold --cpus-per-task=1 "$sbatch_file" | cut -d';' -f1)
held=$(scontrol -o show job "$id" | head -n 1)
for want in JobName=rlqr_sweep ArrayTaskId=0-15 TimeLimit=00:30:00 CPUs/Task=1 "StdOut=$repo/logs/rlqr_sweep-"; do
    [[ " $held " == *" $want"* ]] || fail "held job $id: Slurm did not read $want from $sbatch_file: $held"
done
scancel "$id"
wait_job "$id" 30
say "$sbatch_file as written: JobName=rlqr_sweep ArrayTaskId=0-15 TimeLimit=00:30:00 StdOut=logs/%x-%a.out"

say "unsharded: ctrlgraph sweep graphs/experiments/rlqr_sweep.ron --threads 2"
s=$(ms)
"$bin" sweep graphs/experiments/rlqr_sweep.ron --threads 2 --out "$tmp/out/all" 2>"$tmp/all.err" ||
    { cat "$tmp/all.err" >&2; fail "the unsharded sweep failed"; }
unsharded_s=$(secs "$s")
jobs=$(($(wc -l <"$tmp/out/all/results.csv") - 1))
say "unsharded: $jobs jobs in ${unsharded_s} s"

# 1. The array as the doc submits it: 4 tasks, 2 at a time on the 2 CPUs.
say "sbatch ${opts[*]} $sbatch_file  (SHARDS=$shards)"
s=$(ms)
id=$(submit "$common OUT=$tmp/out/ok" "${opts[@]}")
wait_job "$id" 300
array_s=$(secs "$s")
states=$(task_states "$id")
echo "$states"
scontrol -o show job "$id" | sed -E 's/.*ArrayTaskId=([0-9]+) .*StartTime=([^ ]+) EndTime=([^ ]+) .*/  task \1 ran \2 .. \3/' | sort
[ "$(echo "$states" | grep -c ' COMPLETED 0:0$')" = "$shards" ] || fail "job $id: not every task COMPLETED with 0:0"
say "array job $id: $shards tasks COMPLETED in ${array_s} s (submit to last task done)"
"$bin" merge --out "$tmp/out/ok/all" "$tmp"/out/ok/shard-*
for f in results.csv sweep.json; do
    cmp "$tmp/out/all/$f" "$tmp/out/ok/all/$f" || fail "merged $f differs from the unsharded sweep's"
done
say "merged = unsharded, byte for byte (results.csv, sweep.json)"

# 2. A task that fails: the wrapper exits 3 in array task 2 and runs ctrlgraph in the others.
say "array with task 2 failing (CTRLGRAPH=tests/slurm/fail-task.sh)"
id=$(submit "$common OUT=$tmp/out/f CTRLGRAPH=$repo/tests/slurm/fail-task.sh REAL_CTRLGRAPH=$bin FAIL_TASK=2" "${opts[@]}")
wait_job "$id" 300
states=$(task_states "$id")
echo "$states"
echo "$states" | grep -qx '2 FAILED 3:0' || fail "job $id: task 2 is not FAILED with exit code 3"
[ "$(echo "$states" | grep -c ' COMPLETED 0:0$')" = $((shards - 1)) ] || fail "job $id: the other tasks did not complete"
if "$bin" merge --out "$tmp/out/f/all" "$tmp"/out/f/shard-* 2>"$tmp/merge.err"; then
    fail "merge succeeded with shard 2 missing"
fi
cat "$tmp/merge.err"
grep -q "shard 2/$shards did not finish" "$tmp/merge.err" || fail "merge's error does not name shard 2/$shards"
[ ! -e "$tmp/out/f/all/results.csv" ] || fail "a failed merge wrote results.csv"
say "merge refuses and names shard 2/$shards"

for run in 1 2; do
    id=$(submit "$common OUT=$tmp/out/f" "${opts[@]/--array=*/--array=2}")
    wait_job "$id" 300
    states=$(task_states "$id")
    [ "$states" = "2 COMPLETED 0:0" ] || fail "re-run $run of task 2 (job $id): $states"
    "$bin" merge --out "$tmp/out/f/all" "$tmp"/out/f/shard-*
    for f in results.csv sweep.json; do
        cmp "$tmp/out/all/$f" "$tmp/out/f/all/$f" || fail "after re-run $run of task 2: merged $f differs"
    done
    say "sbatch --array=2, run $run: merge whole, $jobs rows, = unsharded byte for byte"
done

total_s=$(secs "$t0")
say "PASS: $jobs jobs, $shards shards on 1 node of 2 CPUs; unsharded ${unsharded_s} s, array ${array_s} s, whole test ${total_s} s"
