// `alper generate`, `alper datasets build` and `alper bench generate` run the
// Python generator (generator/cli.py), which validates the scene spec and
// drives Blender; all their arguments are passed through unchanged.
#include <string>
#include <vector>

#include "alper/apps/commands.h"
#include "alper/core/error.h"

namespace alper::apps {
namespace {

void AddPassThrough(CLI::App* cmd, const std::vector<std::string>& prefix) {
  cmd->allow_extras();
  cmd->prefix_command();
  // -h and --help go to the generator too: its options are listed there.
  cmd->set_help_flag();
  cmd->callback([cmd, prefix] {
    std::vector<std::string> argv = {kPython, SourceDir() + "/generator/cli.py"};
    argv.insert(argv.end(), prefix.begin(), prefix.end());
    for (const auto& extra : cmd->remaining()) argv.push_back(extra);
    const int status = RunProgram(argv);
    if (status != 0) throw CLI::RuntimeError(status);
  });
}

}  // namespace

void AddGeneratorCommands(CLI::App& app) {
  AddPassThrough(app.add_subcommand("generate",
                                    "Render one dataset with Blender: --scene S.json --out DIR "
                                    "[--seed N] [--frames A:B] [--samples N] (see --help)"),
                 {"generate"});
  auto* datasets = app.add_subcommand("datasets", "Dataset sets");
  datasets->require_subcommand(1);
  AddPassThrough(datasets->add_subcommand(
                     "build", "Generate a set of scenes, skipping complete datasets: "
                              "[--set NAME] [--jobs N] [--root DIR]"),
                 {"datasets", "build"});
  AddPassThrough(BenchSubcommand(app, "generate", "Scene build time and seconds per stereo pair"),
                 {"bench"});
}

}  // namespace alper::apps
