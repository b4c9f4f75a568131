#!/usr/bin/env bash
# slurm/cluster: `alper slurm` on a real single-node Slurm (munged, slurmctld,
# slurmd started by scripts/slurm-local in WORK_DIR/daemons, stopped on exit
# whatever happens).
#  1. a small campaign (tiny dataset, dr + dicor, 32 runs) as an array of 3
#     shard tasks + merge job on a cold cache, then locally: runs.csv and
#     summary.json identical (but for the wall-time columns);
#  2. a task that fails (shard 0: its folder is a file) and a shard cut short
#     (shard 2): the merge job is dropped, `alper slurm status` names the two,
#     `alper slurm resubmit` reruns only tasks 0 and 2, finished shard 1 is
#     not touched, kept runs are not redone, and the result is again identical;
#  3. `alper slurm datasets --set tiny` renders the tiny scene through Slurm
#     (files byte-identical to the local fixture) and skips complete datasets;
#  4. `alper slurm study` on two tiny cells: render array, campaign array,
#     merge and report jobs; `alper study run` on them gives the same rows.
# Exit 77 (CTest: skipped) only when the daemons cannot start here.
#   cluster_test.sh ALPER SOURCE_DIR TINY_DATASET WORK_DIR
set -euo pipefail
ALPER=$1 SRC=$2 TINY=$3 WORK=$4
PY=/usr/bin/python3
# Daemons left by a run that was killed (e.g. a CTest timeout) are stopped first.
[ -f "$WORK/daemons/slurm.conf" ] && "$SRC/scripts/slurm-local" stop "$WORK/daemons" 2>/dev/null || true
rm -rf "$WORK"
mkdir -p "$WORK"
cd "$WORK"
source "$SRC/tests/slurm/common.sh"
now() { date +%s.%N; }
secs() { $PY -c "print('%.1f' % ($2 - $1))"; }

if ! command -v sbatch >/dev/null || ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  echo "SKIPPED: slurm-wlm / munge are not installed (scripts/setup installs them); no daemon can start"
  exit 77
fi
DAEMONS=$WORK/daemons
stop_daemons() { "$SRC/scripts/slurm-local" stop "$DAEMONS" || true; }
trap stop_daemons EXIT
trap 'exit 143' INT TERM  # through the EXIT trap: the daemons are stopped on a kill too
set +e
env_line=$("$SRC/scripts/slurm-local" start "$DAEMONS" 2>"$WORK/start.err")
rc=$?
set -e
cat "$WORK/start.err"
if [ $rc -eq 3 ]; then
  echo "SKIPPED: the Slurm daemons cannot start on this machine: $(tail -n 1 "$WORK/start.err")"
  exit 77
fi
[ $rc -eq 0 ] || { echo "FAIL: scripts/slurm-local start exited $rc"; exit 1; }
eval "$env_line"
echo "SLURM_CONF=$SLURM_CONF"

# same_result A B: runs.csv rows and summary.json identical but for wall times.
same_result() {
  $PY - "$1" "$2" <<'EOF'
import csv, json, sys
a, b = sys.argv[1:3]
def rows(d):
    with open(d + "/runs.csv") as f:
        r = list(csv.DictReader(f))
    for x in r:
        x.pop("runtime_ms")
    return r
WALL_TIME_KEYS = {"median_runtime_ms", "mean_runtime_ms", "runs_per_core_second"}
def strip(j):
    if isinstance(j, dict):
        return {k: strip(v) for k, v in j.items() if k not in WALL_TIME_KEYS}
    if isinstance(j, list):
        return [strip(v) for v in j]
    return j
ra, rb = rows(a), rows(b)
assert len(ra) == len(rb), "%d rows vs %d" % (len(ra), len(rb))
for x, y in zip(ra, rb):
    assert x == y, "run %s differs:\n%s\n%s" % (x["run_id"], x, y)
sa, sb = (strip(json.load(open(d + "/summary.json"))) for d in (a, b))
assert sa == sb, "summary.json differs"
ca, cb = (json.load(open(d + "/config.json")) for d in (a, b))
assert ca == cb, "config.json differs"
est = sum(r["estimated"] == "1" for r in ra)
searched = sum(r["method"] == "dicor" and ("optimum" in r["reason"] or r["estimated"] == "1") for r in ra)
# A campaign with DICOR must exercise its search.
assert "dicor" not in sa["methods"] or searched >= 8, \
    "only %d DICOR runs reached the ZNCC search: the test would not exercise it" % searched
print("%d runs identical (%d estimates, %d DICOR searches, methods %s)" % (len(ra), est, searched, sorted(sa["methods"])))
EOF
}

