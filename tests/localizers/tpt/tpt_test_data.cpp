#include "alper/tests/localizers/tpt/tpt_test_data.h"

#include <cstdlib>

namespace alper::tpt::testing {

std::string SmallDatasetDir() {
  if (const char* dir = std::getenv("ALPER_TPT_TEST_DATASET")) return dir;
  return std::string(ALPER_BINARY_DIR) + "/test-data/tpt_small";
}

const Dataset& SmallDataset() {
  static const Dataset dataset = Dataset::Open(SmallDatasetDir());
  return dataset;
}

}  // namespace alper::tpt::testing
