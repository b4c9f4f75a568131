// `alper study run`: a study from one command. It renders the datasets of a
// scene set that are missing (the generator skips complete ones and resumes
// a cut render), runs the campaign on them (resuming the rows already in the
// folder), and writes the report. Every stage resumes where a kill left it,
// so a second run with everything complete only re-reports.
#include <cstdio>
#include <memory>
#include <string>

#include "alper/apps/commands.h"
#include "alper/campaign/runner.h"
#include "alper/core/error.h"

namespace alper::apps {
namespace {

struct StudyArgs {
  std::string study_path, out, root;
  int threads = 0;
  int jobs = 1;
};

void RunStudy(const StudyArgs& a) {
  const auto t0 = Clock::now();
  // The campaign and its methods' options are validated before the first
  // render: a typo must not cost two hours of Blender first.
  const PlannedStudy planned = PlanStudy(a.study_path, a.root);
  const auto& [study, root, plan, config] = planned;
  campaign::ClaimStudyFolder(a.out, study, a.study_path);

  size_t missing = 0;
  for (const auto& d : plan.at("datasets")) missing += !d.at("complete").get<bool>();
  std::printf("study: set %s, %zu datasets (%zu to render) in %s\n", study.scene_set.c_str(),
              plan.at("datasets").size(), missing, root.c_str());
  std::fflush(stdout);
  if (missing) {
    const int status = RunProgram({kPython, SourceDir() + "/generator/cli.py", "datasets", "build", "--set",
                                   study.scene_set, "--root", root, "--jobs", std::to_string(a.jobs)});
    if (status != 0) throw Error("study: rendering set '" + study.scene_set + "' failed (above); rerun to resume");
  }
  const double t_render = Since(t0);

  std::printf("study: campaign of %zu runs -> %s\n", config.TotalRuns(), a.out.c_str());
  std::fflush(stdout);
  campaign::CampaignOptions opt;
  opt.out_dir = a.out;
  opt.threads = a.threads;
  opt.resume = true;  // the folder is this study's (ClaimStudyFolder): its rows are kept
  const auto r = campaign::RunCampaign(config, opt);
  const double t_campaign = Since(t0) - t_render;

  const int status = RunProgram({kPython, SourceDir() + "/scripts/report.py", a.out});
  if (status != 0) throw Error("study: the report failed (above); `alper report " + a.out + "` retries it");
  std::printf("study: done in %.1f s (render %.1f s, campaign %.1f s: %zu runs now, %zu kept), report %s/summary.md\n",
              Since(t0), t_render, t_campaign, r.runs_done, r.runs_skipped, a.out.c_str());
}

}  // namespace

void AddStudyCommand(CLI::App& app) {
  auto a = std::make_shared<StudyArgs>();
  auto* study = app.add_subcommand("study", "A study over a scene set: render, campaign, report");
  study->require_subcommand(1);
  auto* run = study->add_subcommand(
      "run", "Render the set's missing datasets, run the campaign (resuming), write the report");
  run->add_option("STUDY", a->study_path, "study JSON: scene_set and campaign (docs/campaigns.md)")
      ->required()
      ->check(CLI::ExistingFile);
  run->add_option("--out", a->out, "study folder: study.json, runs.csv, summary.md, figures")->required();
  run->add_option("--root", a->root, "datasets folder (default: <repository>/datasets)");
  run->add_option("--threads", a->threads, "campaign threads (default: all cores)");
  run->add_option("--jobs", a->jobs, "datasets rendered at once")->check(CLI::PositiveNumber)->capture_default_str();
  run->callback([a] { RunStudy(*a); });
}

}  // namespace alper::apps