# A private copy of the tiny dataset: the campaign writes DICOR's cache into
# its derived/ folder. DICOR with a 2-acquisition buffer, so that its runs on
# the 5-frame dataset do the ZNCC search (their scores are in runs.csv).
copy_dataset "$TINY" tiny
cat >campaign.json <<EOF
{"datasets": ["$WORK/tiny"], "runs_per_config": 8,
 "methods": ["dr", {"method": "dicor", "options": {"buffer": {"min_entries": 2, "min_footprint_shift_m": 0.3}}}],
 "noise": [{"initial_offset_m": 2}, {"initial_offset_m": 5, "step_error_m": 0.1}],
 "segment_length_m": [1, 2], "seed": 3}
EOF

# -- 1. the campaign through the array on a cold cache (the three tasks all
# compute the dataset's stereo/DICOR products: atomic writes), then locally
# on the cache they left: the same result.
t0=$(now)
if "$ALPER" slurm campaign --config campaign.json --out array --tasks 3 --wait >array.txt 2>&1; then
  ok "array campaign ran"
else
  bad "array campaign failed"
fi
t1=$(now)
array_s=$(secs "$t0" "$t1")
cat array.txt
ls tiny/derived/dicor/*/000004.json >/dev/null 2>&1 && ok "the array tasks wrote DICOR's cache" || bad "no DICOR cache after the array"
t0=$(now)
"$ALPER" campaign --config campaign.json --out local --threads 1 >local.txt 2>&1 || { cat local.txt; exit 1; }
t1=$(now)
local_s=$(secs "$t0" "$t1")
tail -n 1 local.txt
if msg=$(same_result local array 2>&1); then ok "array == local: $msg"; else bad "array != local: $msg"; fi
for k in 0 1 2; do
  log=$(ls array/slurm/logs/shard-$k.*.log 2>/dev/null | head -n 1)
  if [ -n "$log" ] && grep -q "run(s) in this shard" "$log"; then
    ok "task $k ran under Slurm: $(grep 'run(s) in this shard' "$log")"
  else
    bad "no Slurm log of shard task $k"
  fi
done
$PY -c "import json,sys; r=json.load(open('array/slurm/submit.json')); s=r['submissions']; sys.exit(0 if len(s)==1 and s[0]['indices']==[0,1,2] and s[0]['array_job']>0 and s[0]['merge_job']>0 else 1)" &&
  ok "submit.json records one array job of tasks 0-2 and its merge job" || bad "submit.json: $(cat array/slurm/submit.json)"
"$ALPER" slurm status array >status.txt
grep -q "32/32 runs in 3 shard(s), 0 incomplete; merged result complete" status.txt &&
  ok "status: $(tail -n 1 status.txt)" || bad "status: $(cat status.txt)"
"$ALPER" slurm resubmit array >resub0.txt
grep -q "nothing to do" resub0.txt && ok "resubmit of a complete campaign submits nothing" || bad "resubmit: $(cat resub0.txt)"
if out=$("$ALPER" slurm campaign --config campaign.json --out array --tasks 3 2>&1); then
  bad "a second submission into the same folder was accepted"
else
  grep -q "submitted already" <<<"$out" && ok "second submission refused: $out" || bad "second submission: $out"
fi

# -- 2. a failing task and a shard cut short, then resubmission
mkdir -p fail/shards
echo "not a folder" >fail/shards/0  # task 0 cannot write its shard folder: it fails
if "$ALPER" slurm campaign --config campaign.json --out fail --tasks 3 --wait >fail.txt 2>&1; then
  bad "a campaign with a failing task reported success"
else
  grep -q "alper slurm resubmit" fail.txt && ok "failed task reported: $(tail -n 1 fail.txt)" || bad "fail: $(cat fail.txt)"
fi
[ ! -e fail/summary.json ] && ok "no merged result after a failed task (merge job dropped)" || bad "merged despite a failed task"
grep -q "error" fail/slurm/logs/shard-0.*.log && ok "task 0's log: $(grep error fail/slurm/logs/shard-0.*.log | head -n 1)" || bad "task 0 log has no error"
# Cut shard 2 short: keep its first 3 runs and half of a fourth line (a killed write).
head -n 4 fail/shards/2/runs.csv >cut.csv
sed -n 5p fail/shards/2/runs.csv | cut -c 1-20 | tr -d '\n' >>cut.csv
mv cut.csv fail/shards/2/runs.csv
rm fail/shards/2/summary.json
"$ALPER" slurm status fail >fstatus.txt
cat fstatus.txt
grep -q "shard 0: 0/11 runs$" fstatus.txt && grep -q "shard 1: 11/11 runs complete" fstatus.txt &&
  grep -q "shard 2: 3/10 runs$" fstatus.txt && ok "status names shards 0 and 2 as unfinished" || bad "status: $(cat fstatus.txt)"
rm fail/shards/0
sum1=$(sha256sum fail/shards/1/runs.csv fail/shards/1/summary.json)
mtime1=$(stat -c %Y.%y fail/shards/1/runs.csv)
sleep 1
if "$ALPER" slurm resubmit fail --wait >resub.txt 2>&1; then ok "resubmit ran"; else bad "resubmit failed"; fi
cat resub.txt
grep -q "shard task(s) 0,2 of 3" resub.txt &&
  $PY -c "import json,sys; s=json.load(open('fail/slurm/submit.json'))['submissions']; sys.exit(0 if [x['indices'] for x in s]==[[0,1,2],[0,2]] else 1)" &&
  ok "only tasks 0 and 2 resubmitted: $(grep 'array job' resub.txt)" || bad "resubmitted: $(grep 'array job' resub.txt); $(cat fail/slurm/submit.json)"
[ "$(sha256sum fail/shards/1/runs.csv fail/shards/1/summary.json)" = "$sum1" ] &&
  [ "$(stat -c %Y.%y fail/shards/1/runs.csv)" = "$mtime1" ] && ok "finished shard 1 untouched" || bad "shard 1 was rewritten"
log2=$(ls -t fail/slurm/logs/shard-2.*.log | head -n 1)
grep -q "7 done now, 3 already done (a cut last line" "$log2" && ok "shard 2 kept its 3 runs: $(grep 'run(s) in this shard' "$log2")" ||
  bad "shard 2 log: $(cat "$log2")"
if msg=$(same_result local fail 2>&1); then ok "resubmitted == local: $msg"; else bad "resubmitted != local: $msg"; fi

# -- 3. datasets through Slurm
mkdir -p roots/complete roots/new
copy_dataset "$TINY" roots/complete/tiny
"$ALPER" slurm datasets --set tiny --root roots/complete >dcomplete.txt
grep -q "tiny: complete, skipped" dcomplete.txt && grep -q "nothing to submit" dcomplete.txt &&
  ok "complete dataset skipped, nothing submitted" || bad "complete set: $(cat dcomplete.txt)"
t0=$(now)
if "$ALPER" slurm datasets --set tiny --root roots/new --wait >dnew.txt 2>&1; then ok "tiny rendered through Slurm"; else bad "tiny through Slurm failed"; fi
t1=$(now)
render_s=$(secs "$t0" "$t1")
cat dnew.txt
"$ALPER" check roots/new/tiny >/dev/null && ok "alper check passes on the Slurm-rendered dataset" || bad "alper check failed on roots/new/tiny"
if msg=$($PY - roots/new/tiny "$TINY" <<'EOF'
import json, sys
a, b = (json.load(open(d + "/manifest.json")) for d in sys.argv[1:3])
ca, cb = ({k: v["sha256"] for k, v in m["files"].items()} for m in (a, b))
assert ca == cb, "checksums differ: %s" % sorted(k for k in set(ca) | set(cb) if ca.get(k) != cb.get(k))[:5]
print("%d files byte-identical to the local fixture" % len(ca))
EOF
); then ok "$msg"; else bad "Slurm-rendered dataset differs: $msg"; fi
"$ALPER" slurm datasets --set tiny --root roots/new >dagain.txt
grep -q "nothing to submit" dagain.txt && ok "second run: nothing to submit" || bad "second run: $(cat dagain.txt)"

# -- 4. a study through Slurm: render array, campaign array after it, merge,
# report; then `alper study run` on the rendered datasets gives the same rows.
cat >study.json <<EOF
{"scene_set": "study_tiny",
 "campaign": {"methods": ["dr", "cm"], "noise": [{"initial_offset_m": 2, "step_error_m": 0.02}],
              "runs_per_config": 6, "segment_length_m": [1, 2], "seed": 4}}
EOF
t0=$(now)
if "$ALPER" slurm study study.json --out study_array --root roots/study --tasks 2 --wait >study.txt 2>&1; then
  ok "study ran through Slurm"
else
  bad "study through Slurm failed: $(tail -n 3 study.txt)"
fi
t1=$(now)
study_s=$(secs "$t0" "$t1")
cat study.txt
grep -q "array job .*: 2 dataset(s)" study.txt && grep -q "report job" study.txt &&
  ok "render array, campaign array, merge and report jobs submitted" || bad "study jobs: $(cat study.txt)"
[ -f study_array/summary.md ] && [ -f study_array/study_heatmaps_cm.png ] && ok "the report job wrote summary.md and the heatmaps" ||
  bad "no report in study_array: $(ls study_array)"
"$ALPER" study run study.json --out study_local --root roots/study --threads 1 >study_local.txt 2>&1 ||
  { cat study_local.txt; exit 1; }
grep -q "(0 to render)" study_local.txt && ok "the local study found the Slurm-rendered datasets complete" ||
  bad "local study: $(head -n 3 study_local.txt)"
if msg=$(same_result study_local study_array 2>&1) && grep -q "^24 runs identical" <<<"$msg"; then
  ok "Slurm study == local study: $msg"
else
  bad "Slurm study != local study: $msg"
fi

echo "figures: array of 3 tasks + merge $array_s s on $(nproc) CPUs (cold cache); local campaign $local_s s (1 thread, warm cache); tiny scene through Slurm $render_s s; two-cell study through Slurm $study_s s"
finish slurm/cluster
