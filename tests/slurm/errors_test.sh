#!/usr/bin/env bash
# slurm/errors: bad input to `alper slurm` is refused with a message that says
# what is wrong, and the job scripts of --dry-run are what the cluster will
# run. Needs no Slurm daemon.
#   errors_test.sh ALPER SOURCE_DIR TINY_DATASET WORK_DIR
set -euo pipefail
ALPER=$1 SRC=$2 TINY=$3 WORK=$4
rm -rf "$WORK"
mkdir -p "$WORK/empty-path"
cd "$WORK"
source "$SRC/tests/slurm/common.sh"

# expect_error PATTERN CMD...: CMD exits non-zero and says PATTERN.
expect_error() {
  local pat=$1 out
  shift
  if out=$("$@" 2>&1); then
    bad "expected a failure: $*"$'\n'"$out"
  elif grep -q -- "$pat" <<<"$out"; then
    ok "$* -> $(grep -- "$pat" <<<"$out" | head -n 1)"
  else
    bad "'$*' failed without saying '$pat':"$'\n'"$out"
  fi
}
# contains FILE TEXT: FILE holds TEXT literally.
contains() {
  if grep -qF -- "$2" "$1"; then ok "$(basename "$1") has: $2"; else bad "$1 lacks: $2"$'\n'"$(cat "$1")"; fi
}

cat >campaign.json <<EOF
{"datasets": ["$TINY"], "methods": ["dr"], "runs_per_config": 4,
 "noise": [{"initial_offset_m": 2}, {"initial_offset_m": 5}], "segment_length_m": [1, 2], "seed": 3}
EOF
cat >missing-dataset.json <<EOF
{"datasets": ["$WORK/no-such-dataset"], "methods": ["dr"], "runs_per_config": 4}
EOF

# -- alper slurm campaign: arguments
expect_error "--config is required" "$ALPER" slurm campaign --out o --tasks 3
expect_error "no such file" "$ALPER" slurm campaign --config nope.json --out o --tasks 3
expect_error "--out is required" "$ALPER" slurm campaign --config campaign.json --tasks 3
expect_error "expected an integer >= 1" "$ALPER" slurm campaign --config campaign.json --out o --tasks 0
expect_error "expected an integer >= 1" "$ALPER" slurm campaign --config campaign.json --out o
expect_error "tasks" "$ALPER" slurm campaign --config campaign.json --out o --tasks three
expect_error "exceeds the campaign's 8 runs" "$ALPER" slurm campaign --config campaign.json --out o --tasks 9 --dry-run
expect_error "no-such-dataset" "$ALPER" slurm campaign --config missing-dataset.json --out o --tasks 2 --dry-run
expect_error "set by alper slurm itself" "$ALPER" slurm campaign --config campaign.json --out o --tasks 2 --array=0-5 --dry-run
expect_error "sbatch not found on PATH" env PATH="$WORK/empty-path" "$ALPER" slurm campaign --config campaign.json --out o --tasks 2
[ ! -e o ] && ok "nothing written by the refused calls" || bad "a refused call wrote $WORK/o"
expect_error "not a campaign submitted with" "$ALPER" slurm status "$WORK"
expect_error "sbatch not found on PATH" env PATH="$WORK/empty-path" "$ALPER" slurm resubmit "$WORK"

# -- the campaign's job scripts (dry run: written, not submitted)
"$ALPER" slurm campaign --config campaign.json --out dry --tasks 3 --partition=p1 --dry-run >dry.txt
cat dry.txt
contains dry.txt "sbatch --array=0-2 '--partition=p1' $WORK/dry/slurm/campaign-array.sh"
contains dry/slurm/campaign-array.sh "#SBATCH --chdir=$WORK"
contains dry/slurm/campaign-array.sh "#SBATCH --output=$WORK/dry/slurm/logs/shard-%a.%A.log"
contains dry/slurm/campaign-array.sh "campaign --config '$WORK/dry/slurm/config.json' --out '$WORK/dry/shards/'\"\$K\" --shard \"\$K/3\" --resume --threads \"\${SLURM_CPUS_PER_TASK:-1}\""
contains dry/slurm/merge.sh "campaign merge --out '$WORK/dry' '$WORK/dry/shards/0' '$WORK/dry/shards/1' '$WORK/dry/shards/2'"
for s in dry/slurm/campaign-array.sh dry/slurm/merge.sh; do
  bash -n "$s" && ok "$s is valid bash" || bad "$s is not valid bash"
done
[ ! -e dry/slurm/submit.json ] && ok "a dry run leaves no submission record" || bad "dry run wrote submit.json"
expect_error "not a campaign submitted with" "$ALPER" slurm status dry
"$ALPER" slurm campaign --config campaign.json --out dry2 --tasks 3 --max-parallel 2 --dry-run >dry2.txt
contains dry2.txt "sbatch --array=0-2%2 "
# The array script run by hand as task 1 of 3 (as slurmd would) does shard 1.
(cd "$WORK" && SLURM_ARRAY_TASK_ID=1 bash dry/slurm/campaign-array.sh >task1.txt 2>&1) &&
  ok "array script as task 1" || bad "array script as task 1 failed: $(cat task1.txt)"
/usr/bin/python3 -c "import json,sys; sys.exit(json.load(open('dry/shards/1/config.json'))['shard'] != {'index': 1, 'count': 3})" &&
  ok "task 1's folder is shard 1/3" || bad "task 1's shard: $(grep -A3 shard dry/shards/1/config.json)"
n=$(($(wc -l <dry/shards/1/runs.csv) - 1))
[ "$n" -eq 3 ] && ok "task 1 of 3 ran 3 of the 8 runs (ids 1, 4, 7)" || bad "task 1 ran $n runs, expected 3"

# -- alper slurm datasets
expect_error "unknown set 'nope'" "$ALPER" slurm datasets --set nope --root roots/a --dry-run
mkdir -p roots/empty roots/complete
copy_dataset "$TINY" roots/complete/tiny
"$ALPER" slurm datasets --set tiny --root roots/complete --dry-run >complete.txt
cat complete.txt
contains complete.txt "tiny: complete, skipped"
contains complete.txt "nothing to submit"
[ ! -e roots/complete/.slurm/tiny/datasets-array.sh ] && ok "no script for a complete set" || bad "a script was written for a complete set"
"$ALPER" slurm datasets --set tiny --root roots/empty --dry-run >empty.txt
cat empty.txt
contains empty.txt "sbatch --array=0 $WORK/roots/empty/.slurm/tiny/datasets-array.sh"
contains roots/empty/.slurm/tiny/datasets-array.sh "0) exec '$ALPER' generate --scene '$SRC/scenes/tiny.json' --out '$WORK/roots/empty/tiny' ;;"
contains roots/empty/.slurm/tiny/datasets-array.sh 'export ALPER_THREADS="${SLURM_CPUS_PER_TASK:-1}"'
bash -n roots/empty/.slurm/tiny/datasets-array.sh && ok "datasets script is valid bash" || bad "datasets script is not valid bash"
out=$(SLURM_ARRAY_TASK_ID=5 bash roots/empty/.slurm/tiny/datasets-array.sh 2>&1) && bad "index 5 accepted" ||
  { grep -q "array index 5: no dataset" <<<"$out" && ok "index 5 refused: $out" || bad "index 5: $out"; }

finish slurm/errors
