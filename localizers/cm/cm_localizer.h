#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "alper/core/dataset.h"
#include "alper/core/raster.h"
#include "alper/localizers/cm/constellation_matching.h"
#include "alper/localizers/cm/ground_segment.h"
#include "alper/localizers/cm/local_network.h"
#include "alper/localizers/cm/orbital_network.h"
#include "alper/localizers/cm/rock_extraction.h"
#include "alper/localizers/common/localizer.h"
#include "alper/localizers/common/method.h"
#include "alper/stereo/options.h"

namespace alper::cm {

// Where the local DEMs of a dataset come from (MakeCmFactory).
enum class DemSource {
  kStereo,  // stereo/ products (DIR/derived/stereo/<key>-<inputs>/), computed when missing
  kDepth,   // the rendered depth maps gridded in L (DemFromDepth): stereo without its errors
};

// Where the orbital landmark network of a run comes from.
enum class OrbitalSource {
  kSimulatedOperator,  // picked per run from rocks.csv (the run's rng draws the clicks)
  kLandmarkFile,       // CmOptions::landmark_file, shared by every run
  kDetector,           // DetectOrbitalRocks on the orthoimage, shared by every run
};

struct CmOptions {
  RockExtractionOptions extraction;
  LocalNetworkOptions network;
  ConstellationMatchingOptions matching;
  OrbitalSource orbital_source = OrbitalSource::kSimulatedOperator;
  SimulatedOperatorOptions operator_picks;
  OrbitalRockDetectorOptions detector;
  std::string landmark_file;        // for kLandmarkFile
  DemSource dem_source = DemSource::kStereo;
  stereo::StereoOptions stereo;     // for kStereo
  // Pose estimation is attempted when at least this many confirmed landmarks
  // arrived since the last attempt (1: at every new landmark).
  int min_new_landmarks = 1;
  // After a success, wait for this many new confirmed landmarks before the
  // next estimate.
  int min_new_landmarks_after_estimate = 1;
  void Check() const;
};

// Per-acquisition timings and counts of a CM cycle (Table 2 of the paper).
struct CmCycleReport {
  RockExtractionReport extraction;   // when the cycle extracted rocks itself
  LocalNetworkUpdateReport network;
  bool attempted = false;            // pose estimation was attempted
  ConstellationMatchingReport matching;
  double extraction_ms = 0, network_ms = 0, estimation_ms = 0, total_ms = 0;
};

// Rock candidates of every frame of a dataset (noise-independent, cached).
using FrameCandidates = std::vector<std::vector<RockCandidate>>;

// One run of CM along a sub-segment.
class CmLocalizer : public loc::Localizer {
 public:
  // `candidates` may be null when only ProcessDem is used.
  CmLocalizer(std::shared_ptr<const FrameCandidates> candidates, std::shared_ptr<const OrbitalNetwork> orbital,
              const CmOptions& options);

  // Uses the cached candidates of input.frame (none when out of range).
  loc::LocalizerEstimate Process(const loc::LocalizerInput& input) override;
  // A full cycle on a DEM: rock extraction, network update, pose estimation.
  loc::LocalizerEstimate ProcessDem(const loc::LocalizerInput& input, const Raster& dem_in_level);
  // A cycle on given candidates.
  loc::LocalizerEstimate ProcessCandidates(const loc::LocalizerInput& input,
                                           const std::vector<RockCandidate>& candidates);

  const CmCycleReport& last_report() const { return report_; }
  const LocalNetwork& network() const { return network_; }
  const OrbitalNetwork& orbital() const { return *orbital_; }
  // Forces an estimation attempt at the next cycle, whatever the trigger (bench).
  void ForceNextAttempt() { force_ = true; }

