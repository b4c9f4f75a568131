#pragma once

#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/dataset.h"
#include "localizers/common/localizer.h"

namespace alper::campaign {

// The localisers a campaign can run, by name. Each entry builds the method's
// factory (its noise-independent cache) for one dataset from a JSON options
// object, which the method validates.
struct MethodInfo {
  std::string name;
  std::string description;
  // CM and DICOR runs stop at their first estimate (as in the paper); TPT and
  // the dead-reckoning baseline cover the whole sub-segment.
  bool stop_at_first_estimate = true;
};

std::vector<MethodInfo> KnownMethods();
const MethodInfo& FindMethod(const std::string& name);  // throws listing the known ones
std::unique_ptr<loc::LocalizerFactory> MakeFactory(const std::string& method,
                                                   const Dataset& dataset,
                                                   const nlohmann::json& options);

}  // namespace alper::campaign
