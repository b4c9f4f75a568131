#pragma once

#include <string>

#include "alper/core/dataset.h"

namespace alper::tpt::testing {

// The fixture dataset (tests/localizers/tpt/scenes/tpt_small.json, rendered
// by fixture/tpt_small_dataset): ALPER_TPT_TEST_DATASET overrides it.
std::string SmallDatasetDir();
const Dataset& SmallDataset();

}  // namespace alper::tpt::testing
