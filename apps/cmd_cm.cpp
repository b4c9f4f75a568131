// `alper cm-landmarks`: CM's ground segment, the orbital landmark file of a
// dataset from the simulated operator or the automatic detector.
#include <cstdio>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "apps/commands.h"
#include "core/dataset.h"
#include "core/error.h"
#include "core/rng.h"
#include "localizers/cm/ground_segment.h"
#include "localizers/common/landmarks.h"

namespace alper::apps {
namespace {

struct CmLandmarksArgs {
  std::string dataset, out, source = "operator";
  uint64_t seed = 1;
  double click_px = 1.0, miss = 0.1, spurious = 0.05;
};

void RunCmLandmarks(const CmLandmarksArgs& a) {
  const Dataset ds = Dataset::Open(a.dataset);
  std::vector<loc::OrbitalLandmark> landmarks;
  if (a.source == "operator") {
    cm::SimulatedOperatorOptions o;
    o.click_sigma_px = a.click_px;
    o.miss_rate = a.miss;
    o.spurious_rate = a.spurious;
    o.Check();
    Rng rng(a.seed);
    landmarks = cm::SimulateOperatorPicks(ds.rocks(), ds.ortho_info().georef, o, rng);
  } else {
    cm::OrbitalRockDetectorReport rep;
    for (const auto& d : cm::DetectOrbitalRocks(ds.LoadOrtho(), ds.ortho_info(), cm::OrbitalRockDetectorOptions(), &rep))
      landmarks.push_back(d.landmark);
    if (landmarks.empty()) throw Error(a.dataset + ": the detector found no rock: " + rep.message);
  }
  loc::WriteLandmarks(a.out, landmarks);
  std::printf("%s: %zu orbital landmarks (%s, %zu catalogued rocks) -> %s\n", ds.name().c_str(), landmarks.size(),
              a.source.c_str(), ds.rocks().size(), a.out.c_str());
}

}  // namespace

void AddCmLandmarksCommand(CLI::App& app) {
  auto a = std::make_shared<CmLandmarksArgs>();
  auto* cmd = app.add_subcommand(
      "cm-landmarks", "CM ground segment: write a dataset's orbital landmark file (id, x, y, sigma_m)");
  cmd->add_option("DATASET", a->dataset, "dataset folder")->required();
  cmd->add_option("--out", a->out, "landmark file to write (CSV)")->required();
  cmd->add_option("--source", a->source, "'operator' (simulated, from the rock catalogue) or 'detector' (orthoimage)")
      ->check(CLI::IsMember({"operator", "detector"}))
      ->capture_default_str();
  cmd->add_option("--seed", a->seed, "operator: seed of the clicks")->capture_default_str();
  cmd->add_option("--click-px", a->click_px, "operator: click error, px (1-sigma per axis)")->capture_default_str();
  cmd->add_option("--miss", a->miss, "operator: share of visible rocks not picked")->capture_default_str();
  cmd->add_option("--spurious", a->spurious, "operator: spurious picks, share of the true picks")->capture_default_str();
  cmd->callback([a]() { RunCmLandmarks(*a); });
}

}  // namespace alper::apps
