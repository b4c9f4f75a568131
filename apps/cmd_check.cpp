#include <cstdio>
#include <string>

#include "alper/apps/commands.h"
#include "alper/core/dataset.h"
#include "alper/core/decoy.h"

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

void AddDecoyCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "decoy", "A copy of a dataset whose orbital map is another place's (point-reflected through its centre): "
               "every fix on it is a false alarm");
  auto dir = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  cmd->add_option("DIR", *dir, "dataset folder")->required();
  cmd->add_option("--out", *out, "the decoy's folder (new or empty)")->required();
  cmd->callback([dir, out] {
    const Dataset d = Dataset::Open(*dir);
    WriteDecoyDataset(d, *out);
    std::printf("%s: decoy of %s (%d frames, %zu rocks reflected through the map centre)\n", out->c_str(),
                d.name().c_str(), d.frame_count(), d.rocks().size());
  });
}

}  // namespace alper::apps
