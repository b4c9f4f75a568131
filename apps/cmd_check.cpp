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
    for (const auto& p : problems) std::printf("%s: %s\n", p.file.c_str(), p.reason.c_str());
    if (!problems.empty()) {
      std::printf("%s: %zu problem(s)\n", dir->c_str(), problems.size());
      throw CLI::RuntimeError(1);
    }
    std::printf("%s: valid dataset\n", dir->c_str());
  });
}

}  // namespace alper::apps
