#pragma once

#include <string>

#include "alper/core/dataset.h"

namespace alper::testing {

// A fresh empty folder under /tmp, unique per test.
std::string FreshDir(const std::string& name);

// `alper ARGS` of this build, run through the shell: its exit status, and
// what it printed (stdout and stderr) in *output when given.
int RunAlper(const std::string& args, std::string* output = nullptr);

// A small, self-consistent dataset built in C++ (3 frames, 64x48 images, a
// 16 m x 16 m site): contract tests need no Blender.
DatasetContent TinyDatasetContent();

}  // namespace alper::testing
