// The `alper` command-line program: parses arguments and calls the libraries.
#include <cstdio>

#include <CLI/CLI.hpp>

#include "alper/apps/commands.h"
#include "alper/core/error.h"

int main(int argc, char** argv) {
  CLI::App app{"ALPER: vision-based absolute localisation of planetary rovers"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "alper 0.1.0");
  // `alper bench <name>` is filled by the modules' Add*Commands below.
  app.add_subcommand("bench", "Standard benchmarks with a time breakdown")->require_subcommand(1);
  alper::apps::AddGeneratorCommands(app);
  alper::apps::AddCheckCommand(app);
  alper::apps::AddDecoyCommand(app);
  alper::apps::AddDicorBenchCommand(app);
  alper::apps::AddCmBenchCommand(app);
  alper::apps::AddCmLandmarksCommand(app);
  alper::apps::AddCmExtractCommand(app);
  alper::apps::AddTptBenchCommand(app);
  alper::apps::AddStereoCommands(app);
  alper::apps::AddStereoBenchCommand(app);
  alper::apps::AddCampaignCommands(app);
  alper::apps::AddLocalizeCommand(app);
  alper::apps::AddMethodsCommand(app);
  alper::apps::AddRegressCommand(app);
  alper::apps::AddSlurmCommands(app);
  alper::apps::AddStudyCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const alper::Error& e) {
    std::fprintf(stderr, "alper: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "alper: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
