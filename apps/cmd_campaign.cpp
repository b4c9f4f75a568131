// `alper campaign`, `alper campaign merge`, `alper report`.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <regex>
#include <string>
#include <vector>

#include "alper/apps/commands.h"
#include "alper/campaign/config.h"
#include "alper/campaign/runner.h"
#include "alper/core/error.h"
#include "alper/core/json_io.h"

namespace alper::apps {
namespace {

struct CampaignArgs {
  std::string config_path, out;
  std::string shard;  // "K/N"
  bool resume = false;
  int threads = 0;
  std::vector<std::string> datasets, methods;
  int runs = 0;
  long long seed = -1;
  long long trace_run = -1;
  std::vector<double> offsets, headings, steps, scales, drifts;
  std::vector<std::string> merge_dirs;
  std::string merge_out;
};

// Noise configurations: the product of the values given on the command line;
// a knob not given keeps the config's value (or 0). Without any, the config's.
std::vector<campaign::NoiseConfig> NoiseProduct(const CampaignArgs& a,
                                                const std::vector<campaign::NoiseConfig>& base) {
  struct Knob {
    const char* option;
    const std::vector<double>& values;
    double campaign::NoiseConfig::*field;
  };
  const Knob knobs[] = {{"--initial-offset-m", a.offsets, &campaign::NoiseConfig::initial_offset_m},
                        {"--initial-heading-deg", a.headings, &campaign::NoiseConfig::initial_heading_deg},
                        {"--step-error-m", a.steps, &campaign::NoiseConfig::step_error_m},
                        {"--scale-error-pct", a.scales, &campaign::NoiseConfig::scale_error_pct},
                        {"--heading-drift-deg-per-m", a.drifts, &campaign::NoiseConfig::heading_drift_deg_per_m}};
  std::vector<campaign::NoiseConfig> out = base;
  // Knob by knob, each value of a knob inside each configuration so far: the
  // base's order, then the first knob's, and so on.
  for (const Knob& k : knobs) {
    if (k.values.empty()) continue;
    for (double v : k.values)
      if (!(v >= 0) || !std::isfinite(v))
        throw Error(std::string(k.option) + ": '" + std::to_string(v) + "' must be a finite number >= 0");
    std::vector<campaign::NoiseConfig> product;
    for (const auto& n : out)
      for (double v : k.values) {
        product.push_back(n);
        product.back().*k.field = v;
      }
    out = std::move(product);
  }
  return out;
}

campaign::CampaignConfig ResolveConfig(const CampaignArgs& a) {
  nlohmann::json j = nlohmann::json::object();
  std::string source = "command line";
  if (!a.config_path.empty()) {
    j = LoadJsonFile(a.config_path);
    source = a.config_path;
  }
  if (!a.datasets.empty()) j["datasets"] = a.datasets;
  if (!a.methods.empty()) j["methods"] = a.methods;
  if (a.runs > 0) j["runs_per_config"] = a.runs;
  if (a.seed >= 0) j["seed"] = a.seed;
  if (!j.contains("datasets") || !j.contains("methods"))
    throw Error(source + ": a campaign needs datasets and methods (--config C, or --datasets "
                "and --methods)");
  campaign::CampaignConfig c = campaign::CampaignConfig::FromJson(j, source);
  c.noise = NoiseProduct(a, c.noise);
  return c;
}

void ParseShard(const std::string& s, int* k, int* n) {
  // Decimal digits only, whole: "1/2x", "0x1/2" and "0/4/8" are no shards.
  std::smatch m;
  if (!std::regex_match(s, m, std::regex("([0-9]{1,9})/([0-9]{1,9})")))
    throw Error("--shard '" + s + "': expected K/N with decimal integers, e.g. 0/4");
  *k = std::stoi(m[1].str());
  *n = std::stoi(m[2].str());
  if (*n < 1 || *k >= *n) throw Error("--shard '" + s + "': expected 0 <= K < N");
}

}  // namespace

void AddCampaignCommands(CLI::App& app) {
  auto a = std::make_shared<CampaignArgs>();
  auto* cmd = app.add_subcommand("campaign", "Run a Monte-Carlo campaign (docs/campaigns.md)");
  cmd->add_option("--config", a->config_path, "campaign config JSON")->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out, "output folder (runs.csv, summary.json)");
  cmd->add_option("--shard", a->shard, "run every N-th run id starting at K: K/N");
  cmd->add_flag("--resume", a->resume, "skip run ids already in OUT/runs.csv");
  cmd->add_option("--threads", a->threads, "worker threads (default: all cores)");
  AddListOption(cmd, "--datasets", a->datasets, "dataset folders (override)");
  AddListOption(cmd, "--methods", a->methods, "localisers: dr, cm, dicor, tpt (override)");
  cmd->add_option("--runs", a->runs, "runs per configuration (override)")
      ->check(CLI::Range(1, std::numeric_limits<int>::max()));
  cmd->add_option("--seed", a->seed, "master seed (override)")
      ->check(CLI::Range(0LL, std::numeric_limits<long long>::max()));
  cmd->add_option("--trace-run", a->trace_run,
                  "run this run id alone, printing each acquisition; writes no folder")
      ->check(CLI::NonNegativeNumber);
  AddListOption(cmd, "--initial-offset-m", a->offsets, "initial position offsets, m");
  AddListOption(cmd, "--initial-heading-deg", a->headings, "initial heading errors, deg");
  AddListOption(cmd, "--step-error-m", a->steps, "relative errors per acquisition step, m");
  AddListOption(cmd, "--scale-error-pct", a->scales, "systematic odometry scale errors, % of the distance");
  AddListOption(cmd, "--heading-drift-deg-per-m", a->drifts, "systematic odometry heading drifts, deg per m");
  auto* merge = cmd->add_subcommand("merge", "Combine shard folders into one campaign result");
  merge->add_option("--out", a->merge_out, "merged output folder")->required();
  merge->add_option("SHARDS", a->merge_dirs, "shard output folders")->required();
  cmd->require_subcommand(0, 1);
  merge->callback([a] {
    campaign::MergeCampaigns(a->merge_dirs, a->merge_out);
    std::printf("merged %zu shard(s) into %s\n", a->merge_dirs.size(), a->merge_out.c_str());
  });
  cmd->callback([a, merge] {
    if (merge->parsed()) return;
    if (a->trace_run >= 0) {
      campaign::TraceRun(ResolveConfig(*a), static_cast<size_t>(a->trace_run), stdout);
      return;
    }
    if (a->out.empty()) throw Error("campaign: --out is required");
    const campaign::CampaignConfig config = ResolveConfig(*a);
    campaign::CampaignOptions opt;
    opt.out_dir = a->out;
    opt.resume = a->resume;
    opt.threads = a->threads;
    if (!a->shard.empty()) ParseShard(a->shard, &opt.shard_index, &opt.shard_count);
    const auto r = campaign::RunCampaign(config, opt);
    std::printf("campaign: %zu run(s) in this shard, %zu done now, %zu already done%s -> %s\n",
                r.runs_total, r.runs_done, r.runs_skipped,
                r.recovered_cut_line ? " (a cut last line of runs.csv was dropped and redone)" : "",
                a->out.c_str());
  });

  auto report_dir = std::make_shared<std::string>();
  auto* report = app.add_subcommand("report", "Tables (summary.md) and figures from a campaign");
  report->add_option("DIR", *report_dir, "campaign output folder")->required();
  report->callback([report_dir] {
    const int status = RunProgram({kPython, SourceDir() + "/scripts/report.py", *report_dir});
    if (status != 0) throw CLI::RuntimeError(status);
  });
}

}  // namespace alper::apps
