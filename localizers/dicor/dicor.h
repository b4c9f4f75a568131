#pragma once

// DICOR: dense image co-registration of a local orthomosaic with the orbital
// orthoimage (paper section 3.3; docs/dicor.md): the position (x, y), and the
// heading when the input's is uncertain (a search over turns of the mosaic).

#include <memory>
#include <string>
#include <vector>

#include "alper/core/dataset.h"
#include "alper/localizers/common/localizer.h"
#include "alper/localizers/common/method.h"
#include "alper/localizers/dicor/dataset_orthos.h"
#include "alper/localizers/dicor/local_ortho.h"
#include "alper/localizers/dicor/mosaic.h"
#include "alper/localizers/dicor/preprocess.h"
#include "alper/localizers/dicor/zncc_search.h"

namespace alper::dicor {

struct DicorOptions {
  OrthoSourceOptions ortho;      // per-frame orthoimages of a dataset (MakeDicorFactory)
  PreprocessOptions preprocess;
  BufferOptions buffer;
  SearchOptions search;
  AnalysisOptions analysis;
  double window_sigmas = 1.0;    // half-size of the search window: window_sigmas * input std
  double window_margin_m = 2.0;  // m, + this margin (the campaign's std is the offset level)
  double min_window_m = 1.0;     // m, smallest half-size
  double max_window_m = 30.0;    // m, largest half-size
  int confirmations = 1;         // accepted estimates must be confirmed by this many later ones
                                 // (each after a new buffer entry) whose shift agrees
  double confirm_tolerance_m = 1.0;  // m, agreement of the shifts (estimate - input)
  // Heading search (docs/dicor.md): the coarse level of the mosaic is
  // turned about the rover by every multiple of yaw_step_deg within
  // +-yaw_search_sigmas input heading stds (at most +-max_yaw_search_deg)
  // and searched over the window; the best turn is matched at full
  // resolution, then refined by turns yaw_refine_step_deg apart, each matched
  // within +-yaw_refine_window_m of its shift, and a parabola's vertex. The best
  // screened turn more than 3 steps away, matched at full resolution, makes
  // the estimate ambiguous when its peak comes within min_yaw_distinctness
  // of the best's (as a share of the best's height above the median of its
  // map): among many turns, one of a poor mosaic peaks by chance. When the
  // range holds no step (a heading std below yaw_step_deg /
  // yaw_search_sigmas), the input heading is kept and not estimated (0
  // sigmas: never searched).
  double yaw_search_sigmas = 3.0;
  double yaw_step_deg = 3.0;
  double max_yaw_search_deg = 45.0;
  double min_yaw_distinctness = 0.3;
  double yaw_refine_step_deg = 1.0;
  double yaw_refine_window_m = 1.5;
  // The estimated heading's std: hypot(yaw_sigma_floor_deg, yaw_distortion_scale
  // x the turn of the buffer's far end by the odometry's random walk).
  double yaw_sigma_floor_deg = 0.5;
  double yaw_distortion_scale = 0.4;
  // deg: no estimate while the input heading's std exceeds this (0: no
  // limit): past 25 deg the +-max_yaw_search_deg turns cover less than 1.8
  // of its stds, so the true heading may lie outside the search.
  double max_heading_sigma_deg = 25.0;
  bool reject_uncertain = true;  // false: estimates the analysis rejects are returned `degraded`
  double local_noise_dn = 1.5;   // DN, noise std of the local orthoimages (contrast floor)

