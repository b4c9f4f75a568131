// `alper regress`: closed loop from scene specs to localisation metrics,
// compared with the committed baselines in tests/baselines/.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "alper/apps/commands.h"
#include "alper/campaign/config.h"
#include "alper/campaign/regress.h"
#include "alper/campaign/runner.h"
#include "alper/core/error.h"
#include "alper/core/file_util.h"
#include "alper/core/parallel.h"
#include "alper/core/json_io.h"

namespace fs = std::filesystem;

namespace alper::apps {
namespace {

struct RegressArgs {
  std::string level = "small";
  std::string work;
  bool update = false;
  int threads = 0;
};

}  // namespace

void AddRegressCommand(CLI::App& app) {
  auto a = std::make_shared<RegressArgs>();
  auto* cmd = app.add_subcommand(
      "regress", "End-to-end regression: generate, localise in short campaigns, compare with baselines");
  cmd->add_option("--level", a->level, "tests/regress/<level>.json: small (CI) or full")->capture_default_str();
  cmd->add_option("--work", a->work, "working folder for datasets and campaign (default build/regress-<level>)");
  cmd->add_flag("--update", a->update, "rewrite tests/baselines/<level>.json with the current metrics");
  cmd->add_option("--threads", a->threads, "campaign threads (default: all cores)");
  cmd->callback([a] {
    const std::string src = SourceDir();
    const std::string level_path = src + "/tests/regress/" + a->level + ".json";
    const std::string baseline_path = src + "/tests/baselines/" + a->level + ".json";
    const nlohmann::json level = LoadJsonFile(level_path);
    const std::string work = a->work.empty() ? "build/regress-" + a->level : a->work;
    const auto* scenes = JsonFind(level, "scenes");
    if (!scenes || !scenes->is_array() || scenes->empty())
      throw Error(level_path + ": key 'scenes' must be a non-empty array of scene files");
    nlohmann::json campaign_json = JsonGet<nlohmann::json>(level, "campaign", level_path);
    campaign_json["datasets"] = nlohmann::json::array();
    campaign_json["datasets_root"] = fs::absolute(work).string();
    // 1. Datasets (generate skips the ones already complete).
    for (const auto& s : *scenes) {
      if (!s.is_string()) throw Error(level_path + ": scenes must be strings");
      const std::string scene = src + "/" + s.get<std::string>();
      const std::string name = fs::path(scene).stem().string();
      std::printf("regress: dataset %s\n", name.c_str());
      const int status = RunProgram({kPython, src + "/generator/cli.py", "generate",
                                     "--scene", scene, "--out", work + "/" + name});
      if (status != 0) throw Error("regress: generating " + scene + " failed (status " + std::to_string(status) + ")");
      campaign_json["datasets"].push_back(name);
    }
    // 2. The campaign, from scratch.
    const campaign::CampaignConfig config = campaign::CampaignConfig::FromJson(campaign_json, level_path);
    campaign::CampaignOptions opt;
    opt.out_dir = work + "/campaign";
    opt.threads = a->threads;
    fs::remove_all(opt.out_dir);
    std::printf("regress: campaign of %zu runs\n", config.TotalRuns());
    std::fflush(stdout);
    const int threads = DefaultThreads(a->threads);
    const double calibration_before = campaign::CalibrationMs(threads);
    campaign::RunCampaign(config, opt);
    // The machine's speed around the campaign, for its timings.
    const double calibration_ms = 0.5 * (calibration_before + campaign::CalibrationMs(threads));
    const nlohmann::json summary = LoadJsonFile(opt.out_dir + "/summary.json");
    // 3. Compare or update.
    if (a->update) {
      nlohmann::json baseline = {{"level", a->level}, {"calibration_ms", calibration_ms}, {"methods", summary["methods"]}};
      for (auto& [method, m] : baseline["methods"].items()) {
        m.erase("per_noise");
        m.erase("per_terrain");
        m.erase("per_dataset");  // in the campaign folder; the baseline compares the whole level
      }
      SaveJsonFileAtomic(baseline_path, baseline);
      std::printf("regress: baseline written to %s\n", baseline_path.c_str());
      return;
    }
    const nlohmann::json baseline = LoadJsonFile(baseline_path);
    const nlohmann::json tolerances = JsonGetOr<nlohmann::json>(level, "tolerances", level_path,
                                                                nlohmann::json::object());
    // A baseline without a calibration compares raw timings.
    const double base_calibration = JsonGetOr<double>(baseline, "calibration_ms", baseline_path, calibration_ms);
    if (!(base_calibration > 0))
      throw Error(baseline_path + ": calibration_ms must be > 0, got " + std::to_string(base_calibration));
    const double slowdown = calibration_ms / base_calibration;
    std::printf("regress: calibration %.1f ms (baseline %.1f ms): timings divided by %.2f\n", calibration_ms,
                base_calibration, slowdown);
    const auto rows = campaign::CompareWithBaseline(summary, baseline, tolerances, slowdown);
    const std::string table = campaign::FormatRegressTable(rows);
    std::printf("%s", table.c_str());
    WriteFileAtomic(work + "/regress.txt", table);
    if (campaign::AnyWorse(rows)) {
      std::printf("regress: FAILED: a localiser got worse than %s (if deliberate: alper regress --level %s --update)\n",
                  baseline_path.c_str(), a->level.c_str());
      throw CLI::RuntimeError(1);
    }
    std::printf("regress: passed against %s\n", baseline_path.c_str());
  });
}

}  // namespace alper::apps
