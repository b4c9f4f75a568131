#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "alper/core/pose.h"
#include "alper/localizers/cm/local_network.h"
#include "alper/localizers/cm/orbital_network.h"
#include "alper/localizers/common/rigid2d.h"

namespace alper::cm {

// Pose estimation by constellation matching (paper section 3.2, a modified
// DARCES): a triangle of local landmarks is matched with the orbital triplets
// whose side lengths agree within the landmarks' uncertainties (looked up in a
// TripletIndex) and whose vertices lie in the search window that the input
// pose uncertainty implies; each match gives a 2D rigid transform world_from_odom;
// the whole local network, transformed, is scored against the orbital network;
// the next triangle is tried until the budget is spent or a hypothesis is
// overwhelming. The best hypothesis is accepted when its score passes the
// threshold and no distinct hypothesis comes close (ambiguity); it is then
// refined by weighted least squares on all its matches.

struct ConstellationMatchingOptions {
  int min_landmarks = 4;              // confirmed local landmarks needed to try (but see MinLandmarks())
  TripletIndexOptions index;          // orbital triangles; also the shape rules of local triangles
  double index_margin_m = 8.0;        // the index's region is the search window plus this (m)
  int max_local_triangles = 250;      // local triangles tried at most (RANSAC-like bound)
  int max_hypotheses = 20000;         // transforms scored at most (and counted by the thresholds at most)
  // Where the search region holds more landmarks per m^2 than this, the
  // transforms scored are max_hypotheses x this / density: there a local
  // triangle's orbital triplets are chance alignments by the thousand, and
  // the first triangles fill the whole budget. The thresholds count what the
  // search of every triangle would have scored (the hypotheses per triangle
  // tried, times the triangles; at most max_hypotheses), as with the whole
  // budget. 0: max_hypotheses everywhere (docs/cm.md, Speed).
  double budget_density_m2 = 0.0625;
  double side_tolerance_sigmas = 3.0; // side lengths agree within this many sigmas
  // Search window: the input pose covariance, floored.
  double window_sigmas = 3.0;         // extent of the window in sigmas of the input pose
  double min_window_radius_m = 2.0;   // at least this radius (m)
  double min_window_yaw_deg = 3.0;    // and this heading uncertainty (deg)
  // Scoring: log-likelihood ratio of the hypothesis against "the local
  // landmarks fall at random on the orbital network", summed over the local
  // landmarks outside the triangle: log(1 - P + P N(d; var) / density) with P
  // the inlier prior, d the distance to the nearest orbital landmark within
  // the gate (none: log(1 - P)), var the relative variance.
  double gate_sigmas = 3.0;           // a match is within this many sigmas
  // Subtract the hypothesis' distance to the input pose in the prior's
  // metric (0.5 Mahalanobis^2, nats) from its score.
  bool use_prior = true;
  double inlier_prior = 0.8;          // prior probability that a confident local landmark is in the orbital network
  // Confidence of a local landmark (its inlier prior is inlier_prior x
  // confidence): the product of two ramps on its measured height and
  // diameter, 0 at the first value, 1 at the second; gravel and DEM
  // artefacts are low and small.
  double min_confident_height_m = 0.05, confident_height_m = 0.15;
  double min_confident_diameter_m = 0.1, confident_diameter_m = 0.3;
  double min_score = 2.0;             // accept from this score (nats; the decoy campaign: docs/cm.md)
  int min_extra_inliers = 3;          // and at least this many matches beyond the triangle
  double ambiguity_margin = 6.0;      // the best beats every distinct hypothesis by this (nats)
  // ... plus this times ln(1 + hypotheses scored): the more hypotheses, the
  // higher the best wrong one scores by chance. On the refined scores
  // (rescore_refined), campaign/studies/cm.json: 0 gives 0.7 % of the runs
  // > 10 m off, 0.25 none in 2 x 880 runs (seeds 505, 606; docs/cm.md);
  // after the stereo's texture check 0.25 let one chance alignment through
  // in 5 x 1760 runs, 0.3 none (docs/cm.md).
  double ambiguity_margin_per_log_hypothesis = 0.3;
  // min_score grows by this times ln(1 + hypotheses scored) too, and is
  // checked on the cross-validated score of the best (rescore_refined: each
  // match scored at the pose fitted without it): when the true hypothesis
  // is weak or absent (rocks the operator missed), the ambiguity test cannot
  // catch the best chance alignment, whose score grows with the number of
  // hypotheses tried (docs/cm.md).
  double min_score_per_log_hypothesis = 0.5;
  double distinct_m = 1.5;            // hypotheses that place a local landmark this far apart are distinct (m)
  double distinct_yaw_deg = 10.0;     // or whose headings differ more (deg)
  double early_stop_score = 40.0;     // stop searching once the best reaches this score (nats)
  // Refine each of the best distinct hypotheses on its matches and take the
  // decision (min_score, ambiguity) on its score at the refined pose, over
  // the landmarks outside its triangle, with the gates of a pose fixed by all
  // the matches (false: on the score under the triangle's own transform).
  bool rescore_refined = true;
  // Along a run (a MatchMemory kept across its attempts): an attempt tries
  // only the local triangles with a landmark that no earlier attempt had,
  // after scoring again the best hypotheses of the previous one; the
  // triangles of the landmarks searched before gave their hypotheses then
  // (false: every attempt searches every triangle; docs/cm.md, Speed).
  bool incremental = true;
  // A hypothesis' landmarks scored in the order in which a miss costs the
  // most, each against its nearest counterpart whatever the others took, so
  // that a hopeless one stops sooner; the same scores, to the bit (false:
  // every landmark in its order, the reference this is checked against).
  bool bounded_scoring = true;
  // When the incremental search accepts after counting at least this many
  // hypotheses, the decision is that of a search of every triangle.
  double whole_search_min_hypotheses = 5000;
  // The chance test: a search that would accept is run again on the local
  // network mirrored about null_searches lines through the rover (a mirror
  // image has no rigid counterpart: whatever it matches is chance, with this
  // network's geometry, window and orbital density), and the best is
  // accepted only when it scores null_margin nats above the best of them
  // (0: no chance test). Not a calibrated false-alarm test yet: with it in
  // place of the ln(1 + hypotheses) terms above, 0.6 % of the held-out runs
  // were > 10 m off in dense fields (docs/cm.md), so it is off by default.
  int null_searches = 0;
  double null_margin = 3.0;
  loc::Rigid2dFitOptions fit;         // final least-squares refinement
  // The landmarks an attempt needs: min_landmarks, and at least the
  // triangle plus min_extra_inliers (fewer can give no estimate, and an
  // attempt on them was an eighth of a campaign's matching).
  int MinLandmarks() const { return std::max(min_landmarks, 3 + min_extra_inliers); }
  void Check() const;
};

struct ConstellationMatchingReport {
  bool success = false;
  std::string message;                // why not, when !success
  Pose2 world_from_odom;              // the transform found
  Pose2 world_from_rover;             // the rover pose: world_from_odom * odom_from_rover
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // of the rover (x, y, yaw)
  int num_local = 0;                  // confirmed local landmarks
  int num_orbital_in_window = 0;      // orbital landmarks in the search window
  int local_triangles = 0;            // well-shaped local triangles
  int triangles_tried = 0, hypotheses = 0;
  int budget = 0;                     // hypotheses this search could score (max_hypotheses, or less in a dense field)
  double density_per_m2 = 0;          // orbital landmarks per m^2 in the search region
  // Triplet queries of the tried triangles answered from the index's cache
  // (asked at an earlier attempt) and enumerated (TripletIndex::QueryCached).
  int cached_queries = 0, enumerated_queries = 0;
  int pruned = 0;                     // hypotheses dropped below the pruning cutoff (could not compete)
  // Incremental search (MatchMemory): the earlier attempt's hypotheses scored
  // again, the local triangles not searched again (all their landmarks were
  // searched before), and the hypotheses the thresholds count (those of a
  // search of every triangle: the new ones plus the earlier attempts').
  int carried = 0, triangles_skipped = 0;
  double counted_hypotheses = 0;
  bool whole_search = false;          // this report is of the whole search the incremental one called for
  double best_score = 0, second_score = 0;  // nats
  // The best's score the acceptance reads (the lower of its refined and
  // leave-one-out scores), and the best of the mirrored searches' (chance
  // test; -inf when none found a hypothesis, NaN when not run).
  double best_accept_score = -std::numeric_limits<double>::infinity();
  double null_best_score = std::numeric_limits<double>::quiet_NaN();
  int best_extra = 0;                 // matches of the best hypothesis beyond its triangle
  double second_distance_m = 0;       // rover distance between the best and the second hypotheses (m)
  Pose2 best_world_from_rover;        // the best hypothesis' rover pose, accepted or not
  Pose2 best_world_from_odom;         // and its transform
  int inliers = 0;                    // local landmarks matched by the final pose
  double rms_m = 0;                   // residual of the final fit (m)
  // The odometry drift the accepted fit estimated since each landmark's
  // observation (scale error, heading drift in rad/m; zero when the input
  // states none): LocalConstellation::drift_jacobian.
  Eigen::Vector2d drift = Eigen::Vector2d::Zero();
  std::vector<std::pair<int, int>> matches;  // (local index, orbital index)
  double ms = 0;                      // wall-clock of the whole estimation
};

// What an attempt of a run leaves for the next one
// (ConstellationMatchingOptions::incremental): the ids of the local
// landmarks it searched with, its best hypotheses (local landmark ids and
// orbital indices of their triangles) and the hypotheses it counted.
struct MatchMemory {
  struct Carried {
    std::array<int, 3> local_ids{}, orbital{};
  };
  uint64_t orbital_serial = 0;  // OrbitalNetwork::serial() of the attempt; another network starts afresh
  std::vector<int> searched_ids;  // sorted
  std::vector<Carried> carried;
  double counted_hypotheses = 0, counted_triangles = 0;  // and the local triangles they were counted over
  void Clear() { *this = MatchMemory(); }
};

// A lower bound of the input prior's term 0.5 d' h_inv d, d = (dt, y), of a
// hypothesis whose yaw y (in (-pi, pi]) has cosine ct and sine st, without
// the angle (h_inv positive definite): MatchConstellation scores against it
// and takes atan2 for the hypotheses that pass.
double PriorTermLowerBound(const Eigen::Matrix3d& h_inv, const Eigen::Vector2d& dt, double ct, double st);

// `index` is a cache kept across the attempts of a run: its neighbour
// lists and triplet queries serve again (its region is set at each attempt).
// `memory` (may be null: every attempt searches afresh) is read and written
// when options.incremental.
// Never throws on content (no landmark, empty orbital network, degenerate
// geometry): reports. Throws alper::Error on invalid options or a non-finite
// input covariance.
bool MatchConstellation(const LocalConstellation& local, const OrbitalNetwork& orbital, TripletIndex* index,
                        const Eigen::Matrix3d& input_covariance, const ConstellationMatchingOptions& options,
                        ConstellationMatchingReport* report, MatchMemory* memory = nullptr);

// `local` mirrored about the line through the current rover position at
// `angle` (rad, in O): the chance test's networks.
LocalConstellation Mirrored(const LocalConstellation& local, double angle);

}  // namespace alper::cm
