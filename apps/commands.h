#pragma once

#include <CLI/CLI.hpp>

namespace alper::apps {

// Each command file adds its subcommand(s) to the program and sets their
// callbacks. Callbacks report errors by throwing alper::Error; main() prints
// them as one line and exits 1.
void AddCheckCommand(CLI::App& app);
void AddCampaignCommands(CLI::App& app);  // campaign, campaign merge, report
void AddGeneratorCommands(CLI::App& app);  // generate, datasets build, bench generate

// Registers a benchmark under `alper bench <name>`.
CLI::App* BenchSubcommand(CLI::App& app, const std::string& name, const std::string& description);

// The repository root (source tree), for the Python generator: the
// ALPER_SOURCE_DIR environment variable or the path compiled in.
std::string SourceDir();

// Runs a program with arguments (no shell); returns its exit status.
int RunProgram(const std::vector<std::string>& argv);

}  // namespace alper::apps