  std::string Check() const;  // empty when valid
};

// Everything one estimate did, for diagnostics, tests and the benchmark.
struct DicorReport {
  bool estimated = false;
  std::string reason;           // why not
  int buffer_entries = 0;       // after the update
  int mosaic_layers = 0;
  int mosaic_valid_px = 0;
  Eigen::Vector2d input_position = Eigen::Vector2d::Zero();  // m
  Eigen::Vector2d position = Eigen::Vector2d::Zero();        // m, estimate (also when rejected)
  MatchReport match;
  int yaw_trials = 0;           // headings matched (1: no heading search)
  double yaw_offset_deg = 0;    // estimated heading - input heading
  double mosaic_turn_deg = 0;   // the turn last_mosaic() is laid out with (the best screened one)
  double yaw_distinctness = 0;  // of the best turn against the best distinct one (inf: none)
  int confirmations = 0;        // agreeing estimates so far (DicorOptions::confirmations)
  double mosaic_s = 0;          // s, wall time of the mosaics (one per turn searched)
  std::string BriefReport() const;
};

// The noise-independent part of DICOR for one set of inputs: the orbital
// reference and the pre-processed local orthoimage of every frame.
class DicorFactory : public loc::LocalizerFactory {
 public:
  // `frames[i]` is the local orthoimage of frame i (empty: none).
  DicorFactory(const cv::Mat1f& orbital, const Georef& orbital_georef, double orbital_noise_dn,
               const std::vector<LocalOrtho>& frames, const DicorOptions& options);
  std::string method() const override { return "dicor"; }
  std::unique_ptr<loc::Localizer> NewRun(int first_frame, Rng& rng) const override;
  // The same, typed, for access to the reports.
  std::unique_ptr<class DicorLocalizer> NewDicorRun(int first_frame) const;

  const DicorOptions& options() const { return options_; }
  const OrbitalReference& orbital() const { return orbital_; }
  const PreparedFrame& frame(int i) const;
  int frame_count() const { return static_cast<int>(frames_.size()); }
  double prepare_s() const { return prepare_s_; }  // s, pre-processing of everything

 private:
  DicorOptions options_;
  OrbitalReference orbital_;
  std::vector<PreparedFrame> frames_;
  double prepare_s_ = 0;
};

// One run: the acquisition buffer and the estimate of each acquisition.
class DicorLocalizer : public loc::Localizer {
 public:
  explicit DicorLocalizer(const DicorFactory& factory);
  loc::LocalizerEstimate Process(const loc::LocalizerInput& input) override;
  const DicorReport& last_report() const { return report_; }
  // The mosaic of the last Process (for diagnostics).
  const Mosaic& last_mosaic() const { return mosaic_; }

 private:
  // The mosaic turned and matched (Turned), and the steps of Process: the
  // heading search over the turns the input's heading σ allows, and the
  // confirmation of an optimum by the next layers.
  struct Trial;
  Trial Turned(const std::vector<MosaicLayer>& layers, const Pose2& about, double yaw, const Eigen::Vector2d& moved,
               double mx, double my);
  struct HeadingResult;
  HeadingResult SearchHeading(const loc::LocalizerInput& in, const std::vector<MosaicLayer>& layers,
                              const Pose2& about, int half, double wx, double wy);
  std::string Confirm(const Eigen::Vector2d& shift);

  const DicorFactory& factory_;
  AcquisitionBuffer buffer_;
  DicorReport report_;
  Mosaic mosaic_;
  // An accepted estimate waiting for its confirmations.
  struct Pending {
    Eigen::Vector2d shift_m = Eigen::Vector2d::Zero();
    int newest_entry_frame = -1;  // the buffer's newest entry when it was made
    int confirmed = 0;
  };
  bool has_pending_ = false;
  Pending pending_;
};

// The DICOR factory of a dataset: the orbital orthoimage (orbital/ortho.png,
// its noise from ortho.json) and every frame's local orthoimage from the
// stereo products (LoadOrMakeDatasetOrthos: cached under DIR/derived/).
std::unique_ptr<DicorFactory> MakeDicorFactory(const Dataset& dataset, const DicorOptions& options);

// DICOR's registry entry ("dicor"; localizers/dicor/method.cpp).
loc::Method DicorMethod();

}  // namespace alper::dicor
