#pragma once

#include <chrono>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "alper/campaign/config.h"
#include "alper/campaign/study.h"

namespace alper::apps {

// Each command file adds its subcommand(s) to the program and sets their
// callbacks. Callbacks report errors by throwing alper::Error; main() prints
// them as one line and exits 1.
void AddCheckCommand(CLI::App& app);
void AddDecoyCommand(CLI::App& app);  // decoy (apps/cmd_check.cpp)
void AddCmBenchCommand(CLI::App& app);  // bench cm (apps/bench/bench_cm.cpp)
void AddCmLandmarksCommand(CLI::App& app);  // cm-landmarks (apps/cmd_cm.cpp)
void AddCmExtractCommand(CLI::App& app);    // cm-extract (apps/cmd_cm.cpp)
void AddCampaignCommands(CLI::App& app);  // campaign, campaign merge, report
void AddLocalizeCommand(CLI::App& app);
void AddMethodsCommand(CLI::App& app);  // methods (apps/cmd_methods.cpp)
void AddRegressCommand(CLI::App& app);
void AddGeneratorCommands(CLI::App& app);  // generate, datasets build, bench generate
void AddStereoCommands(CLI::App& app);  // stereo, stereo-pair, stereo-eval
void AddStereoBenchCommand(CLI::App& app);  // bench stereo (apps/bench/bench_stereo.cpp)
void AddDicorBenchCommand(CLI::App& app);  // bench dicor (apps/bench/bench_dicor.cpp)
void AddTptBenchCommand(CLI::App& app);  // bench tpt (apps/bench/bench_tpt.cpp)
void AddStudyCommand(CLI::App& app);  // study run (apps/cmd_study.cpp)
void AddSlurmCommands(CLI::App& app);  // slurm campaign|datasets|status|resubmit (apps/cmd_slurm.cpp)

// The commands' clock, and the seconds elapsed on it since t0.
using Clock = std::chrono::steady_clock;
inline double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Registers a benchmark under `alper bench <name>`.
CLI::App* BenchSubcommand(CLI::App& app, const std::string& name, const std::string& description);

// The folder of the Python generator, the plot scripts and the scene sets:
// the ALPER_SOURCE_DIR environment variable; else <prefix>/share/alper for
// an installed alper (<prefix>/bin/alper); else the source tree it was
// built from (the path compiled in).
std::string SourceDir();

// Adds an option taking one comma-separated list (`--methods cm,dicor`):
// exactly one argument, so positionals after it stay positionals.
template <typename T>
CLI::Option* AddListOption(CLI::App* cmd, const std::string& name, std::vector<T>& values,
                           const std::string& description) {
  return cmd->add_option_function<std::string>(
      name,
      [&values](const std::string& text) {
        values.clear();
        std::stringstream ss(text);
        std::string item;
        while (std::getline(ss, item, ',')) {
          if (item.empty()) continue;
          if constexpr (std::is_same_v<T, std::string>) values.push_back(item);
          else values.push_back(static_cast<T>(std::stod(item)));
        }
      },
      description);
}

// The Python that runs the generator and the plot scripts: Debian's system
// one, which is Blender's.
inline constexpr const char* kPython = "/usr/bin/python3";

// The generator's plan of a scene set (`cli.py datasets plan`): {set, root,
// datasets: [{scene, out, name, complete}]}.
nlohmann::json PlanSet(const std::string& set, const std::string& root);

// The datasets folder of a set: `root`, or datasets/ of SourceDir() when
// empty, absolute and normalised (campaigns compare it as written).
std::string DatasetsRoot(const std::string& root);

// A study file resolved against its scene set under DatasetsRoot(root): the
// generator's plan of the set and the study's campaign on its datasets,
// validated with its methods' options (`alper study run`, `alper slurm study`).
struct PlannedStudy {
  campaign::StudyConfig study;
  std::string root;
  nlohmann::json plan;
  campaign::CampaignConfig config;
};
PlannedStudy PlanStudy(const std::string& study_path, const std::string& root);

// Runs a program with arguments (no shell); returns its exit status. With
// `output`, the program's standard output is captured there instead of shown.
int RunProgram(const std::vector<std::string>& argv, std::string* output = nullptr);

}  // namespace alper::apps
