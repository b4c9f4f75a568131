#pragma once

#include <functional>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "alper/core/dataset.h"
#include "alper/localizers/common/localizer.h"

namespace alper::loc {

// What the campaign, `alper localize` and `alper methods` know of a
// localiser: each method builds its entry in its own folder and the registry
// (localizers/registry.h) lists it.
struct Method {
  std::string name;         // as campaigns and the command line name it
  std::string description;  // one line
  // CM and DICOR runs stop at their first estimate (as in the paper); TPT and
  // the dead-reckoning baseline cover the whole sub-segment.
  bool stop_at_first_estimate = true;
  // The factory (the method's noise-independent cache) for one dataset from
  // a JSON options object, which the method validates: errors name `where`.
  std::function<std::unique_ptr<LocalizerFactory>(const Dataset& dataset, const nlohmann::json& options,
                                                  const std::string& where)>
      make_factory;
  // Validates an options object without a dataset, as make_factory would
  // (errors name `where`): a campaign's options are checked before anything
  // is rendered or run. Empty: any object is accepted here.
  std::function<void(const nlohmann::json& options, const std::string& where)> check_options;
  // The default options, as the options object spells them.
  std::function<nlohmann::json()> default_options;
};

// Dead reckoning ("dr"): answers its input pose. The baseline every
// localiser is compared with (its error is the input error); it takes no
// options.
Method DeadReckoningMethod();

}  // namespace alper::loc
