#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include "alper/campaign/config.h"
#include "alper/localizers/registry.h"

namespace alper::campaign {

// The columns of runs.csv, in order (docs/campaigns.md).
const std::vector<std::string>& RunColumns();

// One finished run: a row of runs.csv.
struct RunRecord {
  size_t run_id = 0;
  std::string dataset, method, terrain;
  size_t noise_id = 0;
  NoiseConfig noise;
  int roll = 0, first_frame = 0, last_frame = 0;
  double segment_length_m = 0;
  bool estimated = false;
  int estimate_frame = -1;
  int estimates = 0;             // estimates produced along the sub-segment
  double error_xy_m = NAN;       // of the first estimate (CM, DICOR) or the last one (TPT, dr)
  double error_yaw_deg = NAN;    // NaN when the method gives no heading
  double input_error_xy_m = NAN; // input pose error at that frame
  double input_error_yaw_deg = NAN;
  double dr_distance_m = NAN;    // distance driven from the start of the run to the estimate
  double final_error_xy_m = NAN; // last estimate's error at the end of the sub-segment
  double final_dr_error_xy_m = NAN;  // input (dead reckoning) error at the end
  double runtime_ms = 0;         // wall time of the run (the only non-reproducible column)
  int inliers = 0;
  double score = NAN;
  std::string reason;            // why no estimate (the last reason given)

  std::vector<std::string> ToCells() const;
  static RunRecord FromCells(const std::vector<std::string>& cells, const std::string& where);
};

// Runs one run; `factory` is the (dataset, method) cache. With `trace`, one
// line per acquisition goes there (the estimate's error or the reason for none).
RunRecord RunOne(const CampaignConfig& config, const RunKey& key, const Dataset& dataset,
                 const loc::LocalizerFactory& factory, const std::string& terrain,
                 std::FILE* trace = nullptr);

// The order in which a campaign hands out its runs: `ids` visited with a
// stride near the golden ratio of their count, coprime with it, so that
// every stretch of the order samples the whole list evenly (the progress
// line's rate and ETA are the campaign's from the start).
std::vector<size_t> InterleavedOrder(const std::vector<size_t>& ids);

// Runs run `run_id` of the campaign alone, acquisition by acquisition into
// `out`, then its row; writes no campaign folder (`alper campaign
// --trace-run`). Throws naming the run id when the campaign has no such run.
RunRecord TraceRun(const CampaignConfig& config, size_t run_id, std::FILE* out);

struct CampaignOptions {
  std::string out_dir;
  int shard_index = 0;   // K of --shard K/N, 0-based
  int shard_count = 1;   // N
  bool resume = false;   // skip run ids already in out_dir/runs.csv
  int threads = 0;       // 0: all cores
  bool progress = true;
};

struct CampaignResult {
  size_t runs_total = 0;    // in this shard
  size_t runs_skipped = 0;  // already done (resume)
  size_t runs_done = 0;     // done now
  bool recovered_cut_line = false;
};

// Runs the campaign (or one shard of it) into options.out_dir: config.json,
// runs.csv (appended and flushed per run), summary.json at the end.
CampaignResult RunCampaign(const CampaignConfig& config, const CampaignOptions& options);

// Reads runs.csv; a cut last line is dropped (and reported). A file from
// before the drift columns reads with no drift (and is reported).
std::vector<RunRecord> ReadRuns(const std::string& path, bool* dropped_cut_line = nullptr,
                               bool* legacy_columns = nullptr);

// Combines shard folders into `out_dir`: runs sorted by run id, each run id
// exactly once; the configs must be the same campaign. Writes runs.csv,
// config.json and summary.json.
void MergeCampaigns(const std::vector<std::string>& shard_dirs, const std::string& out_dir);

// Terrain label of a dataset: "key=value|key=value" over the config's
// characteristics (missing keys read "?").
std::string TerrainLabel(const Dataset& dataset, const std::vector<std::string>& keys);

}  // namespace alper::campaign
