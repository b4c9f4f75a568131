// `alper localize`: localisers along a whole dataset, with a table of errors
// against dead reckoning and a trajectory plot.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "alper/apps/commands.h"
#include "alper/campaign/localize.h"
#include "alper/localizers/registry.h"
#include "alper/core/error.h"
#include "alper/core/json_io.h"

namespace alper::apps {
namespace {

struct LocalizeArgs {
  std::vector<std::string> methods;
  std::string dataset, out, options_path, input = "odometry";
  double offset_m = 5, heading_deg = 3, step_m = 0, step_heading_deg = 0, feature_px = 10;
  long long seed = 1;
  bool plot = true;
};

std::string Cell(double v, const char* fmt = "%.2f") {
  if (std::isnan(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, fmt, v);
  return b;
}

}  // namespace

void AddLocalizeCommand(CLI::App& app) {
  auto a = std::make_shared<LocalizeArgs>();
  auto* cmd = app.add_subcommand("localize", "Run localisers along a dataset against dead reckoning");
  AddListOption(cmd, "--method", a->methods, "dr, tpt, cm, dicor (comma list; alper methods lists them)")->required();
  cmd->add_option("DATASET", a->dataset, "dataset folder")->required();
  cmd->add_option("--out", a->out, "output folder: <method>.csv per method, summary.json, trajectories.png")->required();
  cmd->add_option("--input", a->input, "input poses: 'odometry' (the dataset's drift model) or 'truth' (ground-truth increments)")
      ->check(CLI::IsMember({"odometry", "truth"}));
  // Finite ranges: an infinite error reached the localisers' fits as a
  // non-finite correspondence instead of a named argument (NaN passes a
  // range, hence the finiteness check).
  const CLI::Validator finite(
      [](std::string& text) {
        try {
          return std::isfinite(std::stod(text)) ? std::string() : "Value " + text + " is not a finite number";
        } catch (const std::exception&) {
          return "Value " + text + " is not a number";
        }
      },
      "FINITE");
  cmd->add_option("--initial-offset-m", a->offset_m, "initial position error, m")
      ->capture_default_str()->check(finite)->check(CLI::Range(0.0, 1e4));
  cmd->add_option("--initial-heading-deg", a->heading_deg, "initial heading error, deg")
      ->capture_default_str()->check(finite)->check(CLI::Range(0.0, 180.0));
  cmd->add_option("--step-error-m", a->step_m, "extra position error per step, m (RMS)")
      ->capture_default_str()->check(finite)->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--step-heading-deg", a->step_heading_deg, "extra heading error per step, deg")
      ->capture_default_str()->check(finite)->check(CLI::Range(0.0, 180.0));
  cmd->add_option("--feature-noise-px", a->feature_px, "operator click error on rover images (TPT), px")
      ->capture_default_str()->check(finite)->check(CLI::Range(0.0, 1e4));
  cmd->add_option("--options", a->options_path, "JSON file {\"<method>\": {options}}")->check(CLI::ExistingFile);
  cmd->add_option("--seed", a->seed, "seed of the noise roll")->capture_default_str();
  cmd->add_flag("!--no-plot", a->plot, "skip the trajectory plot");
  cmd->callback([a] {
    const Dataset dataset = Dataset::Open(a->dataset);
    nlohmann::json options = nlohmann::json::object();
    if (!a->options_path.empty()) options = LoadJsonFile(a->options_path);
    for (const auto& m : a->methods) loc::FindMethod(m);
    campaign::NoiseConfig noise;
    noise.initial_offset_m = a->offset_m;
    noise.initial_heading_deg = a->heading_deg;
    noise.step_error_m = a->step_m;
    noise.step_heading_deg = a->step_heading_deg;
    noise.feature_noise_px = a->feature_px;
    // An earlier localisation of this dataset is replaced; anything else in
    // the folder is the user's and is never overwritten.
    namespace fs = std::filesystem;
    if (fs::exists(a->out) && !fs::is_empty(a->out)) {
      const fs::path previous = fs::path(a->out) / "summary.json";
      bool ours = false;
      if (fs::is_regular_file(previous)) {
        try {
          const nlohmann::json p = LoadJsonFile(previous.string());
          ours = p.value("dataset", std::string()) == dataset.name() && p.contains("methods");
        } catch (const Error&) {
        }
      }
      if (!ours)
        throw Error(a->out + ": not empty and holds no earlier `alper localize` of " + dataset.name() +
                    " (summary.json); choose an empty or new folder (nothing was written)");
    }
    fs::create_directories(a->out);
    nlohmann::json summary = {{"dataset", dataset.name()}, {"noise", noise.ToJson()},
                              {"input", a->input}, {"seed", a->seed}, {"methods", nlohmann::json::object()}};
    std::printf("%s: %d frames, input = %s + initial error %.1f m / %.1f deg\n",
                dataset.name().c_str(), dataset.frame_count(), a->input.c_str(), a->offset_m,
                a->heading_deg);
    std::printf("%-7s %6s %9s %10s %9s %9s %12s %13s %9s\n", "method", "frames", "estimates",
                "mean err m", "max err m", "success", "final DR m", "final nav m", "ms/frame");
    for (const auto& m : a->methods) {
      const nlohmann::json method_options = options.contains(m) ? options[m] : nlohmann::json::object();
      campaign::LocalizeSummary s;
      const auto results = campaign::LocalizeAlong(
          dataset, m, method_options, noise, static_cast<uint64_t>(a->seed), 1.25, &s,
          a->input == "odometry");
      campaign::WriteFrameResults(a->out + "/" + m + ".csv", results);
      std::printf("%-7s %6d %9d %10s %9s %8s%% %12s %13s %9s\n", m.c_str(), s.frames, s.estimates,
                  Cell(s.mean_error_m).c_str(), Cell(s.max_error_m).c_str(),
                  s.estimates ? Cell(100 * s.success_rate, "%.0f").c_str() : "-",
                  Cell(s.final_input_error_m).c_str(), Cell(s.final_navigation_error_m).c_str(),
                  Cell(s.runtime_ms / std::max(1, s.frames), "%.1f").c_str());
      if (s.estimates == 0 && !s.last_reason.empty())
        std::printf("        no estimate: %s\n", s.last_reason.c_str());
      auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
      summary["methods"][m] = {{"frames", s.frames}, {"estimates", s.estimates},
                               {"successes", s.successes}, {"success_rate", s.success_rate},
                               {"mean_error_m", num(s.mean_error_m)}, {"max_error_m", num(s.max_error_m)},
                               {"mean_yaw_error_deg", num(s.mean_yaw_error_deg)},
                               {"final_dr_error_m", num(s.final_input_error_m)},
                               {"final_navigation_error_m", num(s.final_navigation_error_m)},
                               {"distance_m", s.distance_m}, {"runtime_ms", s.runtime_ms},
                               {"last_reason", s.last_reason}};
    }
    SaveJsonFileAtomic(a->out + "/summary.json", summary);
    if (a->plot) {
      const int status = RunProgram({kPython, SourceDir() + "/scripts/plot_localize.py",
                                     a->dataset, a->out});
      if (status != 0) throw CLI::RuntimeError(status);
    }
  });
}

}  // namespace alper::apps
