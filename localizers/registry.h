#pragma once

#include <deque>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "alper/core/dataset.h"
#include "alper/localizers/common/method.h"

namespace alper::loc {

// The localisers campaigns and the command line can run: the built-in ones
// (localizers/registry.cpp: dr, cm, dicor, tpt), then any registered at run
// time. Adding a method is a folder that builds its `Method` and one line in
// registry.cpp.
// A deque: a method found stays where it is when another is registered.
const std::deque<Method>& Methods();
const Method& FindMethod(const std::string& name);  // throws listing the known ones
// Adds a method (e.g. a test's); throws on an empty name, a name already
// taken or a missing factory. Not thread-safe: register before running
// campaigns.
void RegisterMethod(Method method);
std::unique_ptr<LocalizerFactory> MakeFactory(const std::string& method, const Dataset& dataset,
                                              const nlohmann::json& options);
// Throws, naming the method and the option, unless `method` exists and takes
// `options`; needs no dataset.
void CheckOptions(const std::string& method, const nlohmann::json& options);

}  // namespace alper::loc
