#!/usr/bin/env bash
# package/consumer: `cmake --install` of this build into a fresh prefix, then
# a project outside the tree (tests/package/consumer) configured against it
# with find_package(alper), built and run; and the installed alper finds the
# Python and scene sets installed beside it.
#   consumer_test.sh BUILD_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
BUILD=$1 SRC=$2 WORK=$3
rm -rf "$WORK"
mkdir -p "$WORK"
source "$SRC/tests/slurm/common.sh"
cmake --install "$BUILD" --prefix "$WORK/prefix" >"$WORK/install.log"
for f in include/alper/core/pose.h include/alper/localizers/cm/cm_localizer.h include/alper/campaign/config.h \
         lib/cmake/alper/alperConfig.cmake lib/cmake/alper/alperTargets.cmake bin/alper \
         share/alper/generator/cli.py share/alper/scripts/report.py share/alper/scenes/sets/table1.json; do
  [ -e "$WORK/prefix/$f" ] && ok "installed $f" || bad "not installed: $f"
done
if cmake -S "$SRC/tests/package/consumer" -B "$WORK/consumer" -DCMAKE_PREFIX_PATH="$WORK/prefix" \
     -DCMAKE_BUILD_TYPE=Release >"$WORK/configure.log" 2>&1 &&
   cmake --build "$WORK/consumer" >"$WORK/build.log" 2>&1; then
  ok "the consumer configured with find_package(alper) and built"
else
  cat "$WORK/configure.log" "$WORK/build.log"
  bad "the consumer did not configure or build"
fi
out=$("$WORK/consumer/consumer" 2>&1) || bad "the consumer failed: $out"
[ "$(grep ^method <<<"$out" | tr '\n' ' ')" = "method dr method cm method dicor method tpt " ] &&
  ok "the installed registry lists dr, cm, dicor, tpt" || bad "methods: $out"
grep -q "^runs 12$" <<<"$out" && ok "a campaign config validated: 12 runs" || bad "config: $out"
grep -q "^pose 1.439 2.240$" <<<"$out" && ok "poses compose" || bad "pose: $out"
# A set that exists only in the installed share/alper, naming a scene that
# exists nowhere: the installed alper must read the sets beside it (not the
# source tree it was built from), and the error names the installed path.
echo '{"scenes": ["no_such_scene.json"]}' >"$WORK/prefix/share/alper/scenes/sets/only_installed.json"
msg=$(env -u ALPER_SOURCE_DIR "$WORK/prefix/bin/alper" datasets build --set only_installed --root "$WORK/datasets" 2>&1) &&
  bad "a set naming a missing scene was built"
grep -q "$WORK/prefix/share/alper/scenes/no_such_scene.json: cannot read" <<<"$msg" &&
  ok "the installed alper runs the installed generator on the installed sets" || bad "the installed alper: $msg"
finish package/consumer