 private:
  std::shared_ptr<const FrameCandidates> candidates_;
  std::shared_ptr<const OrbitalNetwork> orbital_;
  CmOptions options_;
  LocalNetwork network_;
  TripletIndex index_;
  MatchMemory memory_;
  CmCycleReport report_;
  bool estimated_once_ = false, force_ = false;
  int failed_attempts_ = 0;
  std::string last_refusal_;  // the last attempt's reason, while no attempt since succeeded
};

// The factory campaigns and `alper localize --method cm` use: holds the
// per-frame rock candidates and the orbital inputs; NewRun draws the run's
// ground-segment noise (simulated operator) from the run's rng.
class CmFactory : public loc::LocalizerFactory {
 public:
  CmFactory(std::shared_ptr<const FrameCandidates> candidates, std::vector<Rock> catalogue, Georef ortho_georef,
            std::shared_ptr<const OrbitalNetwork> fixed_orbital, const CmOptions& options);
  std::string method() const override { return "cm"; }
  std::unique_ptr<loc::Localizer> NewRun(int first_frame, Rng& rng) const override;
  // The orbital network of a run (what NewRun gives its localiser).
  std::shared_ptr<const OrbitalNetwork> OrbitalForRun(Rng& rng) const;
  const FrameCandidates& candidates() const { return *candidates_; }
  const CmOptions& options() const { return options_; }

 private:
  std::shared_ptr<const FrameCandidates> candidates_;
  std::vector<Rock> catalogue_;
  Georef ortho_georef_;
  std::shared_ptr<const OrbitalNetwork> fixed_orbital_;
  CmOptions options_;
};

// The local DEM of a frame, in the level rover frame L (NaN no-data).
using DemProvider = std::function<Raster(int frame)>;

// Per-frame rock candidates of a dataset, read from DIR/derived/cm/<key>/
// when present, else extracted from `dems` and cached there. The key hashes
// `dem_key` (what identifies the DEMs, e.g. the stereo parameters) and the
// extraction options.
std::shared_ptr<const FrameCandidates> LoadOrExtractCandidates(const Dataset& dataset, const DemProvider& dems,
                                                               const std::string& dem_key,
                                                               const RockExtractionOptions& options,
                                                               bool show_progress = true);

// The CM factory of a dataset: local DEMs per options.dem_source (stereo
// products, or the depth maps gridded in L), per-frame rock candidates
// cached under DIR/derived/cm/<key>/, orbital landmarks per
// options.orbital_source.
std::unique_ptr<loc::LocalizerFactory> MakeCmFactory(const Dataset& dataset, const CmOptions& options);
// The same with explicit DEMs.
std::unique_ptr<loc::LocalizerFactory> MakeCmFactory(const Dataset& dataset, const CmOptions& options,
                                                     const DemProvider& dems, const std::string& dem_key);

// `options` with what the dataset implies where they leave it open (the
// sensor position for ranges: the first camera's), Check()ed.
CmOptions WithDatasetDefaults(const Dataset& dataset, const CmOptions& options);

// The stereo DEM of a frame in L (computed into the stereo cache when
// missing), hole-filled cells as no-data: what CM extracts rocks from.
Raster StereoDem(const Dataset& dataset, const stereo::StereoOptions& stereo, int frame);

// A local DEM in L from a frame's depth map (ground-truth depth, no stereo
// noise): every pixel back-projected with the ground-truth attitude (roll,
// pitch: the IMU's), gridded at `resolution_m` keeping the highest point per
// cell, over x in [0, max_range_m], y in [-max_range_m, max_range_m].
Raster DemFromDepth(const Dataset& dataset, int frame, double resolution_m = 0.05, double max_range_m = 12.0);

// CSV serialisation of FrameCandidates (frame, x, y, diameter_m, height_m,
// area_m2, elongation, range_m, sigma_m, noise_sigma_m).
void WriteCandidates(const std::string& path, const FrameCandidates& candidates);
FrameCandidates ReadCandidates(const std::string& path, int frame_count);

// CM's registry entry ("cm"; localizers/cm/method.cpp).
loc::Method CmMethod();

}  // namespace alper::cm
