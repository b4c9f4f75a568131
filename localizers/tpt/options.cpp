#include "alper/localizers/tpt/options.h"

#include <cmath>
#include <set>
#include <sstream>

#include "alper/core/error.h"
#include "alper/core/json_io.h"

namespace alper::tpt {
namespace {

std::string Str(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void Require(bool ok, const std::string& member, double value, const std::string& expected) {
  if (!ok) throw Error("TPT option '" + member + "' = " + Str(value) + ": must be " + expected);
}
void Positive(const std::string& m, double v) { Require(std::isfinite(v) && v > 0, m, v, "> 0"); }
void NonNegative(const std::string& m, double v) {
  Require(std::isfinite(v) && v >= 0, m, v, ">= 0");
}

// Every scalar option, by its dotted JSON key: the one list ToJson and
// FromJson both walk, so that they cannot disagree.
template <typename Options, typename Visitor>
void VisitMembers(Options& o, Visitor&& v) {
  v("tie_points_file", o.tie_points_file);
  auto& op = o.operator_sim;
  v("operator.num_tie_points", op.num_tie_points);
  v("operator.max_orbital_landmarks", op.max_orbital_landmarks);
  v("operator.feature_noise_px", op.feature_noise_px);
  v("operator.orbital_noise_px", op.orbital_noise_px);
  v("operator.min_diameter_m", op.min_diameter_m);
  v("operator.min_range_m", op.min_range_m);
  v("operator.max_range_m", op.max_range_m);
  v("operator.image_margin_px", op.image_margin_px);
  v("operator.min_size_px", op.min_size_px);
  v("operator.occlusion_tolerance_m", op.occlusion_tolerance_m);
  v("operator.min_separation_m", op.min_separation_m);
  v("operator.corridor_m", op.corridor_m);
  v("operator.max_ground_points", op.max_ground_points);
  v("operator.min_ground_saliency", op.min_ground_saliency);
  v("operator.min_ground_contrast", op.min_ground_contrast);
  v("operator.ground_separation_m", op.ground_separation_m);
  auto& t = o.tracker;
  v("tracker.pyramid_levels", t.pyramid_levels);
  v("tracker.template_half_px", t.template_half_px);
  v("tracker.min_template_half_px", t.min_template_half_px);
  v("tracker.search_radius_px", t.search_radius_px);
  v("tracker.refine_radius_px", t.refine_radius_px);
  v("tracker.coarse_candidates", t.coarse_candidates);
  v("tracker.min_zncc", t.min_zncc);
  v("tracker.ambiguity_margin", t.ambiguity_margin);
  v("tracker.reanchor_scale", t.reanchor_scale);
  v("tracker.reanchor_zncc", t.reanchor_zncc);
  v("tracker.max_jump_m", t.max_jump_m);
  v("tracker.min_range_m", t.min_range_m);
  v("tracker.max_range_m", t.max_range_m);
  v("tracker.tracking_sigma_px", t.tracking_sigma_px);
  auto& m = o.measure;
  v("measure.window_px", m.window_px);
  v("measure.max_slope", m.max_slope);
  v("measure.min_protrusion_m", m.min_protrusion_m);
  v("measure.min_rock_points", m.min_rock_points);
  v("measure.min_rock_height_m", m.min_rock_height_m);
  v("measure.closeness_sigma_px", m.closeness_sigma_px);
  v("measure.top_fraction", m.top_fraction);
  v("measure.centre_push", m.centre_push);
  v("measure.sigma_disparity_px", m.sigma_disparity_px);
  auto& c = o.creation;
  v("creation.enabled", c.enabled);
  v("creation.min_range_m", c.min_range_m);
  v("creation.max_range_m", c.max_range_m);
  v("creation.window_sigmas", c.window_sigmas);
  v("creation.min_window_px", c.min_window_px);
  v("creation.max_window_px", c.max_window_px);
  v("creation.min_contrast", c.min_contrast);
  v("creation.candidates", c.candidates);
  v("creation.landmark_height_m", c.landmark_height_m);
  v("creation.max_offset_sigmas", c.max_offset_sigmas);
  v("creation.max_gate_m", c.max_gate_m);
  v("creation.created_sigma_m", c.created_sigma_m);
  v("creation.max_features", c.max_features);
  v("creation.max_new_per_frame", c.max_new_per_frame);
  auto& p = o.pose;
  v("pose.estimate_every_frames", p.estimate_every_frames);
  v("pose.min_tie_points", p.min_tie_points);
  v("pose.degraded_with_two", p.degraded_with_two);
  v("pose.report_degraded", p.report_degraded);
  v("pose.outlier_probability", p.outlier_probability);
  v("pose.consistency_probability", p.consistency_probability);
  v("pose.max_heading_sigma_deg", p.max_heading_sigma_deg);
  v("pose.prior_probability", p.prior_probability);
  v("pose.pair_sigmas", p.pair_sigmas);
  v("pose.landmark_extent_sigma_m", p.landmark_extent_sigma_m);
  v("pose.click_hypotheses", p.click_hypotheses);
  v("pose.no_rock_cost", p.no_rock_cost);
  v("pose.reading_shortlist", p.reading_shortlist);
  v("pose.click_radial_factor_max", p.click_radial_factor_max);
  v("pose.use_lost_landmarks", p.use_lost_landmarks);
  v("pose.lost_max_distance_m", p.lost_max_distance_m);
  v("pose.drift_per_m", p.drift_per_m);
  v("pose.propagate", p.propagate);
}

void SetPath(nlohmann::json& j, const std::string& key_path, const nlohmann::json& value) {
  nlohmann::json* node = &j;
  size_t start = 0;
  for (size_t dot; (dot = key_path.find('.', start)) != std::string::npos; start = dot + 1)
    node = &(*node)[key_path.substr(start, dot - start)];
  (*node)[key_path.substr(start)] = value;
}

}  // namespace

void OperatorOptions::Check() const {
  Require(num_tie_points >= 0, "operator.num_tie_points", num_tie_points, ">= 0");
  Require(max_orbital_landmarks >= 0, "operator.max_orbital_landmarks", max_orbital_landmarks,
          ">= 0");
  NonNegative("operator.feature_noise_px", feature_noise_px);
  NonNegative("operator.orbital_noise_px", orbital_noise_px);
  NonNegative("operator.min_diameter_m", min_diameter_m);
  Positive("operator.min_range_m", min_range_m);
  Require(max_range_m > min_range_m, "operator.max_range_m", max_range_m,
          "> operator.min_range_m (" + Str(min_range_m) + ")");
  NonNegative("operator.image_margin_px", image_margin_px);
  NonNegative("operator.min_size_px", min_size_px);
  NonNegative("operator.occlusion_tolerance_m", occlusion_tolerance_m);
  NonNegative("operator.min_separation_m", min_separation_m);
  NonNegative("operator.corridor_m", corridor_m);
  Require(max_ground_points >= 0, "operator.max_ground_points", max_ground_points, ">= 0");
  NonNegative("operator.min_ground_saliency", min_ground_saliency);
  NonNegative("operator.min_ground_contrast", min_ground_contrast);
  NonNegative("operator.ground_separation_m", ground_separation_m);
}

void TrackerOptions::Check() const {
  Require(pyramid_levels >= 1 && pyramid_levels <= 6, "tracker.pyramid_levels", pyramid_levels,
          "in [1, 6]");
  Require(template_half_px >= 2, "tracker.template_half_px", template_half_px, ">= 2");
  Require(min_template_half_px >= 1 && min_template_half_px <= template_half_px,
          "tracker.min_template_half_px", min_template_half_px,
          "in [1, tracker.template_half_px]");
  Require(search_radius_px >= 1, "tracker.search_radius_px", search_radius_px, ">= 1");
  Require(refine_radius_px >= 1, "tracker.refine_radius_px", refine_radius_px, ">= 1");
  Require(coarse_candidates >= 1, "tracker.coarse_candidates", coarse_candidates, ">= 1");
  Require(min_zncc > -1 && min_zncc < 1, "tracker.min_zncc", min_zncc, "in (-1, 1)");
  NonNegative("tracker.ambiguity_margin", ambiguity_margin);
  Require(reanchor_scale > 1 && reanchor_scale <= 2, "tracker.reanchor_scale", reanchor_scale,
          "in (1, 2]");
  Require(reanchor_zncc >= min_zncc && reanchor_zncc <= 1, "tracker.reanchor_zncc",
          reanchor_zncc, "in [tracker.min_zncc, 1]");
  Positive("tracker.max_jump_m", max_jump_m);
  Positive("tracker.min_range_m", min_range_m);
  Require(max_range_m > min_range_m, "tracker.max_range_m", max_range_m,
          "> tracker.min_range_m");
  Positive("tracker.tracking_sigma_px", tracking_sigma_px);
}

void MeasureOptions::Check() const {
  Require(window_px >= 2 && window_px <= 60, "measure.window_px", window_px, "in [2, 60]");
  Positive("measure.max_slope", max_slope);
  NonNegative("measure.min_protrusion_m", min_protrusion_m);
  Require(min_rock_points >= 1, "measure.min_rock_points", min_rock_points, ">= 1");
  NonNegative("measure.min_rock_height_m", min_rock_height_m);
  Positive("measure.closeness_sigma_px", closeness_sigma_px);
  Require(top_fraction >= 0 && top_fraction < 1, "measure.top_fraction", top_fraction,
          "in [0, 1)");
  NonNegative("measure.centre_push", centre_push);
  Positive("measure.sigma_disparity_px", sigma_disparity_px);
}

void CreationOptions::Check() const {
  Positive("creation.min_range_m", min_range_m);
  Require(max_range_m > min_range_m, "creation.max_range_m", max_range_m,
          "> creation.min_range_m");
  Positive("creation.window_sigmas", window_sigmas);
  Positive("creation.min_window_px", min_window_px);
  Require(max_window_px >= min_window_px, "creation.max_window_px", max_window_px,
          ">= creation.min_window_px");
  NonNegative("creation.min_contrast", min_contrast);
  Require(candidates >= 1, "creation.candidates", candidates, ">= 1");
  Require(std::isfinite(landmark_height_m), "creation.landmark_height_m", landmark_height_m,
          "finite");
  Positive("creation.max_offset_sigmas", max_offset_sigmas);
  Positive("creation.max_gate_m", max_gate_m);
  Positive("creation.created_sigma_m", created_sigma_m);
  Require(max_features >= 1, "creation.max_features", max_features, ">= 1");
  Require(max_new_per_frame >= 0, "creation.max_new_per_frame", max_new_per_frame, ">= 0");
}

void PoseOptions::Check() const {
  Require(estimate_every_frames >= 1, "pose.estimate_every_frames", estimate_every_frames,
          ">= 1");
  Require(min_tie_points >= 3, "pose.min_tie_points", min_tie_points,
          ">= 3 (2 tie-points give a degraded estimate, see pose.degraded_with_two)");
  Require(outlier_probability > 0.5 && outlier_probability < 1, "pose.outlier_probability",
          outlier_probability, "in (0.5, 1)");
  Require(consistency_probability == 0 ||
              (consistency_probability > 0.5 && consistency_probability < 1),
          "pose.consistency_probability", consistency_probability, "0 (off) or in (0.5, 1)");
  NonNegative("pose.max_heading_sigma_deg", max_heading_sigma_deg);
  Require(prior_probability == 0 || (prior_probability > 0.5 && prior_probability < 1),
          "pose.prior_probability", prior_probability, "0 (off) or in (0.5, 1)");
  Positive("pose.pair_sigmas", pair_sigmas);
  NonNegative("pose.landmark_extent_sigma_m", landmark_extent_sigma_m);
  Require(click_hypotheses >= 1, "pose.click_hypotheses", click_hypotheses, ">= 1");
  NonNegative("pose.no_rock_cost", no_rock_cost);
  Require(reading_shortlist >= 1, "pose.reading_shortlist", reading_shortlist, ">= 1");
  Require(click_radial_factor_max >= 1, "pose.click_radial_factor_max", click_radial_factor_max,
          ">= 1");
  NonNegative("pose.lost_max_distance_m", lost_max_distance_m);
  NonNegative("pose.drift_per_m", drift_per_m);
}

void TptOptions::Check() const {
  operator_sim.Check();
  tracker.Check();
  measure.Check();
  creation.Check();
  pose.Check();
  stereo.Check();
}

nlohmann::json TptOptions::ToJson() const {
  nlohmann::json j = nlohmann::json::object();
  VisitMembers(*this, [&](const std::string& key, const auto& member) { SetPath(j, key, member); });
  j["stereo"] = stereo.ToJson();
  return j;
}

TptOptions TptOptionsFromJson(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object()) throw Error(source + ": TPT options must be a JSON object");
  TptOptions o;
  std::set<std::string> known;
  VisitMembers(o, [&](const std::string& key, const auto&) { known.insert(key); });
  std::set<std::string> groups;
  for (const auto& k : known)
    if (k.find('.') != std::string::npos) groups.insert(k.substr(0, k.find('.')));
  std::string allowed;
  for (const auto& k : known)
    if (k.find('.') == std::string::npos) allowed += k + ", ";
  for (const auto& g : groups) allowed += g + ", ";
  allowed += "stereo";
  for (const auto& [key, value] : j.items()) {
    if (key == "stereo") continue;
    if (groups.count(key)) {
      if (!value.is_object()) throw Error(source + ": TPT option '" + key + "' must be an object");
      for (const auto& [name, v] : value.items()) {
        if (!known.count(key + "." + name)) {
          std::string members;
          for (const auto& k : known)
            if (k.rfind(key + ".", 0) == 0) members += (members.empty() ? "" : ", ") + k.substr(key.size() + 1);
          throw Error(source + ": unknown TPT option '" + key + "." + name + "' (" + key +
                      " has: " + members + ")");
        }
      }
      continue;
    }
    if (!known.count(key))
      throw Error(source + ": unknown TPT option '" + key + "' (allowed: " + allowed + ")");
  }
  VisitMembers(o, [&](const std::string& key, auto& member) {
    using T = std::decay_t<decltype(member)>;
    member = JsonGetOr<T>(j, key, source, member);
  });
  if (j.contains("stereo")) o.stereo = stereo::StereoOptions::FromJson(j["stereo"], source + ": stereo");
  o.Check();
  return o;
}

}  // namespace alper::tpt
