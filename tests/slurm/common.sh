# Helpers of the slurm/ test scripts (sourced): counted checks, dataset copies.
passed=0 failed=0
ok() { echo "ok: $*"; passed=$((passed + 1)); }
bad() { echo "FAIL: $*"; failed=$((failed + 1)); }
# copy_dataset SRC DST: the dataset without its derived/ caches (other tests may be writing them).
copy_dataset() { mkdir -p "$2" && tar -C "$1" --exclude=./derived -cf - . | tar -C "$2" -xf -; }
# finish NAME: the closing count line; fails when a check failed.
finish() {
  echo "$1: $passed passed, $failed failed"
  [ "$failed" -eq 0 ]
}
