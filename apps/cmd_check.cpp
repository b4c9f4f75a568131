#include <cstdio>
#include <string>

#include "apps/commands.h"
#include "core/dataset.h"

namespace alper::apps {

void AddCheckCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("check", "Validate a dataset against docs/dataset-format.md");
  auto dir = std::make_shared<std::string>();
  cmd->add_option("DIR", *dir, "dataset folder")->required();
  cmd->callback([dir] {
    const auto problems = CheckDataset(*dir);
    // The first 200 problems; a dataset missing every frame lists thousands.
    constexpr size_t kShown = 200;
    for (size_t i = 0; i < problems.size() && i < kShown; ++i)
      std::printf("%s: %s\n", problems[i].file.c_str(), problems[i].reason.c_str());
    if (problems.size() > kShown) std::printf("... and %zu more\n", problems.size() - kShown);
    if (!problems.empty()) {
      std::printf("%s: %zu problem(s)\n", dir->c_str(), problems.size());
      throw CLI::RuntimeError(1);
    }
    std::printf("%s: valid dataset\n", dir->c_str());
  });
}

}  // namespace alper::apps
