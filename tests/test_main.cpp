// Shared GoogleTest main: resets the C random seed before every test so that
// no test depends on the order in which the others ran.
#include <cstdlib>

#include <gtest/gtest.h>

namespace {
class SeedReset : public ::testing::EmptyTestEventListener {
  void OnTestStart(const ::testing::TestInfo&) override { std::srand(0); }
};
}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ::testing::UnitTest::GetInstance()->listeners().Append(new SeedReset);
  return RUN_ALL_TESTS();
}
